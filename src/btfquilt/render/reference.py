"""The CPU reference (numpy): the shaders' math for given surface points.

Each function mirrors one GLSL file (named in its docstring), so that the tests can hold the GL
image against it point by point, and it against ground truth from the dense BTF
(:func:`ground_truth`). Inputs are what the fragment stage receives: output texel coordinates
``st`` (x along columns, y down the rows) with their screen-space footprint ``lod``, and
tangent-space view and light vectors.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..btf import BTF
from ..color import linear_to_srgb, srgb_inverse_transfer
from ..directions import hemisphere_to_square
from ..quilting_map import QuiltingMap
from .environment import Environment, EnvironmentTable, environment_pixels, frame_matrices
from .material import RenderMaterial

__all__ = [
    "Taps",
    "display",
    "environment_ground_truth",
    "evaluate",
    "evaluate_dense",
    "evaluate_env",
    "evaluate_env_exactly",
    "ground_truth",
    "light_weights",
    "radiance",
    "view_weights",
]

F32 = NDArray[np.float32]
FILTERS = {"nearest": 0, "bilinear": 1, "full": 2}
TONEMAPS = {"clip": 0, "reinhard": 1, "aces": 2}


def _unit(v: ArrayLike) -> NDArray[np.float64]:
    v = np.asarray(v, dtype=np.float64)
    return v / np.maximum(np.linalg.norm(v, axis=-1, keepdims=True), 1e-30)


def _face_weights(
    mat: RenderMaterial, faces: str, dirs: str, count: int, d: ArrayLike
) -> tuple[NDArray[np.intp], F32]:
    """``views.glsl``: the face of table ``faces`` around each direction (n, 3), and the
    barycentric weights (n, 3) in it among ``dirs``, the ghost ``count`` dropped."""
    d = _unit(d).reshape(-1, 3)
    table = mat.textures[faces].levels[0]
    res = table.shape[0]
    cell = np.clip((hemisphere_to_square(d) * res).astype(np.intp), 0, res - 1)
    idx = table[cell[:, 1], cell[:, 0], :3].astype(np.intp)
    vecs = mat.uniforms[dirs].astype(np.float64)
    a, b, c = vecs[idx[:, 0]], vecs[idx[:, 1]], vecs[idx[:, 2]]
    det = np.einsum("ni,ni->n", a, np.cross(b, c))
    w = (
        np.stack(
            [
                np.einsum("ni,ni->n", d, np.cross(b, c)),
                np.einsum("ni,ni->n", d, np.cross(c, a)),
                np.einsum("ni,ni->n", d, np.cross(a, b)),
            ],
            axis=1,
        )
        / det[:, None]
    )
    w = np.maximum(w, 0.0) * (idx != count)
    w /= np.maximum(w.sum(axis=1, keepdims=True), 1e-20)
    return np.minimum(idx, count - 1), w.astype(np.float32)


def view_weights(mat: RenderMaterial, view: ArrayLike) -> tuple[NDArray[np.intp], F32]:
    """``views.glsl``: enclosing view samples (n, 3) and their weights (n, 3)."""
    return _face_weights(mat, "u_view_faces", "u_view_dirs", mat.defines["VIEW_COUNT"], view)


def light_weights(mat: RenderMaterial, light: ArrayLike) -> tuple[NDArray[np.intp], F32]:
    """``decode.glsl`` (dense form): enclosing light samples (n, 3) and their weights (n, 3)."""
    return _face_weights(mat, "u_light_faces", "u_light_dirs", mat.defines["LIGHT_COUNT"], light)


@dataclass
class Taps:
    """``texels.glsl``: per point, the sample texels and weights of level 0 and the mip lookup."""

    texels: NDArray[np.intp]  # (n, taps) flat sample texel indices
    weights: F32  # (n, taps)
    level0: F32  # (n,)
    mip_uv: F32  # (n, 2)
    mip_lod: F32  # (n,)

    @classmethod
    def at(cls, mat: RenderMaterial, st: ArrayLike, lod: ArrayLike, filter: str = "full") -> Taps:
        st = np.asarray(st, dtype=np.float64).reshape(-1, 2)
        lod = np.asarray(lod, dtype=np.float64).reshape(-1)
        qm = mat.qmap.indices
        ho, wo = qm.shape[:2]
        ws = mat.qmap.sample_shape[1]

        def lookup(x: NDArray[np.intp], y: NDArray[np.intp]) -> NDArray[np.intp]:
            rc = qm[np.mod(y, ho), np.mod(x, wo)].astype(np.intp)
            return rc[..., 0] * ws + rc[..., 1]

        mode = FILTERS[filter]
        first = float(mat.mip_first)
        level0 = np.ones(len(st))
        if mode == 2:
            level0 = np.where(lod > 0, np.clip(1.0 - lod / first, 0.0, 1.0), 1.0)
        if mode == 0:
            f = np.floor(st).astype(np.intp)
            texels = lookup(f[:, 0], f[:, 1])[:, None]
            weights = np.ones((len(st), 1))
        else:
            p = st - 0.5
            i = np.floor(p).astype(np.intp)
            fx, fy = (p - np.floor(p)).T
            ox = np.array([0, 1, 0, 1])
            oy = np.array([0, 0, 1, 1])
            texels = lookup(i[:, :1] + ox, i[:, 1:] + oy)
            weights = np.stack([(1 - fx) * (1 - fy), fx * (1 - fy), (1 - fx) * fy, fx * fy], 1)
        return cls(
            texels,
            weights.astype(np.float32),
            level0.astype(np.float32),
            (st / np.array([wo, ho])).astype(np.float32),
            np.maximum(lod - first, 0.0).astype(np.float32),
        )

    def data(self, mat: RenderMaterial) -> F32:
        """The filtered per-texel data (n, layers*4): level 0 blended with the mips."""
        out = np.einsum("nt,ntc->nc", self.weights, mat.sample_data[self.texels])
        out *= self.level0[:, None]
        coarse = self.level0 < 1
        if coarse.any():
            levels = [a.astype(np.float32) for a in mat.textures["u_mips"].levels]
            m = _trilinear(levels, self.mip_uv[coarse], self.mip_lod[coarse])
            out[coarse] += (1 - self.level0[coarse, None]) * m
        return out


def _lerp2(at: Any, x0: NDArray[np.intp], y0: NDArray[np.intp], fx: F32, fy: F32) -> F32:
    """Bilinear blend of ``at(row, col)`` around (x0, y0) with fractions (fx, fy)."""
    return (1 - fy) * ((1 - fx) * at(y0, x0) + fx * at(y0, x0 + 1)) + fy * (
        (1 - fx) * at(y0 + 1, x0) + fx * at(y0 + 1, x0 + 1)
    )


def _bilinear_repeat(level: F32, uv: F32) -> F32:
    """GL LINEAR with REPEAT on (layers, h, w, 4) at uv (n, 2): (n, layers*4)."""
    _, h, w, _ = level.shape
    x, y = uv[:, 0] * w - 0.5, uv[:, 1] * h - 0.5
    x0, y0 = np.floor(x).astype(np.intp), np.floor(y).astype(np.intp)

    def at(yy: NDArray[np.intp], xx: NDArray[np.intp]) -> F32:
        return level[:, np.mod(yy, h), np.mod(xx, w)].transpose(1, 0, 2)  # (n, layers, 4)

    v = _lerp2(at, x0, y0, (x - x0)[:, None, None], (y - y0)[:, None, None])
    return v.reshape(len(uv), -1)


def _trilinear(levels: list[F32], uv: F32, lod: F32) -> F32:
    """GL LINEAR_MIPMAP_LINEAR at uv and lod (clamped to the chain)."""
    lod = np.clip(lod, 0.0, len(levels) - 1)
    lo = np.floor(lod).astype(np.intp)
    hi = np.minimum(lo + 1, len(levels) - 1)
    f = (lod - lo)[:, None]
    out = np.empty((len(uv), levels[0].shape[0] * 4), np.float32)
    for lv in np.unique(lo):
        s = lo == lv
        a = _bilinear_repeat(levels[lv], uv[s])
        b = _bilinear_repeat(levels[hi[s][0]], uv[s])
        out[s] = (1 - f[s]) * a + f[s] * b
    return out


def _light_table(table: F32, views: NDArray[np.intp], light: NDArray[np.float64]) -> F32:
    """Bilinear values (n, 3, channels) of the light table (V, 3, res, res, channels) of view
    samples ``views`` (n,), clamped to the cell centres as in each tile of the texture."""
    res = table.shape[2]
    q = np.clip(hemisphere_to_square(light) * res, 0.5, res - 0.5) - 0.5
    i0 = np.minimum(np.floor(q).astype(np.intp), res - 2)
    f = (q - i0).astype(np.float32)

    def at(yy: NDArray[np.intp], xx: NDArray[np.intp]) -> F32:
        return table[views, :, yy, xx]

    return _lerp2(at, i0[:, 0], i0[:, 1], f[:, :1, None], f[:, 1:, None])


def _decode_transfer(mat: RenderMaterial, e: F32) -> F32:
    if mat.defines["TRANSFER_SRGB"]:
        e = srgb_inverse_transfer(e)
    return np.maximum(e, 0.0).astype(np.float32)


def evaluate(mat: RenderMaterial, data: F32, view: ArrayLike, light: ArrayLike) -> F32:
    """``decode.glsl``: the BTF value (n, 3) of filtered per-texel ``data`` (n, layers*4) for
    tangent-space view and light directions (n, 3)."""
    vi, vw = view_weights(mat, view)
    ld = _unit(light).reshape(-1, 3)
    e = np.zeros((len(vi), 3), np.float32)
    if mat.pca:
        table = mat.table_values()
        for i in range(3):
            d = _light_table(table, vi[:, i], ld)  # (n, 3, ch)
            e += vw[:, i : i + 1] * np.einsum("nch,nh->nc", d, data)
    else:
        assert mat.model is not None
        g = mat.defines["VIEW_LAYERS"]
        k = mat.model.basis.count
        y = mat.model.basis(ld).astype(np.float32)  # (n, K)
        x = data.reshape(len(vi), -1, g * 4)[..., : 3 * k].reshape(len(vi), -1, k, 3)
        for i in range(3):
            xv = x[np.arange(len(vi)), vi[:, i]]  # (n, K, 3)
            e += vw[:, i : i + 1] * np.einsum("nk,nkc->nc", y, xv)
    return _decode_transfer(mat, e)


def _env_lookup(table: EnvironmentTable, tiles: NDArray[np.intp], angles: ArrayLike) -> F32:
    """``environment.glsl``'s ``env_fetch`` then dequantized: the trilinear values (n, t, 4) of
    tiles (n, t) at frame angles (n, 3), from the table's dequantized ``values``."""
    d = table.defines
    a = np.asarray(angles, dtype=np.float64).reshape(-1, 3)
    q = (
        np.stack(
            [
                a[:, 2] * d["ENV_PSI"] / (2 * np.pi) + 0.5,
                a[:, 0] * (d["ENV_THETA"] - 1) / np.pi + 0.5,
                a[:, 1] * d["ENV_PHI"] / (2 * np.pi) + 1.0,
            ],
            axis=1,
        )
        - 0.5
    )  # texel centres at integers
    shape = np.array(table.values.shape[1:4])
    i0 = np.clip(np.floor(q).astype(np.intp), 0, shape - 2)
    f = (q - i0).astype(np.float32)
    out = np.zeros((*tiles.shape, 4), np.float32)
    n = np.arange(len(a))[:, None]
    for corner in range(8):
        dz, dy, dx = (corner >> 2) & 1, (corner >> 1) & 1, corner & 1
        w = (
            (f[:, 0] if dz else 1 - f[:, 0])
            * (f[:, 1] if dy else 1 - f[:, 1])
            * (f[:, 2] if dx else 1 - f[:, 2])
        )
        v = table.values[tiles, i0[n, 0] + dz, i0[n, 1] + dy, i0[n, 2] + dx]
        out += w[:, None, None] * v
    return out


