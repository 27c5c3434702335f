"""One table of numerical tolerances for the whole suite (per dtype, and per kind of check).

Prefer fixing test data over relaxing these.
"""

TOL = {
    "float64": {"rtol": 1e-10, "atol": 1e-12},
    "float32": {"rtol": 1e-5, "atol": 1e-6},
    # float16 storage: 11-bit mantissa, so about 5e-4 relative.
    "float16": {"rtol": 1e-3, "atol": 1e-4},
    # Direction lookups built from float64 geometry.
    "directions": {"rtol": 0.0, "atol": 1e-9},
}

#: Quadrature error of an integral over the hemisphere with the 4000-point Fibonacci set.
HEMISPHERE_QUADRATURE = 0.01

#: Rendering. GL against the CPU reference on the same inputs (float32 arithmetic, GL's own
#: bilinear weights and transcendental functions): relative to the value, with a floor.
GL_VS_CPU = {"rtol": 2e-3, "atol": 2e-5}
#: The texel-PCA form, whose light tables are 8-bit: GL filters unorm8 at its own precision
#: (llvmpipe: 8-bit weights, each fetch rounded to 8 bits), so its error against the reference
#: is set by the tables' step (measured 0.75 % RMS, 1.3 % of the maximum): RMS relative to the
#: RMS value, largest relative to the largest value.
GL_VS_CPU_TABLE8 = {"rel_rms": 2e-2, "rel_max": 3e-2}
#: The light table (bilinear over a 32x32 equal-area grid, 8-bit) against the exact
#: decode: RMS relative to the RMS value.
LIGHT_TABLE_REL_RMS = 2e-2
#: The dense form (half floats) against the dense BTF's exact interpolation: where the 128x128
#: face tables pick the face that holds the direction, float16 rounding (TOL["float16"]); near
#: a face's edge the table may pick the neighbour, whose clipped weights differ a little (RMS
#: relative to the RMS value, over all pixels).
DENSE_FACE_TABLE_REL_RMS = 1e-2
#: Golden images (8-bit sRGB): mean and 99th percentile of the absolute difference, in levels.
GOLDEN_MEAN = 1.5
GOLDEN_P99 = 12

#: Compression (absolute, unless named relative).
BASIS_EXACT = 1e-12  # basis values vs closed forms and scipy, float64
ORTHONORMAL = 1e-10  # Gram matrix of a basis under an exact quadrature vs identity
FIT_EXACT = 1e-6  # a function inside the basis, fitted with regularization 0
FIT_REGULARIZED = 2e-2  # relative RMS, default regularization, content decaying with degree
PCA_SUBSPACE = 1e-4  # randomized subspace iteration vs exact eigenvectors (1 - |cos|)
FLOAT16_REL = 2e-3  # half-float storage of the paper preset, relative to the value range
DECODE_CONSISTENT = 1e-5  # evaluate() at sample directions vs reconstruct_view(), float32
TILED_VS_MEMORY = 1e-4  # RMS, tiled vs in-memory path, relative to the value range
#: The same with 8-bit codes: where principal variances are nearly equal (the big store's
#: second to fourth), the paths' summation orders turn the components a little within their
#: span, and the codes round differently, within the 8-bit step (measured 2.8e-4 there against
#: the 8-bit rounding's own 1.1e-3; half floats 5e-5).
TILED_VS_MEMORY_8BIT = 5e-4
