"""Environment lighting through the light coefficients (the payoff of precomputed radiance
transfer): an environment map, and its table for one material.

An :class:`Environment` is an equirectangular map of linear radiance around the object: row 0
looks up (+y), columns turn from +z towards +x (as orbits do), the centre of the map looks along
+z. At a surface point whose tangent frame (t, b, n) is the rotation R, the shaded value is

    E = integral over the upper hemisphere of L(R w) f(w) dw = sum_k x_k L_k(R),
    L_k(R) = integral over the upper hemisphere of L(R w) y_k(w) dw,

f the BTF (its values carry the cosine: radiance per unit irradiance normal to the light), x_k
the texel's light coefficients after the view interpolation, y_k the bundle's basis (SH or HSH).
The integral is a sum over the map's pixels (downsampled to :data:`ENV_PIXELS`, each weighted by
its solid angle), restricted exactly to the pixels above the surface, so no light comes from
below and the environment needs no order of its own.

The frame is parametrized by Euler angles about the environment's up axis, R = Rz(phi) Ry(theta)
Rz(psi) in the coordinates (z_world, x_world, y_world): (theta, phi) place the normal, psi turns
the tangent away from the normal's meridian. Turning the frame about its normal turns each band
of the basis by m psi, so the sums are made on a (theta, phi) grid and turned to every psi
exactly. The table holds, per frame of a (theta, phi, psi) grid (:data:`ENV_GRID`), what the
shader dots with the texel's data: the K x 3 coefficients L_k for the per-view form; for the
texel-PCA form, per view sample v and component m, ``sum_k G_v[m, k, c] L_k``, G_v mapping the
texel's data to the light coefficients of its BTF in linear radiance (for a bundle fitted in the
sRGB transfer domain, where they are not linear in the data, the affine map that fits the
sample's texels best; :func:`_pca_light_functions`). Last comes the irradiance of the upper
hemisphere (``Phi``): a per-view bundle fitted in the sRGB transfer domain is decoded as
``Phi srgb_to_linear(e / Phi)`` (exact where the BTF is constant over the lit directions).
``shaders/environment.glsl`` reads the table with trilinear filtering, a tile per value group,
8-bit with a scale and offset per group.
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._atomic import open_regular
from ..errors import BtfquiltError, did_you_mean
from .material import RenderMaterial, Texture

__all__ = [
    "BUILTIN_ENVIRONMENTS",
    "ENV_GRID",
    "ENV_PIXELS",
    "Environment",
    "EnvironmentTable",
    "background_map",
    "builtin_environment",
    "env_defines",
    "environment_frame",
    "environment_pixels",
    "frame_angles",
    "frame_matrices",
    "grid_angles",
    "grid_coefficients",
    "hemisphere_coefficients",
    "load_environment",
    "resolve_environment",
]

F32 = NDArray[np.float32]
F64 = NDArray[np.float64]

#: The frame grid of the table: (theta, phi, psi) samples.
ENV_GRID = (16, 32, 16)
#: The map's resolution for the sums over directions (columns, rows), area-averaged.
ENV_PIXELS = (128, 64)
#: The largest map read (columns), and file.
MAX_ENV_EDGE = 16384
MAX_ENV_BYTES = 1 << 30
BUILTIN_ENVIRONMENTS = ("studio", "sky", "white")
#: A 3D texture's edge that WebGL2 desktop drivers give (the guaranteed minimum is 256).
_TEXTURE_EDGE = 2048


# -- directions and frames ---------------------------------------------------------------------


def _polar(d_world: ArrayLike) -> F64:
    """World vectors in the environment's polar coordinates (z_world, x_world, y_world)."""
    d = np.asarray(d_world, dtype=np.float64)
    return d[..., [2, 0, 1]]