def _env_transfer(mat: RenderMaterial, e: F32, phi: F32) -> F32:
    if mat.defines["TRANSFER_SRGB"]:
        with np.errstate(divide="ignore", invalid="ignore"):
            lin = phi * srgb_inverse_transfer(np.where(phi > 0, e / phi, 0.0))
        e = np.where(phi > 0, lin, 0.0)
    return np.maximum(e, 0.0).astype(np.float32)


def evaluate_env(
    mat: RenderMaterial, table: EnvironmentTable, data: F32, view: ArrayLike, angles: ArrayLike
) -> F32:
    """``decode.glsl`` with ``environment.glsl``: the environment's value (n, 3) of filtered
    per-texel ``data`` for tangent-space views (n, 3) at frames of ``angles`` (n, 3)."""
    vi, vw = view_weights(mat, view)
    n = len(vi)
    d = table.defines
    phi = _env_lookup(table, np.full((n, 1), d["ENV_TILES"] - 1), angles)[:, 0, :3]
    e = np.zeros((n, 3), np.float32)
    if mat.pca:
        g = mat.defines["TEXEL_LAYERS"]
        for i in range(3):
            tiles = (3 * vi[:, i : i + 1] + np.arange(3)[None]).repeat(g, axis=1) * g + np.tile(
                np.arange(g), 3
            )
            h = _env_lookup(table, tiles, angles).reshape(n, 3, 4 * g)  # (n, c, slots)
            e += vw[:, i : i + 1] * np.einsum("nch,nh->nc", h, data)
        return np.maximum(e, 0.0)  # the table maps the data to linear radiance
    else:
        assert mat.model is not None
        layers = mat.defines["VIEW_LAYERS"]
        k = mat.model.basis.count
        env = _env_lookup(table, np.broadcast_to(np.arange(layers), (n, layers)), angles)
        env = env.reshape(n, 4 * layers)[:, : 3 * k].reshape(n, k, 3)
        x = data.reshape(n, -1, layers * 4)[..., : 3 * k].reshape(n, -1, k, 3)
        for i in range(3):
            xv = x[np.arange(n), vi[:, i]]  # (n, K, 3)
            e += vw[:, i : i + 1] * np.einsum("nkc,nkc->nc", env, xv)
    return _env_transfer(mat, e, phi)


