"""One table of numerical tolerances for the whole suite, and the one helper that applies them.

A closeness check names its entry, ``assert_close(actual, expected, "float32")``: within
``atol * scale + rtol * |expected|`` (``scale`` where the absolute part is relative to a value
range). Each entry says why it is as wide as it is. Prefer fixing test data over widening one.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

TOL: dict[str, dict[str, float]] = {
    # -- arithmetic and storage --
    # float64 arithmetic in another order.
    "float64": {"rtol": 1e-10, "atol": 1e-12},
    # float32 arithmetic in another order, or float64 values carried in float32.
    "float32": {"rtol": 1e-5, "atol": 1e-6},
    # float32 values of unit size after a few operations (absolute: near 0 as near 1).
    "float32_unit": {"rtol": 0.0, "atol": 1e-6},
    # float64 values rounded once to float32 (2^-24 relative), with room for one operation.
    "float32_rounded": {"rtol": 1e-6, "atol": 0.0},
    # Sums of many float32 terms in another order: relative to the largest value (scale).
    "float32_sums": {"rtol": 1e-5, "atol": 1e-5},
    # float16 storage: 11-bit mantissa, so about 5e-4 relative.
    "float16": {"rtol": 1e-3, "atol": 1e-4},
    # The sRGB curve in float64: another implementation of it, or its inverse after it.
    "srgb_float64": {"rtol": 1e-12, "atol": 1e-15},
    # The tabulated sRGB curve of the kernels (float32) against the exact one.
    "srgb_table": {"rtol": 2e-6, "atol": 0.0},
    # -- geometry --
    # Closed forms at special angles (cos and sin at multiples of pi/2, the pole): one rounding.
    "one_rounding": {"rtol": 0.0, "atol": 1e-15},
    # Closed-form float64 geometry of unit-sized values: a few roundings.
    "geometry": {"rtol": 0.0, "atol": 1e-12},
    # Direction lookups built from float64 geometry (the triangulation, barycentric solves).
    "directions": {"rtol": 0.0, "atol": 1e-9},
    # 3000 equal-area (Fibonacci) directions over the square's quadrants: the spiral's
    # discrepancy leaves each quadrant's share within 1 % of a quarter.
    "quadrant_share": {"rtol": 0.0, "atol": 0.01},
    # A 32 x 64 UV sphere's volume: the polyhedron's is within 1 % of the sphere's.
    "sphere_volume": {"rtol": 0.01, "atol": 0.0},
    # -- compression --
    # Basis values against closed forms, float64.
    "basis": {"rtol": 0.0, "atol": 1e-12},
    # Against scipy's complex harmonics up to degree 8 (other recurrences, float64).
    "basis_scipy": {"rtol": 0.0, "atol": 1e-11},
    # Gram matrix of a basis under an exact (Gauss-Legendre) quadrature against the identity.
    "orthonormal": {"rtol": 0.0, "atol": 1e-10},
    # A function inside the basis, fitted with regularization 0 (a float64 least squares).
    "fit_exact": {"rtol": 0.0, "atol": 1e-6},
    # evaluate() at sample directions against reconstruct_view(): float32 in other orders.
    "decode": {"rtol": 1e-5, "atol": 1e-5},
    # One PSNR in dB computed twice (summed in another order, or rounded in a report).
    "psnr_db": {"rtol": 0.0, "atol": 0.01},
    # A mean of 3000 float32 rows (values about 2, spread 10) accumulated block by block.
    "pca_mean": {"rtol": 0.0, "atol": 1e-5},
    # The features' low-pass projection integrates on QUADRATURE (4096) Fibonacci directions.
    "low_pass": {"rtol": 0.0, "atol": 0.02},
    # -- synthesis --
    # Single-precision FFT patch search against float64 brute force: relative to the largest
    # cost (scale).
    "fft_search": {"rtol": 0.0, "atol": 1e-5},
    # A cut's price summed in float32 by the kernels against float64 pairs: a few dozen
    # squared differences of unit-sized values.
    "seam_cost": {"rtol": 0.0, "atol": 1e-4},
    # A figure the metadata rounds to 4 decimals.
    "rounded_4": {"rtol": 0.0, "atol": 1e-4},
    # -- rendering --
    # GL against the CPU reference on the same inputs (float32 arithmetic, GL's own bilinear
    # weights and transcendental functions): relative to the value, with a floor.
    "gl_vs_cpu": {"rtol": 2e-3, "atol": 2e-5},
    # GLSL float32 arithmetic on unit-sized values against float64 numpy (llvmpipe's own
    # sqrt, atan, pow).
    "glsl": {"rtol": 0.0, "atol": 1e-5},
    # The light bases in GLSL (float32 recurrences up to order 8) against float64 numpy:
    # relative to the largest value (scale).
    "glsl_basis": {"rtol": 0.0, "atol": 1e-4},
    # Tone mapping in GLSL against numpy at display values (0 to 1): two float32 roundings.
    "glsl_display": {"rtol": 0.0, "atol": 2e-6},
    # A 4x4-pixel patch under a light twice as far: off the centre its direction, and so the
    # cosine, differs a little.
    "inverse_square": {"rtol": 0.05, "atol": 0.0},
    # The mean over the plane as the light goes down to 40 degrees, relative to the top
    # light's: order-4 SH against the dense BTF.
    "grazing_mean": {"rtol": 0.0, "atol": 0.15},
    # -- viewer (mouse input in pixels) --
    # A light dragged on the canvas: where it lands moves by about 0.01 a pixel.
    "dragged_light": {"rtol": 0.0, "atol": 0.02},
    # A light handle dragged 40 pixels up (20 degrees): within a pixel's worth of degrees.
    "dragged_degrees": {"rtol": 0.0, "atol": 1.0},
    # The view's numbers in the URL: 6 significant digits.
    "url_state": {"rtol": 1e-5, "atol": 1e-9},
    # The page's automatic exposure, from a probe 160 pixels wide, against the headless
    # renderer's from the whole frame (the 99th percentile of fewer pixels; equal at full size).
    "probe_exposure": {"rtol": 0.05, "atol": 0.0},
    # -- import --
    # Angles in degrees from a file's float32 radians.
    "angles_deg": {"rtol": 0.0, "atol": 1e-5},
    # JPEG is lossy: a smooth 8-bit ramp comes back within 2 % (linear).
    "jpeg": {"rtol": 0.0, "atol": 0.02},
    # UTIA's half-float XYZ turned into linear sRGB: the matrix mixes the rounding of the
    # largest channel into the others.
    "half_xyz": {"rtol": 4e-3, "atol": 2e-3},
    # XYZE pixels to linear sRGB by the inverse matrix, in float32.
    "xyz_to_srgb": {"rtol": 1e-4, "atol": 1e-5},
    # BT.601's forward matrix and btflib's 5-digit inverse agree to about 1e-4.
    "bt601": {"rtol": 2e-4, "atol": 2e-4},
    # The logarithmic colour models near black: float32 logarithms of Y + 1e-5, and back.
    "log_dark": {"rtol": 5e-4, "atol": 1e-9},
    # A DFMF file's factors multiplied out: half floats (scalar size 2).
    "dfmf_half": {"rtol": 4e-3, "atol": 1e-3},
    # The same in float32 or float64 (scalar size 4 or 8): the sum of rank-many products.
    "dfmf": {"rtol": 4e-5, "atol": 1e-3},
    # The rank-8 DFMF product of 151 x 151 directions, imported into a float16 store: two
    # roundings of 2^-11, relative to the value and to the value range (scale).
    "dfmf_float16": {"rtol": 2e-3, "atol": 2e-3},
    # Resampled values stored as float16: the weighted sum's rounding, relative to its largest
    # term.
    "resampled_float16": {"rtol": 2e-3, "atol": 1e-3},
}

#: Quadrature error of an integral over the hemisphere with the 4000-point Fibonacci set.
HEMISPHERE_QUADRATURE = 0.01

#: The texel-PCA form, whose light tables are 8-bit: GL filters unorm8 at its own precision
#: (llvmpipe: 8-bit weights, each fetch rounded to 8 bits), so its error against the reference
#: is set by the tables' step (measured 0.75 % RMS, 1.3 % of the maximum): RMS relative to the
#: RMS value, largest relative to the largest value.
GL_VS_CPU_TABLE8 = {"rel_rms": 2e-2, "rel_max": 3e-2}
#: The light table (bilinear over a 32x32 equal-area grid, 8-bit) against the exact
#: decode: RMS relative to the RMS value.
LIGHT_TABLE_REL_RMS = 2e-2
#: Half-float coefficients against the exact decode: RMS relative to the RMS value, within a
#: few half-float steps.
FLOAT16_REL_RMS = 5e-3
#: The dense form (half floats) against the dense BTF's exact interpolation: where the 128x128
#: face tables pick the face that holds the direction, float16 rounding (TOL["float16"]); near
#: a face's edge the table may pick the neighbour, whose clipped weights differ a little (RMS
#: relative to the RMS value, over all pixels).
DENSE_FACE_TABLE_REL_RMS = 1e-2
#: Textures the single-file page derives (float64 sums in another order, rounded once to
#: float32, then to 8 bits or half floats): a value on a rounding tie may land one step apart,
#: so at most this share of the values differs, by one step.
DERIVED_TEXTURE_SHARE = 1e-3
#: Golden images (8-bit sRGB): mean and 99th percentile of the absolute difference, in levels.
GOLDEN_MEAN = 1.5
GOLDEN_P99 = 12

#: Mitsuba (tests/test_mitsuba.py). The false-failure rate of its statistical tests, over all
#: their comparisons together.
MITSUBA_FALSE_FAILURE = 1e-6
#: Mitsuba against the built-in sampler on one gentle heightfield, views and lights up to 45
#: degrees, relative RMS per pair: their diffuse models agree at normal incidence and part
#: towards grazing angles (Mitsuba's rough plastic is brighter; docs/mitsuba.md), plus the
#: noise of 128 samples and what interreflection adds.
MITSUBA_VS_BUILTIN_REL_RMS = 0.15
#: The ratio of the RMS differences between two seeds at 4 and at 16 samples is 2; an RMS over
#: a few thousand values of unequal variance is known to a few per cent.
SPP_NOISE_RATIO = 0.25

#: Compression (relative, unless named absolute).
FIT_REGULARIZED = 2e-2  # relative RMS, default regularization, content decaying with degree
PCA_SUBSPACE = 1e-4  # randomized subspace iteration vs exact eigenvectors (1 - |cos|)
FLOAT16_REL = 2e-3  # half-float storage of the paper preset, relative to the value range
TILED_VS_MEMORY = 1e-4  # RMS, tiled vs in-memory path, relative to the value range
#: The same with 8-bit codes: where principal variances are nearly equal (the big store's
#: second to fourth), the paths' summation orders turn the components a little within their
#: span, and the codes round differently, within the 8-bit step (measured 2.8e-4 there against
#: the 8-bit rounding's own 1.1e-3; half floats 5e-5).
TILED_VS_MEMORY_8BIT = 5e-4
#: How far below the raw-interpolation ceiling the held-out PSNR of the paper preset may lie,
#: in dB (the fit interpolates between lights nearly as well as the raw samples do).
HELDOUT_BELOW_CEILING_DB = 3.0
#: A report's seconds, each rounded to 1 ms: n rounded stages sum to within (n + 1) times this
#: of the rounded total.
SECONDS_ROUNDING = 5e-4


#: The environment's table (trilinear over tangent frames, 8-bit) in GL against the CPU mirror
#: on GL's own fragment inputs: GL filters unorm8 at its own precision, as the light tables
#: (measured 1.2 % RMS, 3.4 % of the maximum; RMS relative to the RMS value, largest relative to
#: the largest value).
GL_VS_CPU_ENV = {"rel_rms": 2e-2, "rel_max": 5e-2}
#: The environment path (table and 8 bits) against the same model lit by the environment
#: exactly (its decode at every pixel of the map above the surface, summed): RMS relative to
#: the RMS value (measured on the texel PCA fitted in the sRGB transfer domain, 16x16: 4.5 %
#: for the pebbles, 9.3 % for the beetle, whose linear light coefficients the affine map from the
#: data fits least well).
ENV_VS_MODEL_REL_RMS = 0.12
#: The paper's preset lit by an environment against the dense BTF lit by it (the independent
#: reference), per built-in material, on the plane under the studio, sky and white
#: environments, 16x16 texels: RMS relative to the RMS value. Measured: pebbles 1.7-6.1 %,
#: weave 2.4-9.5 %, leather 1.6-5.8 %; the beetle's iridescent highlights escape light SH of
#: order 4 (17-86 %, the sun's highlight the worst), as they do under a point light.
ENV_VS_DENSE_REL_RMS = {
    "pebbles": {"studio": 0.04, "sky": 0.1, "white": 0.08},
    "weave": {"studio": 0.05, "sky": 0.14, "white": 0.08},
    "leather": {"studio": 0.04, "sky": 0.1, "white": 0.08},
    "beetle": {"studio": 0.45, "sky": 1.0, "white": 0.25},
}
#: The dense reference's quadrature (the map's pixels, the measured lights interpolated) of a
#: Lambertian BTF under a uniform environment against the exact value (rho / pi): relative.
ENV_LAMBERT = 3e-2


def assert_close(
    actual: ArrayLike, expected: ArrayLike, kind: str, *, scale: float = 1.0, err_msg: str = ""
) -> None:
    """``actual`` equals ``expected`` within ``TOL[kind]``, its absolute part times ``scale``."""
    tol = TOL[kind]
    np.testing.assert_allclose(
        actual, expected, rtol=tol["rtol"], atol=tol["atol"] * scale, err_msg=err_msg
    )
