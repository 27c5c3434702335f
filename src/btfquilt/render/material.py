"""A compressed material prepared for the shaders: textures, uniforms and ``#define`` values.

:class:`RenderMaterial` lays a :class:`~btfquilt.compress.CompressedBTF` and a Quilting Map out as
the textures of ``shaders/`` (the headless renderer uploads them, the browser viewer loads the
same arrays). The per-texel data stay compressed; only direction-dependent global tables are
derived. Two decode forms (see ``shaders/decode.glsl``):

- **texel PCA** (``balanced``, ``small``): the sample's M coefficients per texel, as stored
  (8-bit or half), plus a constant 1 for the mean; per view sample v, a light table
  ``D_v[m, c](l) = sum_j U[v, j] sum_k y_k(l) (components | mean)[m, j, k, c]`` over a
  ``light_table_res``-square grid of the equal-area light square, 8-bit with a scale and offset
  per (m, channel), read bilinearly. The table
  replaces (M+1) J K multiply-adds per pixel and light by 9 (M+1) / 4 filtered fetches; its error
  against the exact decode is held by the tests (``light_table`` tolerance).
- **per view sample** (``paper``): K light coefficients per texel, view sample and channel, the
  paper's layout; a view stage without texel stage is expanded on the host (exact).

:meth:`RenderMaterial.dense` lays out the dense sample itself instead (``DECODE_DENSE``): every
(view, light) image as a tile of an atlas, read through the same map and interpolated among the
enclosing measured views and lights, as :func:`~.reference.ground_truth` does.

The texel PCA's components come ordered by energy, so the first ones are a level of detail:
``components`` keeps that many (:data:`REALTIME_COMPONENTS` by default in the renderer's
front ends, fetches per pixel and light then 9 * 16 / 4 = 36; the dropped components carry the
least energy).

Mip levels of the synthesized texture (dense, prefiltered) serve minification: output levels
``mip_first`` and coarser, where the first level is the finest whose chain fits ``mip_budget``.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..btf import BTF
from ..compress.model import CompressedBTF
from ..compress.quantize import dequantize
from ..directions import DirectionSet, square_to_hemisphere
from ..errors import BtfquiltError
from ..quilting_map import QuiltingMap

__all__ = [
    "DENSE_MAX_BYTES",
    "MAX_LIGHTS",
    "REALTIME_COMPONENTS",
    "RenderMaterial",
    "Texture",
    "dense_layout",
    "identity_map",
]

MAX_LIGHTS = 4
REALTIME_COMPONENTS = 15  # with the mean's constant, 16 channels: 4 RGBA layers
VIEW_FACES_RES = 128
F32 = NDArray[np.float32]
MAX_LAYERS = 2048  # GL_MAX_ARRAY_TEXTURE_LAYERS on Mesa and ANGLE
#: The dense form's upload limit (a browser tab's GPU memory is the bound, not GL's).
DENSE_MAX_BYTES = 256 << 20
# What WebGL2 guarantees everywhere: MAX_TEXTURE_SIZE >= 2048, MAX_ARRAY_TEXTURE_LAYERS >= 256.
_ATLAS_SIZE = 2048
_ATLAS_LAYERS = 256


@dataclass(eq=False)
class Texture:
    """One texture: ``levels[0]`` is (layers, rows, cols, channels) for arrays, else
    (rows, cols, channels); ``levels[1:]`` its mip levels. ``format``: ``rgba8`` (normalized),
    ``rgba16f``, ``rgb16f``, ``rg16ui``, ``rgba16ui``; ``filter``: ``nearest``, ``linear``,
    ``trilinear``; ``wrap``: ``clamp`` or ``repeat``; ``volume``: a 3D texture, ``levels[0]``
    (depth, rows, cols, channels)."""

    levels: list[NDArray[Any]]
    format: str
    array: bool
    filter: str = "nearest"
    wrap: str = "clamp"
    volume: bool = False

    @property
    def nbytes(self) -> int:
        return sum(int(a.nbytes) for a in self.levels)


def identity_map(size: tuple[int, int]) -> QuiltingMap:
    """The Quilting Map of the sample itself (the raw sample, tiled by the UV scale)."""
    h, w = size
    r, c = np.meshgrid(np.arange(h), np.arange(w), indexing="ij")
    idx = np.stack([r, c], axis=-1).astype(np.uint16)
    return QuiltingMap(idx, np.zeros((h, w), np.uint32), {"sample_shape": [h, w], "identity": True})


def view_faces(views: DirectionSet, res: int = VIEW_FACES_RES) -> NDArray[np.uint16]:
    """Per cell of the equal-area square (row = the square's v), the 3 vertices of the face of
    the triangulation of ``views`` (or of lights) that holds the cell centre (index
    ``len(views)``: the ghost)."""
    faces, inv = views._triangles
    c = (np.arange(res) + 0.5) / res
    u, v = np.meshgrid(c, c)
    d = square_to_hemisphere(np.stack([u, v], axis=-1)).reshape(-1, 3)
    best = np.empty(len(d), np.intp)
    for s in range(0, len(d), 2048):
        coef = np.einsum("fij,mj->mfi", inv, d[s : s + 2048])
        best[s : s + 2048] = np.argmax(coef.min(axis=2), axis=1)
    out = np.zeros((res, res, 4), np.uint16)
    out[..., :3] = faces[best].reshape(res, res, 3)
    return out


def layers_pca(model: CompressedBTF) -> int:
    """The texel components a model decodes (0 without the texel stage)."""
    return 0 if model.components is None else int(model.components.shape[0])


def _layers(x: NDArray[Any]) -> NDArray[Any]:
    """(H, W, C) -> (ceil(C/4), H, W, 4), zero-padded channels."""
    h, w, c = x.shape
    g = -(-c // 4)
    out = np.zeros((h, w, g * 4), x.dtype)
    out[..., :c] = x
    return np.ascontiguousarray(out.reshape(h, w, g, 4).transpose(2, 0, 1, 3))


@dataclass(eq=False)
class RenderMaterial:
    """Textures, uniforms and defines of one material and Quilting Map (see the module doc).

    ``sample_data`` is the per-texel data of the sample as the shader dequantizes it,
    (H*W, layers*4) float32: the CPU reference and the mip chain use it (empty for the dense
    form, whose ``model`` is None: the reference reads its atlas texture).
    """

    model: CompressedBTF | None
    qmap: QuiltingMap
    defines: dict[str, int]
    textures: dict[str, Texture]
    uniforms: dict[str, NDArray[np.float32]]
    sample_data: NDArray[np.float32]
    mip_first: int
    info: dict[str, Any] = field(default_factory=dict)

    @property
    def pca(self) -> bool:
        return bool(self.defines["DECODE_PCA"])

    @property
    def is_dense(self) -> bool:
        return bool(self.defines["DECODE_DENSE"])

    @classmethod
    def build(
        cls,
        model: CompressedBTF,
        qmap: QuiltingMap | None = None,
        *,
        light_table_res: int = 32,
        mip_budget: int = 64 << 20,
        components: int | None = None,
    ) -> RenderMaterial:
        """Lay ``model`` and ``qmap`` (default: the identity map, the raw sample) out for the
        shaders, with the first ``components`` texel components (default: all)."""
        h, w = model.size
        full = model.components
        if components is not None and full is not None:
            if components < 1:
                raise BtfquiltError(f"expected at least 1, got {components}", field="components")
            k = min(components, full.shape[0])
            model = replace(
                model,
                coefficients=np.asarray(model.coefficients)[..., :k],
                offset=model.offset[:k],
                scale=model.scale[:k],
                components=full[:k],
            )
        qmap = _check_map(qmap, (h, w))
        if not 2 <= light_table_res <= 256:
            raise BtfquiltError("expected 2 to 256", field="light_table_res")
        v = len(model.views)
        basis = model.basis
        defines = {
            "VIEW_COUNT": v,
            "MAX_LIGHTS": MAX_LIGHTS,
            "DECODE_DENSE": 0,
            "TRANSFER_SRGB": int(model.config.transfer == "srgb"),
            "LIGHT_ORDER": basis.order,
            "BASIS_HSH": int(basis.kind == "hsh"),
        }
        uniforms = {"u_view_dirs": _dirs(model.views)}
        textures = _map_textures(model.views, qmap)
        if model.components is not None:
            sample, sample_data = cls._pca(model, light_table_res, defines, uniforms, textures)
        else:
            sample, sample_data = cls._per_view(model, defines)
        layers = sample.levels[0].shape[0]
        if layers > MAX_LAYERS:
            raise BtfquiltError(
                f"{layers} texture layers per texel exceed what GL holds ({MAX_LAYERS}); use a "
                "lower light order or a texel stage",
                field="light_order",
            )
        defines["TEXEL_LAYERS"] = layers
        textures["u_texels"] = sample
        mips, first = _mip_chain(sample_data, (h, w), qmap, mip_budget)
        textures["u_mips"] = mips
        uniforms["u_mip_first"] = np.array(first, np.float32)
        mat = cls(model, qmap, defines, textures, uniforms, sample_data, first)
        mat.info = {
            "name": model.name,
            "form": "texel-pca" if mat.pca else "per-view",
            "components": None if full is None else [layers_pca(model), int(full.shape[0])],
            "sample": [h, w],
            "output": list(qmap.size),
            **_gpu_bytes(textures),
            "dense_bytes_float16": v * len(model.lights) * h * w * 3 * 2,
            "dense_output_bytes_float16": v * len(model.lights) * qmap.size[0] * qmap.size[1] * 6,
        }
        return mat

    @classmethod
    def dense(
        cls, btf: BTF, qmap: QuiltingMap | None = None, *, max_bytes: int = DENSE_MAX_BYTES
    ) -> RenderMaterial:
        """Lay the dense sample ``btf`` out for the shaders (``DECODE_DENSE``) with ``qmap``
        (default: the identity map): each (view v, light l) image is tile ``v L + l`` of an
        atlas of 2D array layers within WebGL2's guaranteed sizes, half floats.

        Half floats rather than 8-bit sRGB: the values are radiance, not bounded by 1
        (highlights), and 11 mantissa bits keep the dense image within float16 rounding of the
        store (exact for a float16 store), so the toggle shows the compression error alone.
        Level 0 only: the dense form has no mips (minified, it aliases as bilinear does).

        Raises
        ------
        BtfquiltError
            If the upload would exceed ``max_bytes`` or the atlas would not fit WebGL2.
        """
        v, nl, h, w, _ = btf.shape
        qmap = _check_map(qmap, (h, w))
        cols, rows, layers = dense_layout(btf.shape, max_bytes, btf.path)
        atlas = np.zeros((layers, rows * h, cols * w, 3), np.float16)
        tiles = atlas.reshape(layers, rows, h, cols, w, 3)  # a view of the same memory
        for vi, block in btf.iter_views():  # one view in memory at a time
            layer, t = np.divmod(np.arange(vi * nl, (vi + 1) * nl), rows * cols)
            tiles[layer, t // cols, :, t % cols] = block
        textures = _map_textures(btf.views, qmap)
        textures["u_light_faces"] = Texture([view_faces(btf.lights)], "rgba16ui", False)
        textures["u_dense"] = Texture([atlas], "rgb16f", True)
        defines = {
            "VIEW_COUNT": v,
            "LIGHT_COUNT": nl,
            "MAX_LIGHTS": MAX_LIGHTS,
            "DECODE_DENSE": 1,
            "DECODE_PCA": 0,
            "TRANSFER_SRGB": 0,  # the sample is linear
            "SAMPLE_ROWS": h,
            "SAMPLE_COLS": w,
            "DENSE_TILES_X": cols,
            "DENSE_TILES_Y": rows,
        }
        uniforms = {
            "u_view_dirs": _dirs(btf.views),
            "u_light_dirs": _dirs(btf.lights),
            "u_mip_first": np.array(1.0, np.float32),  # no mips: level 0 throughout
        }
        empty = np.zeros((h * w, 0), np.float32)
        mat = cls(None, qmap, defines, textures, uniforms, empty, 1)
        mat.info = {
            "name": btf.name,
            "form": "dense",
            "components": None,
            "sample": [h, w],
            "output": list(qmap.size),
            **_gpu_bytes(textures),
            "source": None if btf.path is None else btf.path.name,
        }
        return mat

    def remapped(self, qmap: QuiltingMap | None) -> RenderMaterial:
        """The dense form on another Quilting Map (default: the identity map), sharing the
        atlas (a compressed form's mips follow its map: build it again instead)."""
        if not self.is_dense:
            raise BtfquiltError("only the dense form is remapped", field="form")
        qmap = _check_map(qmap, self.qmap.sample_shape)
        textures = {**self.textures, "u_qmap": _qmap_texture(qmap)}
        info = {**self.info, "output": list(qmap.size), **_gpu_bytes(textures)}
        return replace(self, qmap=qmap, textures=textures, info=info)

    def dense_texels(self, images: NDArray[np.intp], texels: NDArray[np.intp]) -> F32:
        """The dense form's values (..., 3) of images ``v L + l`` at flat sample texels, read
        from the atlas as ``dense_taps`` in ``decode.glsl`` does."""
        atlas = self.textures["u_dense"].levels[0]
        d = self.defines
        h, w = d["SAMPLE_ROWS"], d["SAMPLE_COLS"]
        cols = d["DENSE_TILES_X"]
        layer, t = np.divmod(images, cols * d["DENSE_TILES_Y"])
        r, c = np.divmod(texels, w)
        return atlas[layer, (t // cols) * h + r, (t % cols) * w + c].astype(np.float32)

    @staticmethod
    def _pca(
        model: CompressedBTF,
        res: int,
        defines: dict[str, int],
        uniforms: dict[str, NDArray[np.float32]],
        textures: dict[str, Texture],
    ) -> tuple[Texture, NDArray[np.float32]]:
        assert model.components is not None and model.mean is not None
        h, w = model.size
        m = model.components.shape[0]
        j, k = model.n_view_weights, model.basis.count
        g = -(-(m + 1) // 4)
        # Slot m is the mean's constant 1: offset 1, scale 0; padding slots 0, 0.
        offset = np.zeros(4 * g, np.float32)
        scale = np.zeros(4 * g, np.float32)
        offset[:m], scale[:m] = model.offset, model.scale
        offset[m] = 1.0
        coef = np.asarray(model.coefficients)
        uniforms["u_offset"] = offset.reshape(g, 4)
        uniforms["u_scale"] = scale.reshape(g, 4)
        fmt = "rgba8" if coef.dtype == np.uint8 else "rgba16f"
        raw = np.zeros((h, w, 4 * g), coef.dtype)
        raw[..., :m] = coef
        texels = Texture([_layers(raw)], fmt, True)
        data = dequantize(raw.reshape(h * w, -1), offset, scale)
        if coef.dtype != np.uint8:
            data = offset + scale * data
        # Light tables: per view sample, (mean | components) contracted over j and, on the grid,
        # over k.
        basis_vecs = np.concatenate([model.components, model.mean[None]]).reshape(m + 1, j, k, 3)
        u = np.eye(j, dtype=np.float32) if model.view_factor is None else model.view_factor
        c = (np.arange(res) + 0.5) / res
        su, sv = np.meshgrid(c, c)  # rows: the square's v
        y = model.basis(square_to_hemisphere(np.stack([su, sv], axis=-1)).reshape(-1, 3))
        y = y.astype(np.float32)  # (res*res, K)
        v = len(model.views)
        table = np.zeros((v, 3, res, res, g, 4), np.float32)
        for vi in range(v):
            gv = np.einsum("j,mjkc->kmc", u[vi], basis_vecs)  # (K, M+1, 3)
            d = (y @ gv.reshape(k, -1)).reshape(res, res, m + 1, 3)
            pad = np.zeros((res, res, 4 * g, 3), np.float32)
            pad[:, :, : m + 1] = d
            table[vi] = pad.reshape(res, res, g, 4, 3).transpose(4, 0, 1, 2, 3)
        # 8 bits with a scale and offset per (slot, channel) over all views and lights: software
        # rasterizers (llvmpipe) filter unorm8 in fixed point, faster than half floats.
        # The shader reads offset + span * (the normalized texel), as table_values does.
        lo = table.min(axis=(0, 2, 3), keepdims=True)
        span = table.max(axis=(0, 2, 3), keepdims=True) - lo
        q = np.rint((table - lo) * (255.0 / np.where(span > 0, span, 1.0)))
        q = q.clip(0, 255).astype(np.uint8)
        uniforms["u_lt_offset"] = lo[0, :, 0, 0].transpose(1, 0, 2).reshape(3 * g, 4)
        uniforms["u_lt_scale"] = span[0, :, 0, 0].transpose(1, 0, 2).reshape(3 * g, 4)
        # (layer = 3 v + c, row, tile g then column, slot)
        lt = q.transpose(0, 1, 2, 4, 3, 5).reshape(3 * v, res, g * res, 4)
        textures["u_light_table"] = Texture([np.ascontiguousarray(lt)], "rgba8", True, "linear")
        defines.update(DECODE_PCA=1, LIGHT_TABLE_RES=res, VIEW_LAYERS=1)
        return texels, np.ascontiguousarray(data, dtype=np.float32)

    @staticmethod
    def _per_view(
        model: CompressedBTF, defines: dict[str, int]
    ) -> tuple[Texture, NDArray[np.float32]]:
        h, w = model.size
        k = model.basis.count
        gv = -(-(3 * k) // 4)
        v = len(model.views)
        x = np.zeros((h * w, v, gv * 4), np.float16)
        for vi in range(v):
            x[:, vi, : 3 * k] = model.view_vectors(vi).reshape(h * w, 3 * k)
        layers = x.reshape(h, w, v * gv * 4)
        defines.update(DECODE_PCA=0, LIGHT_TABLE_RES=1, VIEW_LAYERS=gv)
        data = x.reshape(h * w, -1).astype(np.float32)
        return Texture([_layers(layers)], "rgba16f", True), data

    def table_values(self) -> NDArray[np.float32]:
        """The light table as (V, 3, res, res, 4 * groups) float32, dequantized (the CPU
        reference's view)."""
        lt = self.textures["u_light_table"].levels[0]
        res, g = self.defines["LIGHT_TABLE_RES"], self.defines["TEXEL_LAYERS"]
        v = self.defines["VIEW_COUNT"]
        t = lt.reshape(v, 3, res, g, res, 4).transpose(0, 1, 2, 4, 3, 5) / np.float32(255)
        lo, span = (
            self.uniforms[k].reshape(g, 3, 4).transpose(1, 0, 2)[:, None, None]  # (3, 1, 1, g, 4)
            for k in ("u_lt_offset", "u_lt_scale")
        )
        return (lo + span * t).astype(np.float32).reshape(v, 3, res, res, 4 * g)


def _check_map(qmap: QuiltingMap | None, size: tuple[int, int]) -> QuiltingMap:
    """``qmap``, or the identity map, checked to index a sample of ``size``."""
    qmap = identity_map(size) if qmap is None else qmap
    if qmap.sample_shape != size:
        raise BtfquiltError(
            f"the Quilting Map indexes a {qmap.sample_shape} sample, the material is "
            f"{size[0]}x{size[1]}",
            field="quilting_map",
        )
    return qmap


def _dirs(dirs: DirectionSet) -> F32:
    """The directions, then the ghost (0, 0, -1) that closes the triangulation."""
    return np.vstack([dirs.vectors, [[0.0, 0.0, -1.0]]]).astype(np.float32)


def _gpu_bytes(textures: dict[str, Texture]) -> dict[str, Any]:
    sizes = {k: t.nbytes for k, t in textures.items()}
    return {"gpu_bytes": sizes, "gpu_bytes_total": sum(sizes.values())}


def _qmap_texture(qmap: QuiltingMap) -> Texture:
    return Texture([np.ascontiguousarray(qmap.indices)], "rg16ui", False, wrap="repeat")


def _map_textures(views: DirectionSet, qmap: QuiltingMap) -> dict[str, Texture]:
    """The textures of every form: the view faces and the Quilting Map."""
    return {
        "u_view_faces": Texture([view_faces(views)], "rgba16ui", False),
        "u_qmap": _qmap_texture(qmap),
    }


def dense_layout(
    shape: tuple[int, ...], max_bytes: int = DENSE_MAX_BYTES, path: Any = None
) -> tuple[int, int, int]:
    """The atlas of the dense form of a (V, L, H, W, 3) sample: (tiles per row, tile rows, layers)
    within WebGL2's guaranteed sizes.

    Raises
    ------
    BtfquiltError
        If it does not fit those sizes or its upload would exceed ``max_bytes``.
    """
    v, nl, h, w = shape[:4]
    if h > _ATLAS_SIZE or w > _ATLAS_SIZE:
        raise BtfquiltError(
            f"a {h}x{w} sample exceeds the {_ATLAS_SIZE}-texel textures every WebGL2 has",
            path=path,
            field="data",
        )
    n = v * nl
    cols = min(n, _ATLAS_SIZE // w)
    layers = -(-n // (cols * (_ATLAS_SIZE // h)))
    per_layer = -(-n // layers)  # spread evenly: no layer of mostly padding
    rows = -(-per_layer // cols)
    nbytes = layers * rows * h * cols * w * 3 * 2
    if nbytes > max_bytes or layers > _ATLAS_LAYERS:
        raise BtfquiltError(
            f"the dense sample ({v} views x {nl} lights x {h}x{w} texels) would upload "
            f"{nbytes / 2**20:.0f} MiB of half floats, more than the limit of "
            f"{max_bytes / 2**20:.0f} MiB for a browser; use a crop or fewer directions",
            path=path,
            field="data",
        )
    return cols, rows, layers


def _mip_chain(
    data: NDArray[np.float32], sample: tuple[int, int], qmap: QuiltingMap, budget: int
) -> tuple[Texture, int]:
    """Box-filtered output levels ``first``, ``first + 1``, ... down to 1x1 (half floats), with
    ``first`` the finest level >= 1 whose chain fits ``budget`` bytes."""
    ho, wo = qmap.size
    ch = data.shape[1]
    n_levels = int(np.log2(max(ho, wo))) + 1

    def size(level: int) -> tuple[int, int]:
        return max(1, ho >> level), max(1, wo >> level)

    def chain_bytes(first: int) -> int:
        return sum(int(np.prod(size(lv))) * ch * 2 for lv in range(first, n_levels))

    first = next((f for f in range(1, n_levels) if chain_bytes(f) <= budget), n_levels)
    if first >= n_levels:  # nothing fits: a 1x1 level of the mean keeps the shader uniform
        first = max(1, n_levels - 1)
    flat = qmap.indices[..., 0].astype(np.intp) * sample[1] + qmap.indices[..., 1]
    hf, wf = size(first)
    by, bx = ho // hf, wo // wf
    level = np.empty((hf, wf, ch), np.float32)
    for r in range(hf):  # one strip of output rows at a time: never the full-size dense data
        block = data[flat[r * by : (r + 1) * by, : wf * bx]]  # (by, wf*bx, ch)
        level[r] = block.reshape(by, wf, bx, ch).mean(axis=(0, 2))
    levels = [level]
    while levels[-1].shape[0] > 1 or levels[-1].shape[1] > 1:
        a = levels[-1]
        hh, ww = max(1, a.shape[0] // 2), max(1, a.shape[1] // 2)
        a = a[: hh * (a.shape[0] // hh), : ww * (a.shape[1] // ww)]
        levels.append(a.reshape(hh, a.shape[0] // hh, ww, a.shape[1] // ww, ch).mean(axis=(1, 3)))
    return Texture(
        [_layers(a.astype(np.float16)) for a in levels], "rgba16f", True, "trilinear", "repeat"
    ), first