def evaluate_env_exactly(
    mat: RenderMaterial, data: F32, view: ArrayLike, env: Environment, angles: ArrayLike
) -> F32:
    """What the environment's table stands for: ``decode.glsl``'s BTF of per-texel ``data``
    (n, layers*4) for tangent-space views (n, 3), decoded at every pixel of ``env`` above the
    frame of ``angles`` (n, 3), times its radiance and solid angle, summed: (n, 3)."""
    d, weighted = environment_pixels(env)
    view = np.asarray(view, dtype=np.float64).reshape(-1, 3)
    frames = frame_matrices(angles)
    out = np.zeros((len(frames), 3), np.float32)
    keys = [np.round(rot, 9).tobytes() for rot in frames]
    for key in dict.fromkeys(keys):  # a point's frame at a time (the plane: one)
        at = np.array([i for i, k in enumerate(keys) if k == key])
        local = d @ frames[at[0]]
        up = local[:, 2] > 0
        n = int(up.sum())
        lights = np.tile(local[up], (len(at), 1))
        f = evaluate(mat, np.repeat(data[at], n, 0), np.repeat(view[at], n, 0), lights)
        out[at] = np.einsum("npc,pc->nc", f.reshape(len(at), n, 3), weighted[up])
    return out


def evaluate_dense(mat: RenderMaterial, taps: Taps, view: ArrayLike, light: ArrayLike) -> F32:
    """``decode.glsl`` (``DECODE_DENSE``): the dense sample (n, 3) at level 0 of ``taps``,
    interpolated among the enclosing view and light samples (3 x 3 images)."""
    vi, vw = view_weights(mat, view)
    li, lw = light_weights(mat, light)
    nl = mat.defines["LIGHT_COUNT"]
    # (n, taps, 3) per image, weighted by the taps: the shader's dense_taps.
    out = np.zeros((len(vi), 3), np.float32)
    for i in range(3):
        for j in range(3):
            img = mat.dense_texels((vi[:, i] * nl + li[:, j])[:, None], taps.texels)
            v = np.einsum("nt,ntc->nc", taps.weights, img)
            out += (vw[:, i] * lw[:, j])[:, None] * v
    return out