def _rotation_y(deg: float) -> F64:
    """The world rotation about +y by ``deg`` degrees, from +z towards +x."""
    a = math.radians(deg)
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def environment_frame(rotation_deg: float = 0.0) -> F32:
    """The matrix taking world vectors to the polar coordinates of an environment turned by
    ``rotation_deg`` about +y (the map's centre then looks that far from +z towards +x)."""
    to_polar = np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
    return (to_polar @ _rotation_y(-rotation_deg)).astype(np.float32)


def frame_angles(normal: ArrayLike, tangent: ArrayLike) -> F64:
    """(theta, phi, psi) of tangent frames given by their normals and tangents (n, 3) in the
    environment's polar coordinates (``environment.glsl``'s ``env_angles``)."""
    n = np.asarray(normal, dtype=np.float64).reshape(-1, 3)
    n = n / np.linalg.norm(n, axis=1, keepdims=True)
    t = np.asarray(tangent, dtype=np.float64).reshape(-1, 3)
    t = t - n * np.einsum("ni,ni->n", n, t)[:, None]
    t = t / np.maximum(np.linalg.norm(t, axis=1, keepdims=True), 1e-30)
    theta = np.arccos(np.clip(n[:, 2], -1.0, 1.0))
    phi = np.arctan2(n[:, 1], n[:, 0])
    ct, st, cp, sp = np.cos(theta), np.sin(theta), np.cos(phi), np.sin(phi)
    e_theta = np.stack([ct * cp, ct * sp, -st], axis=1)
    e_phi = np.stack([-sp, cp, np.zeros_like(sp)], axis=1)
    psi = np.arctan2(np.einsum("ni,ni->n", t, e_phi), np.einsum("ni,ni->n", t, e_theta))
    return np.stack([theta, np.mod(phi, 2 * np.pi), np.mod(psi, 2 * np.pi)], axis=1)


def frame_matrices(angles: ArrayLike) -> F64:
    """Rotations R = Rz(phi) Ry(theta) Rz(psi) (n, 3, 3) of (theta, phi, psi) (n, 3): columns
    t, b, n in polar coordinates."""
    a = np.asarray(angles, dtype=np.float64).reshape(-1, 3)

    def rz(x: F64) -> F64:
        c, s, z, o = np.cos(x), np.sin(x), np.zeros_like(x), np.ones_like(x)
        return np.stack([np.stack([c, -s, z], -1), np.stack([s, c, z], -1),
                         np.stack([z, z, o], -1)], -2)  # fmt: skip

    def ry(x: F64) -> F64:
        c, s, z, o = np.cos(x), np.sin(x), np.zeros_like(x), np.ones_like(x)
        return np.stack([np.stack([c, z, s], -1), np.stack([z, o, z], -1),
                         np.stack([-s, z, c], -1)], -2)  # fmt: skip

    return rz(a[:, 1]) @ ry(a[:, 0]) @ rz(a[:, 2])


def _pixel_directions(cols: int, rows: int) -> tuple[F64, F64]:
    """Polar-coordinate directions (rows, cols, 3) of an equirectangular map's pixel centres,
    and their solid angles (rows,)."""
    theta = (np.arange(rows) + 0.5) * np.pi / rows
    phi = (np.arange(cols) + 0.5) * 2 * np.pi / cols
    st, ct = np.sin(theta)[:, None], np.cos(theta)[:, None]
    d = np.stack(np.broadcast_arrays(st * np.cos(phi), st * np.sin(phi), ct), axis=-1)
    edges = np.cos(np.arange(rows + 1) * np.pi / rows)
    return d, (edges[:-1] - edges[1:]) * 2 * np.pi / cols