def radiance(
    mat: RenderMaterial,
    st: ArrayLike,
    lod: ArrayLike,
    view_ts: ArrayLike,
    light_ts: ArrayLike,
    light_color: ArrayLike,
    filter: str = "full",
    env: tuple[EnvironmentTable, ArrayLike] | None = None,
) -> F32:
    """``btf.frag`` up to the display transform: linear radiance (n, 3) at points with
    tangent-space view vectors (n, 3), vectors to the lights (n, L, 3) and light colours times
    intensities (L, 3); with ``env`` (a table and the frames' angles (n, 3)), its light too."""
    taps = Taps.at(mat, st, lod, filter)
    data = None if mat.is_dense else taps.data(mat)
    lt = np.asarray(light_ts, dtype=np.float64).reshape(len(taps.texels), -1, 3)
    col = np.asarray(light_color, dtype=np.float32).reshape(-1, 3)
    out = np.zeros((len(lt), 3), np.float32)
    for li in range(lt.shape[1]):
        vec = lt[:, li]
        e = (
            evaluate_dense(mat, taps, view_ts, vec)
            if data is None
            else evaluate(mat, data, view_ts, vec)
        )
        up = (vec[:, 2] > 0)[:, None]
        out += np.where(up, col[li] * e / np.einsum("ni,ni->n", vec, vec)[:, None], 0.0)
    if env is not None and data is not None:
        out += evaluate_env(mat, env[0], data, view_ts, env[1])
    return out


def display(rgb: ArrayLike, exposure: float = 1.0, tonemap: str = "clip") -> F32:
    """``tonemap.glsl``: exposure, tone mapping, sRGB encoding; values in [0, 1]."""
    c = np.asarray(rgb, dtype=np.float32) * np.float32(exposure)
    if tonemap == "reinhard":
        c = c / (1 + c)
    elif tonemap == "aces":
        c = (c * (2.51 * c + 0.03)) / (c * (2.43 * c + 0.59) + 0.14)
    return linear_to_srgb(c)


def _sample_texels(
    btf: BTF, qmap: QuiltingMap | None, st: ArrayLike
) -> tuple[NDArray[np.intp], NDArray[np.intp]]:
    """The sample texels (rows, cols; each (n,)) that points ``st`` (n, 2) show: the nearest
    output texel through ``qmap``, or the sample tiled without one."""
    f = np.floor(np.asarray(st, dtype=np.float64).reshape(-1, 2)).astype(np.intp)
    if qmap is None:
        return np.mod(f[:, 1], btf.data.shape[2]), np.mod(f[:, 0], btf.data.shape[3])
    ho, wo = qmap.size
    rc = qmap.indices[np.mod(f[:, 1], ho), np.mod(f[:, 0], wo)].astype(np.intp)
    return rc[:, 0], rc[:, 1]


def ground_truth(
    btf: BTF, qmap: QuiltingMap | None, st: ArrayLike, view_ts: ArrayLike, light_ts: ArrayLike
) -> F32:
    """The dense BTF at points (nearest output texel through ``qmap``), interpolated
    barycentrically among the enclosing measured view and light directions: (n, 3)."""
    r, c = _sample_texels(btf, qmap, st)
    vi, vw = btf.views.enclosing(_unit(view_ts).reshape(-1, 3))
    li, lw = btf.lights.enclosing(_unit(light_ts).reshape(-1, 3))
    out = np.zeros((len(r), 3), np.float32)
    data = np.asarray(btf.data)
    for a in range(3):
        for b in range(3):
            w = (vw[:, a] * lw[:, b])[:, None]
            out += (w * data[vi[:, a], li[:, b], r, c]).astype(np.float32)
    return out


def environment_ground_truth(
    btf: BTF,
    qmap: QuiltingMap | None,
    st: ArrayLike,
    view_ts: ArrayLike,
    env: Environment,
    angles: ArrayLike,
    intensity: float = 1.0,
) -> F32:
    """The dense BTF lit by ``env``, sharing nothing with the coefficient path: at each point
    (nearest output texel through ``qmap``, tangent-space view, frame ``angles`` as
    ``output='env'`` reports them), the sum over the map's pixels above the surface of radiance
    times solid angle times the BTF interpolated barycentrically among the enclosing measured
    view and light directions: (n, 3). Below the lowest measured light the BTF's cosine is
    carried on to the horizon (the lowest ring's values scaled by cos theta / cos theta_ring):
    a value holds the cosine, which is 0 at the horizon."""
    r, c = _sample_texels(btf, qmap, st)
    d, weighted = environment_pixels(env)
    vi, vw = btf.views.enclosing(_unit(view_ts).reshape(-1, 3))
    data = np.asarray(btf.data)
    frames = frame_matrices(angles)
    lowest = float(np.cos(btf.lights.theta.max()))
    out = np.zeros((len(r), 3), np.float32)
    cache: dict[bytes, NDArray[np.float64]] = {}
    for n, rot in enumerate(frames):
        key = np.round(rot, 9).tobytes()
        if key not in cache:  # the lights' weights (L, 3) of this frame
            local = d @ rot
            up = local[:, 2] > 0
            li, lw = btf.lights.enclosing(local[up])
            lw = lw * np.minimum(local[up][:, 2] / lowest, 1.0)[:, None]
            w = np.zeros((len(btf.lights), 3))
            np.add.at(w, li.ravel(), (lw[..., None] * weighted[up][:, None, :]).reshape(-1, 3))
            cache[key] = w
        w = cache[key]
        for a in range(3):
            out[n] += vw[n, a] * np.einsum("lc,lc->c", w, data[vi[n, a], :, r[n], c[n]])
    return out * np.float32(intensity)