# -- the environment -----------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class Environment:
    """An equirectangular map of linear radiance (rows, cols, 3), cols = 2 rows."""

    name: str
    radiance: F32
    _small: dict[tuple[int, int], F32] = field(default_factory=dict, repr=False)

    def __post_init__(self) -> None:
        r = self.radiance
        if r.ndim != 3 or r.shape[2] != 3 or r.shape[1] != 2 * r.shape[0] or r.shape[0] < 2:
            raise BtfquiltError(
                f"expected an equirectangular map (width twice the height, RGB), got "
                f"{'x'.join(map(str, r.shape[1::-1]))}",
                path=self.name,
                field="environment",
            )
        if not (np.all(np.isfinite(r)) and r.min() >= 0):
            raise BtfquiltError(
                "expected finite, non-negative radiance", path=self.name, field="environment"
            )

    def downsampled(self, pixels: tuple[int, int] = ENV_PIXELS) -> F32:
        """The map area-averaged to ``pixels`` (cols, rows) where it is larger (each output
        pixel the mean radiance over its solid angle)."""
        cols, rows = pixels
        if pixels not in self._small:
            r = self.radiance.astype(np.float64)
            h, w = r.shape[:2]
            if h > rows and h % rows == 0:
                f = h // rows
                weight = np.sin((np.arange(h) + 0.5) * np.pi / h)[:, None, None]
                sums = (r * weight).reshape(rows, f, cols, f, 3).sum(axis=(1, 3))
                r = sums / weight.reshape(rows, f).sum(axis=1)[:, None, None] / f
            elif h != rows:  # not a multiple: nearest texel of the pixel centres
                yy = np.minimum((np.arange(rows) + 0.5) * h // rows, h - 1).astype(np.intp)
                xx = np.minimum((np.arange(cols) + 0.5) * w // cols, w - 1).astype(np.intp)
                r = r[yy][:, xx]
            self._small[pixels] = r.astype(np.float32)
        return self._small[pixels]

    def irradiance(self, normal_world: ArrayLike = (0.0, 1.0, 0.0)) -> F64:
        """The irradiance (3,) on a surface facing ``normal_world`` (the cosine-weighted sum of
        the upper hemisphere)."""
        r = self.downsampled().astype(np.float64)
        d, solid = _pixel_directions(r.shape[1], r.shape[0])
        cos = np.maximum(d @ _polar(_unit(normal_world)), 0.0)
        return np.einsum("hw,hwc->c", cos * solid[:, None], r)


def _unit(v: ArrayLike) -> F64:
    v = np.asarray(v, dtype=np.float64)
    return v / np.linalg.norm(v)


def _normalized(name: str, radiance: F64) -> Environment:
    """An environment scaled so that a surface facing up receives irradiance 1 (the point
    lights' convention), in float32."""
    env = Environment(name, radiance.astype(np.float32))
    e = env.irradiance()
    return Environment(name, (radiance / e.mean()).astype(np.float32))


def background_map(
    env: Environment, intensity: float = 1.0, cols: int = 1024
) -> NDArray[np.float16]:
    """The map as the background shows it: at most ``cols`` wide, times ``intensity``,
    (rows, cols, 4) float16 (alpha 1)."""
    cols = min(cols, env.radiance.shape[1])
    rgb = env.downsampled((cols, cols // 2)) * np.float32(intensity)
    out = np.ones((*rgb.shape[:2], 4), np.float16)
    out[..., :3] = np.minimum(rgb, 65000.0)
    return out


def builtin_environment(name: str, rows: int = 128) -> Environment:
    """A built-in environment, made by code: ``studio`` (soft boxes in a dark room), ``sky``
    (a clear sky with a sun) or ``white`` (uniform). Each gives irradiance 1 facing up."""
    d, _ = _pixel_directions(2 * rows, rows)
    x, y, z = d[..., 1], d[..., 2], d[..., 0]  # world axes
    if name == "white":
        return _normalized(name, np.ones((rows, 2 * rows, 3)))
    if name == "sky":
        up = np.maximum(y, 0.0)
        zenith, horizon = np.array([0.16, 0.32, 0.75]), np.array([0.75, 0.85, 1.0])
        sky = zenith + (horizon - zenith) * (1.0 - up[..., None]) ** 3
        ground = np.array([0.16, 0.14, 0.12]) * (0.3 + 0.7 * np.clip(-y, 0, 1))[..., None] ** 0.2
        rad = np.where((y >= 0)[..., None], sky, ground * 0.25)
        sun = _unit((math.sin(math.radians(40)), math.sin(math.radians(40)),
                     math.cos(math.radians(40))))  # fmt: skip
        cos = np.clip(x * sun[0] + y * sun[1] + z * sun[2], -1.0, 1.0)
        angle = np.degrees(np.arccos(cos))
        disc = np.clip((2.0 - angle) / 0.5, 0.0, 1.0)  # a 2-degree sun, soft-edged
        rad = rad + 2500.0 * disc[..., None] * np.array([1.0, 0.95, 0.85])
        return _normalized(name, rad)
    if name == "studio":
        rad = np.full((rows, 2 * rows, 3), 0.015) * (0.5 + 0.5 * np.clip(y, 0, 1))[..., None]

        def softbox(azimuth: float, elevation: float, width: float, height: float,
                    power: float, color: tuple[float, float, float]) -> None:  # fmt: skip
            az, el = math.radians(azimuth), math.radians(elevation)
            c = np.array([math.cos(el) * math.sin(az), math.sin(el), math.cos(el) * math.cos(az)])
            right = (
                _unit(np.cross((0.0, 1.0, 0.0), c))
                if abs(c[1]) < 0.99
                else np.array([1.0, 0.0, 0.0])
            )
            upv = np.cross(c, right)
            front = x * c[0] + y * c[1] + z * c[2]
            u = (x * right[0] + y * right[1] + z * right[2]) / np.maximum(front, 1e-6)
            v = (x * upv[0] + y * upv[1] + z * upv[2]) / np.maximum(front, 1e-6)
            edge = np.minimum(width - np.abs(u), height - np.abs(v)) / 0.04
            inside = (front > 0) * np.clip(edge, 0.0, 1.0)
            rad[...] += power * inside[..., None] * np.asarray(color)

        softbox(40.0, 35.0, 0.35, 0.25, 9.0, (1.0, 0.97, 0.92))  # key, warm
        softbox(-110.0, 20.0, 0.3, 0.4, 3.0, (0.85, 0.92, 1.0))  # fill, cool
        softbox(0.0, 85.0, 0.45, 0.45, 4.0, (1.0, 1.0, 1.0))  # overhead
        softbox(170.0, 15.0, 0.12, 0.5, 6.0, (1.0, 1.0, 1.0))  # rim strip
        return _normalized(name, rad)
    raise BtfquiltError(
        f"unknown environment {name!r}; expected one of {', '.join(BUILTIN_ENVIRONMENTS)} "
        "or an .hdr / .exr file" + did_you_mean(name, BUILTIN_ENVIRONMENTS),
        field="--env",
    )


def load_environment(path: str | os.PathLike[str]) -> Environment:
    """An equirectangular ``.hdr`` (Radiance RGBE) or ``.exr`` (OpenEXR) map of linear
    radiance, as it is (no normalization: its own units)."""
    from ..io._images import open_image

    path = Path(path)
    if path.suffix.lower() not in (".hdr", ".exr", ".pic"):
        raise BtfquiltError(
            "expected an equirectangular .hdr or .exr map", path=path, field="--env"
        )

    def refused(mode: int) -> BtfquiltError:
        return BtfquiltError("not a regular file; expected an environment map", path=path)

    def unreadable(e: OSError) -> BtfquiltError:
        if isinstance(e, FileNotFoundError):
            return BtfquiltError("no such file", path=path, field="--env")
        return BtfquiltError(f"cannot read ({e.strerror or e})", path=path, field="--env")

    with open_regular(path, refused=refused, unreadable=unreadable) as f:
        if os.fstat(f.fileno()).st_size > MAX_ENV_BYTES:
            raise BtfquiltError(f"over {MAX_ENV_BYTES} bytes", path=path, field="--env")
        data = f.read()
    image = open_image(data, str(path))
    if image.kind not in ("hdr", "exr"):
        raise BtfquiltError(
            f"a {image.kind} image; expected linear radiance (.hdr or .exr)", path=path
        )
    rows, cols = image.size
    if cols != 2 * rows or cols > MAX_ENV_EDGE:
        raise BtfquiltError(
            f"{cols}x{rows} pixels; expected an equirectangular map, width twice the height, "
            f"at most {MAX_ENV_EDGE} wide",
            path=path,
            field="size",
        )
    rgb = image.decode()
    if rgb.min() < 0:
        raise BtfquiltError("negative radiance in the map", path=path)
    return Environment(path.name, rgb)


def resolve_environment(spec: str) -> Environment:
    """A built-in name or a map file."""
    if spec in BUILTIN_ENVIRONMENTS:
        return builtin_environment(spec)
    if Path(spec).suffix.lower() in (".hdr", ".exr", ".pic") or Path(spec).exists():
        return load_environment(spec)
    return builtin_environment(spec)  # the unknown name's error


# -- the table for one material ------------------------------------------------------------------


def _turn_bands(coef: F64, psi: F64, order: int) -> F64:
    """Coefficients (..., K, c) of a function on the hemisphere, for frames turned by ``psi``
    (p,) about the normal: (p, ..., K, c). Index l (l + 1) + m: cos m phi for m > 0, sin for
    m < 0, as in ``basis.glsl``."""
    out = np.broadcast_to(coef, (len(psi), *coef.shape)).copy()
    shape = (len(psi),) + (1,) * (coef.ndim - 1)
    for deg in range(order):
        for m in range(1, deg + 1):
            c, s = np.cos(m * psi).reshape(shape), np.sin(m * psi).reshape(shape)
            a, b = coef[..., deg * (deg + 1) + m, :], coef[..., deg * (deg + 1) - m, :]
            out[..., deg * (deg + 1) + m, :] = c * a + s * b
            out[..., deg * (deg + 1) - m, :] = c * b - s * a
    return out


def environment_pixels(env: Environment, pixels: tuple[int, int] = ENV_PIXELS) -> tuple[F64, F64]:
    """The map's pixels as directions (P, 3) in polar coordinates and radiance times solid
    angle (P, 3): the quadrature of every sum over the environment."""
    r = env.downsampled(pixels).astype(np.float64).reshape(-1, 3)
    d, solid = _pixel_directions(pixels[0], pixels[1])
    return d.reshape(-1, 3), r * np.repeat(solid, pixels[0])[:, None]


def hemisphere_coefficients(
    env: Environment, basis: Any, angles: ArrayLike, pixels: tuple[int, int] = ENV_PIXELS
) -> F64:
    """L_k (n, K + 1, 3) at frames (theta, phi, psi) (n, 3): the environment's radiance over
    each frame's upper hemisphere projected on ``basis``, and last the hemisphere's
    irradiance Phi (the integral of the radiance alone), summed over the map's pixels."""
    d, weighted = environment_pixels(env, pixels)
    frames = frame_matrices(angles)
    out = np.zeros((len(frames), basis.count + 1, 3))
    for i, rot in enumerate(frames):
        local = d @ rot  # R^T d: the directions in the frame
        up = local[:, 2] > 0
        y = basis(local[up])  # (P_up, K)
        out[i, :-1] = y.T @ weighted[up]
        out[i, -1] = weighted[up].sum(axis=0)
    return out


def grid_coefficients(
    env: Environment,
    basis: Any,
    grid: tuple[int, int, int] = ENV_GRID,
    pixels: tuple[int, int] = ENV_PIXELS,
) -> F64:
    """:func:`hemisphere_coefficients` (theta, phi, K + 1, 3) at psi = 0 on the table's (theta,
    phi) samples. Turning the normal about the polar axis by a whole number of the map's
    columns shifts the map by as many, so the basis is evaluated once per theta."""
    theta, phi, _ = grid_angles(grid)
    step = pixels[0] / grid[1]  # map columns per phi sample; the samples sit half a step in
    if step % 2 or pixels[0] % grid[1]:
        raise BtfquiltError(
            f"the map's {pixels[0]} columns are not an even multiple of {grid[1]}", field="grid"
        )
    d, weighted = environment_pixels(env, pixels)
    cols = pixels[0]
    rows = weighted.reshape(pixels[1], cols, 3)
    shifted = np.stack(
        [np.roll(rows, -int((i + 0.5) * step), axis=1).reshape(-1, 3) for i in range(len(phi))],
        axis=1,
    )  # (P, phi, 3): the map as each phi sample's frame sees it at phi = 0
    out = np.zeros((len(theta), len(phi), basis.count + 1, 3))
    for i, rot in enumerate(frame_matrices(np.stack([theta, 0 * theta, 0 * theta], axis=1))):
        local = d @ rot
        up = local[:, 2] > 0
        y = basis(local[up])  # (P_up, K)
        out[i, :, :-1] = np.einsum("pk,pfc->fkc", y, shifted[up], optimize=True)
        out[i, :, -1] = shifted[up].sum(axis=0)
    return out


def grid_angles(grid: tuple[int, int, int] = ENV_GRID) -> tuple[F64, F64, F64]:
    """The table's sample angles: theta (from pole to pole: a normal along the up axis, as a
    level floor's, is a sample), phi (column centres), psi (from 0, the last sample 2 pi, equal
    to the first)."""
    nt, nphi, npsi = grid
    theta = np.arange(nt) * np.pi / (nt - 1)
    phi = (np.arange(nphi) + 0.5) * 2 * np.pi / nphi
    psi = np.arange(npsi + 1) * 2 * np.pi / npsi
    return theta, phi, psi


@dataclass(eq=False)
class EnvironmentTable:
    """One environment laid out for one material: a 3D texture of tiles, its dequantization
    per tile group, and the defines of ``environment.glsl``.

    ``values`` (tiles, psi, theta, phi + 2, 4): the dequantized table as the shader reads it
    (the CPU reference's view): tile ``t`` of group ``group[t]``; the first and last phi
    columns repeat the other end (the wrap)."""

    environment: Environment
    intensity: float
    texture: Texture
    uniforms: dict[str, F32]
    defines: dict[str, int]
    values: F32
    info: dict[str, Any]

    @classmethod
    def build(
        cls,
        env: Environment,
        mat: RenderMaterial,
        *,
        intensity: float = 1.0,
        grid: tuple[int, int, int] = ENV_GRID,
        pixels: tuple[int, int] = ENV_PIXELS,
    ) -> EnvironmentTable:
        """The table of ``env`` (times ``intensity``) for ``mat`` (a compressed form)."""
        if mat.model is None:
            raise BtfquiltError(
                "environment lighting needs a compressed material (the dense form is lit by "
                "point lights)",
                field="--env",
            )
        if not (math.isfinite(intensity) and 0 < intensity <= 1e12):
            raise BtfquiltError(
                f"expected > 0 and <= 1e12, got {intensity!r}", field="--env-intensity"
            )
        model = mat.model
        basis, order = model.basis, model.basis.order
        k = basis.count
        psi = grid_angles(grid)[2]
        a = grid_coefficients(env, basis, grid, pixels) * intensity  # (theta, phi, K+1, 3)
        coef = _turn_bands(a[..., :k, :], psi, order)  # (psi, theta, phi, K, 3)
        irr = np.broadcast_to(a[..., k, :], (*coef.shape[:3], 3))
        if mat.pca:
            groups = mat.defines["TEXEL_LAYERS"]
            gvec = _pca_light_functions(mat)  # (V, 4 G, K, 3)
            # (psi, theta, phi, V, 4G, 3) -> tiles (v, c, g) of 4 slots
            nv, nm = gvec.shape[:2]
            frames = coef.reshape(-1, k, 3)
            h = np.stack(  # (V, c, 4G, frames): a product of matrices per channel
                [(gvec[..., c].reshape(nv * nm, k) @ frames[..., c].T).reshape(nv, nm, -1)
                 for c in range(3)], axis=1)  # fmt: skip
            h = h.reshape(nv, 3, nm, *coef.shape[:3])
            h = h.reshape(nv, 3, groups, 4, *h.shape[3:])  # (v, c, g, slot, psi, theta, phi)
            tiles = h.reshape(nv * 3 * groups, 4, *h.shape[4:]).transpose(0, 2, 3, 4, 1)
            # tile (v, c, g) dequantized by group 3 g + c, as the light table
            group = np.tile((3 * np.arange(groups)[None] + np.arange(3)[:, None]).ravel(), nv)
        else:
            layers = mat.defines["VIEW_LAYERS"]
            flat_kc = np.zeros((*coef.shape[:3], 4 * layers))
            flat_kc[..., : 3 * k] = coef.reshape(*coef.shape[:3], 3 * k)  # slot 3 k + c
            tiles = flat_kc.reshape(*coef.shape[:3], layers, 4).transpose(3, 0, 1, 2, 4)
            group = np.arange(layers)
        n_groups = int(group.max()) + 1
        phi_tile = np.zeros((1, *coef.shape[:3], 4))
        phi_tile[0, ..., :3] = irr
        tiles = np.concatenate([tiles, phi_tile]).astype(np.float32)  # (tiles, psi, theta, phi, 4)
        group = np.append(group, n_groups)
        tiles = np.concatenate([tiles[..., -1:, :], tiles, tiles[..., :1, :]], axis=3)  # wrap
        lo = np.zeros((n_groups + 1, 4))
        span = np.zeros((n_groups + 1, 4))
        for gi in range(n_groups + 1):
            lo[gi], span[gi] = _zero_code(tiles[group == gi])
        safe = np.where(span > 0, span, 1.0)
        q = np.rint((tiles - lo[group, None, None, None]) * (255.0 / safe[group, None, None, None]))
        q = q.clip(0, 255).astype(np.uint8)
        values = lo[group, None, None, None] + span[group, None, None, None] * (q / 255.0)
        defines = env_defines(mat.defines, grid)
        assert defines["ENV_TILES"] == len(tiles) and defines["ENV_GROUPS"] == n_groups
        texture = _atlas(q, defines["ENV_TILES_X"])
        uniforms = {
            "u_env_offset": lo.astype(np.float32),
            "u_env_scale": span.astype(np.float32),
        }
        info = {
            "name": env.name,
            "grid": list(grid),
            "pixels": list(pixels),
            "tiles": len(tiles),
            "bytes": int(q.nbytes),
            "intensity": intensity,
        }
        return cls(env, intensity, texture, uniforms, defines, values.astype(np.float32), info)


def _pca_light_functions(mat: RenderMaterial, texels: int = 128, grid: int = 12) -> F64:
    """G_v[m, k, c] (V, 4G, K, 3) of the texel-PCA form: what the texel's data (the components
    as the material keeps them, the mean's constant in slot M, zero padding) map to, the light
    coefficients of its BTF in linear radiance.

    Fitted in linear radiance, ``sum_j U[v, j] (components | mean)[m, j]``. Fitted in the sRGB
    transfer domain, the light coefficients of the decoded (linear) BTF are not linear in the
    data; per view sample, the affine map from the data to them that fits best (least squares)
    over ``texels`` texels of the sample, their BTF decoded on a ``grid``-square equal-area grid
    of light directions and fitted there."""
    model = mat.model
    assert model is not None and model.components is not None and model.mean is not None
    m = model.components.shape[0]
    j, k = model.n_view_weights, model.basis.count
    vecs = np.concatenate([model.components, model.mean[None]]).reshape(m + 1, j, k, 3)
    u = np.eye(j) if model.view_factor is None else model.view_factor.astype(np.float64)
    out = np.zeros((len(model.views), 4 * mat.defines["TEXEL_LAYERS"], k, 3))
    out[:, : m + 1] = np.einsum("vj,mjkc->vmkc", u, vecs.astype(np.float64))
    if not mat.defines["TRANSFER_SRGB"]:
        return out
    from ..color import srgb_inverse_transfer
    from ..directions import square_to_hemisphere

    c = (np.arange(grid) + 0.5) / grid
    sq = np.stack(np.meshgrid(c, c), axis=-1).reshape(-1, 2)
    y = model.basis(square_to_hemisphere(sq)).astype(np.float32)  # (Q, K)
    fit = np.linalg.pinv(y)  # (K, Q): least squares on the grid
    data = mat.sample_data[:: max(1, len(mat.sample_data) // texels)]  # (n, 4G)
    pinv = np.linalg.pinv(data)  # (4G, n): the least-squares map, the same for every view
    out32 = out.astype(np.float32)
    for v in range(len(out)):
        d = (y @ out32[v].transpose(1, 0, 2).reshape(k, -1)).reshape(len(y), -1, 3)  # (Q, 4G, 3)
        s = (data @ d.transpose(1, 0, 2).reshape(data.shape[1], -1)).reshape(len(data), -1, 3)
        lin = np.maximum(srgb_inverse_transfer(s), 0.0)  # (n, Q, 3)
        target = (fit @ lin.transpose(1, 0, 2).reshape(len(y), -1)).reshape(k, len(data), 3)
        out[v] = (pinv @ target.transpose(1, 0, 2).reshape(len(data), -1)).reshape(-1, k, 3)
    return out


def _zero_code(values: F32) -> tuple[F64, F64]:
    """The 8-bit range (offset, span) per slot of ``values`` (..., 4) in which 0 is a code, so
    that no light reads as exactly none."""
    lo = np.minimum(values.min(axis=(0, 1, 2, 3)), 0.0).astype(np.float64)
    hi = np.maximum(values.max(axis=(0, 1, 2, 3)), 0.0).astype(np.float64)
    step = (hi - lo) / 254.0
    zero = np.ceil(-lo / np.where(step > 0, step, 1.0))
    return -zero * step, 255.0 * step


def env_defines(
    defines: Mapping[str, int], grid: tuple[int, int, int] = ENV_GRID
) -> dict[str, int]:
    """The ``ENV_`` defines of ``environment.glsl`` for a material of ``defines`` (its form's
    layout of tiles); every program of the shader library needs them."""
    d = defines
    if d["DECODE_DENSE"]:
        groups = 1
    elif d["DECODE_PCA"]:
        groups = 3 * d["TEXEL_LAYERS"]
    else:
        groups = d["VIEW_LAYERS"]
    tiles = (d["VIEW_COUNT"] * groups if d["DECODE_PCA"] and not d["DECODE_DENSE"] else groups) + 1
    return {
        "ENV_THETA": grid[0],
        "ENV_PHI": grid[1],
        "ENV_PSI": grid[2],
        "ENV_GROUPS": groups,
        "ENV_TILES": tiles,
        "ENV_TILES_X": max(1, min(tiles, _TEXTURE_EDGE // (grid[1] + 2))),
    }


def _atlas(q: NDArray[np.uint8], across: int) -> Texture:
    """Tiles (n, psi, theta, phi, 4) side by side in a 3D texture (psi along z), ``across``
    tiles a row: (depth, rows, cols, 4)."""
    n, depth, rows, cols, _ = q.shape
    down = -(-n // across)
    if down * rows > _TEXTURE_EDGE:
        raise BtfquiltError(
            f"an environment table of {n} tiles does not fit a {_TEXTURE_EDGE}-texel 3D "
            "texture; use fewer texel components (--components)",
            field="components",
        )
    atlas = np.zeros((depth, down * rows, across * cols, 4), np.uint8)
    for t in range(n):
        y, x = divmod(t, across)
        atlas[:, y * rows : (y + 1) * rows, x * cols : (x + 1) * cols] = q[t]
    return Texture([atlas], "rgba8", False, "linear", volume=True)
