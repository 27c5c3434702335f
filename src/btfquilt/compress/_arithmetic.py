"""The arithmetic both compression drivers share: :mod:`.memory` (streaming over views, in
memory) and :mod:`.tiled` (streaming over tiles of texels, through Dask) compute the same model
with these functions, per view and per texel.

Stages (see :mod:`.config`): for each view, the light fit is one (K, L) matrix times the view's
(L, H*W*3) samples (:func:`read_samples`, :func:`fit_texels`); the view stage is the
eigen-decomposition of the V x V Gram matrix of those coefficients (:func:`gram`,
:func:`view_basis`) over the texels of :func:`view_sample`, and the projection onto it
(:func:`add_projection`); the texel stage a PCA (:mod:`.pca`) of the texels' J*K*3 vectors,
stored as half floats (:func:`as_stored`); :func:`assemble` quantizes and wraps the stages.

References
----------
.. [1] Jyo, Kawasaki, Furukawa, Ohsawa, "BTF synthesis for hardware accelerated real-time
   rendering" (light SH per texel and view, the ``paper`` preset).
.. [2] Mueller, Meseth, Klein, "Compression and real-time rendering of measured BTFs using local
   PCA", VMV 2003; Koudelka et al., Texture 2003 (PCA across texels).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np
import zarr
from numpy.typing import NDArray

from ..btf import BTF
from ..directions import DirectionSet
from ..errors import BtfquiltError
from . import _kernels
from .config import CompressionConfig, resolve
from .model import CompressedBTF
from .pca import PCA
from .quantize import quantize

__all__ = [
    "add_projection",
    "as_stored",
    "assemble",
    "fit_texels",
    "fit_view",
    "gram",
    "prepare",
    "read_samples",
    "subset_lights",
    "tiles_for",
    "view_basis",
    "view_sample",
]

F32 = NDArray[np.float32]
Tile = tuple[int, int, int, int]  # row0, row1, col0, col1 (half-open)

#: Views whose light coefficients are projected onto the view basis together: each pass adds
#: to every texel vector, so fewer passes read them less often, but each view held is all its
#: texels' coefficients in float32: more views cost memory, fewer cost passes.
VIEW_BATCH = 8
#: Texels per block of the light fit (a few MB of samples) and of the view projection.
FIT_BLOCK = 2048
TEXEL_BLOCK = 128
#: Texels of the view statistics (a V x V matrix, settled long before every texel is counted).
VIEW_STATS_TEXELS = 4096
DEFAULT_TILE = 128


def subset_lights(lights: DirectionSet, index: Sequence[int] | None) -> DirectionSet:
    """The lights of ``index`` (all when None) as a set of their own."""
    if index is None:
        return lights
    return DirectionSet(f"{lights.name}-fit{len(index)}", lights.vectors[np.asarray(index)])


def prepare(
    btf: BTF, config: CompressionConfig, light_index: Sequence[int] | None
) -> tuple[DirectionSet, CompressionConfig]:
    """The fitted light samples and the config resolved for ``btf``, both checked: what the
    drivers share before they fit."""
    v, _, h, w, _ = btf.shape
    lights = subset_lights(btf.lights, light_index)
    config = resolve(config, btf.shape)
    config.check_shape(v, len(lights), h * w)
    if light_index is not None and len(set(light_index)) != len(light_index):
        raise BtfquiltError("repeated light indices", field="light_index")
    return lights, config


# -- tiles -----------------------------------------------------------------------------------------
def tiles_for(btf: BTF, edge: int | None = None) -> list[Tile]:
    """Row-major tiles covering the texture: ``edge`` texels a side (default: the store's inner
    chunk, so that every chunk is decoded once; 128 in memory)."""
    h, w = btf.size
    if edge is None:
        chunks = getattr(btf.data, "chunks", None) if btf.is_lazy else None
        th, tw = (int(chunks[2]), int(chunks[3])) if chunks else (DEFAULT_TILE, DEFAULT_TILE)
    else:
        if isinstance(edge, bool) or not isinstance(edge, int) or edge < 1:
            raise BtfquiltError(f"expected a positive tile edge, got {edge!r}", field="tile")
        th = tw = edge
    return [
        (r, min(r + th, h), c, min(c + tw, w)) for r in range(0, h, th) for c in range(0, w, tw)
    ]


def view_sample(tiles: Sequence[Tile]) -> list[tuple[int, int]]:
    """The texels of the view statistics: ``(tile index, stride)`` for a few tiles spread evenly
    over the list, every ``stride``-th texel of each (row-major within the tile), at least
    :data:`VIEW_STATS_TEXELS` in all when the texture has that many.

    The stride shares no factor with the tiles' widths, so that the texels taken move along each
    row from one row to the next: a stride that divides the width takes the same columns of every
    row (4 of a 128-texel tile: a quarter of the columns), which aliases with a pattern whose
    period is a multiple of it (weave's), where a stride of 3 or 5 loses nothing against the
    Gram matrix of every texel.
    """
    sizes = [(r1 - r0) * (c1 - c0) for r0, r1, c0, c1 in tiles]
    per = max(sizes)
    n = min(len(tiles), -(-VIEW_STATS_TEXELS // per))
    chosen = sorted({round(i) for i in np.linspace(0, len(tiles) - 1, n)})
    total = sum(sizes[i] for i in chosen)
    widths = {tiles[i][3] - tiles[i][2] for i in chosen}
    stride = max(1, total // VIEW_STATS_TEXELS)
    while any(math.gcd(stride, w) > 1 for w in widths):
        stride -= 1  # ends at 1 at the latest
    return [(i, stride) for i in chosen]


# -- the light fit of one view -----------------------------------------------------------------
def read_samples(
    btf: BTF,
    v: int,
    sel: NDArray[np.intp] | None,
    transfer: str,
    rows: slice = slice(None),
    cols: slice = slice(None),
    stride: int = 1,
) -> tuple[NDArray[Any], F32 | None]:
    """View ``v`` at the texels ``rows`` x ``cols`` (every ``stride``-th, row-major) under the
    light samples ``sel`` (all when None): ``(x, None)`` with ``x`` (L', n, 3) float32 in the
    transfer domain, checked finite; or, from a half-float store, ``(bits, table)``: the float16
    bit patterns (L', n, 3) and the table that maps them there (:func:`fit_texels` converts,
    checks and encodes with one lookup, block by block, instead of three passes over the view).
    Single-threaded: the readers are threads."""
    data = btf.data
    if isinstance(data, zarr.Array) and data.dtype == np.float16:
        # Lights are picked after reading: zarr's selection by an index array is far slower.
        raw = np.asarray(data[v, :, rows, cols, :])
        if sel is not None:
            raw = raw[sel]
        bits = raw.reshape(len(raw), -1, 3)[:, ::stride].view(np.uint16)
        return bits, _kernels.half_table(transfer == "srgb")
    x = btf.read(v, slice(None), rows, cols)
    if sel is not None:
        x = x[sel]
    x = x.reshape(len(x), -1, 3)[:, ::stride]
    if transfer == "srgb":
        # Encoded in place, so never in the caller's in-memory array itself.
        aliased = not btf.is_lazy and sel is None
        x = np.array(x, order="C", copy=True if aliased else None)
        _kernels.transfer_serial(x, _kernels.ENCODE, True)
    return np.ascontiguousarray(x), None


def fit_texels(p: F32, x: NDArray[Any], table: F32 | None = None) -> tuple[F32, bool]:
    """The light fit ``p @ x`` of samples ``x`` (L, n, 3), texel-major: (n, K, 3); with
    ``table``, ``x`` holds their float16 bit patterns (see :func:`read_samples`). Also returns
    False if a sample was not finite (only checked with ``table``).

    By blocks of :data:`FIT_BLOCK` texels, converted (with ``table``) into a buffer that stays
    in cache, one product each, transposed to texel-major there.
    """
    l, n, _ = x.shape
    k = p.shape[0]
    out = np.empty((n, k, 3), np.float32)
    buf = None if table is None else np.empty((l, FIT_BLOCK, 3), np.float32)
    finite = True
    for s in range(0, n, FIT_BLOCK):
        c = x[:, s : s + FIT_BLOCK]
        if buf is not None and table is not None:
            c, bits = buf[:, : c.shape[1]], c
            finite &= _kernels.from_half(bits, table, c)
        y = p @ c.reshape(l, -1)
        out[s : s + c.shape[1]] = y.reshape(k, -1, 3).transpose(1, 0, 2)
    return out, finite


def fit_view(
    btf: BTF,
    v: int,
    p: F32,
    sel: NDArray[np.intp] | None,
    transfer: str,
    rows: slice = slice(None),
    cols: slice = slice(None),
    stride: int = 1,
) -> F32:
    """The light coefficients (n, K, 3) of view ``v`` at the texels of :func:`read_samples`,
    read and fitted on the calling thread."""
    x, table = read_samples(btf, v, sel, transfer, rows, cols, stride)
    a, finite = fit_texels(p, x, table)
    if not finite:
        raise BtfquiltError(
            f"non-finite values (NaN or inf) in view {v}", path=btf.path, field="data"
        )
    return a


# -- the view stage --------------------------------------------------------------------------------
def add_projection(x: F32, batch: Sequence[F32], u: F32) -> None:
    """Add to the texel vectors ``x`` (n, J, K*3) the light coefficients of a batch of views,
    (n, K*3) each, weighted by their rows ``u`` (B, J) of the view factor: per texel a (J, B) x
    (B, K*3) product, by blocks of :data:`TEXEL_BLOCK` texels that stay in cache."""
    ut = np.ascontiguousarray(u.T)
    for s in range(0, len(x), TEXEL_BLOCK):
        blk = np.stack([b[s : s + TEXEL_BLOCK] for b in batch], axis=1)
        x[s : s + TEXEL_BLOCK] += np.matmul(ut, blk)


def gram(x: F32, block: int = 131072) -> NDArray[np.float64]:
    """``x @ x.T`` for a wide (n, m) float32 array, in float64, by column blocks (BLAS is slow on
    one very long inner dimension)."""
    g = np.zeros((x.shape[0], x.shape[0]))
    for s in range(0, x.shape[1], block):
        b = np.ascontiguousarray(x[:, s : s + block].T)
        g += b.T @ b
    return g


def view_basis(gram: NDArray[np.float64], n: int) -> F32:
    """The top ``n`` eigenvectors (V, n) of a V x V Gram matrix, signs fixed, float16-exact."""
    vals, vecs = np.linalg.eigh(gram)
    vecs = vecs[:, np.argsort(vals)[::-1][:n]]
    idx = np.argmax(np.abs(vecs), axis=0)
    vecs = vecs * np.sign(vecs[idx, np.arange(n)])
    return vecs.astype(np.float16).astype(np.float32)


# -- the texel stage and the model ---------------------------------------------------------------
def _f16(a: NDArray[Any]) -> F32:
    """Round to float16 and back: global tables are stored as half floats."""
    return np.asarray(a, dtype=np.float16).astype(np.float32)


def as_stored(pca: PCA) -> PCA:
    """``pca`` with its mean and components rounded as the bundle stores them (half floats), so
    that coefficients are fitted against what the decoder will use."""
    return PCA(
        _f16(pca.mean).astype(np.float64),
        _f16(pca.components).astype(np.float64),
        pca.variances,
        pca.total,
    )


def assemble(
    btf: BTF,
    config: CompressionConfig,
    lights: DirectionSet,
    pca: PCA | None,
    coefficients: F32,
    view_factor: F32 | None,
    provenance: dict[str, Any] | None = None,
) -> CompressedBTF:
    """Quantize and wrap the fitted stages into a :class:`CompressedBTF`.

    ``coefficients`` is (H*W, C): the texel vectors, or their texel-PCA coefficients.
    """
    h, w = btf.size
    q = quantize(coefficients, config.quantization)
    prov = dict(btf.provenance)
    prov.update(provenance or {})
    return CompressedBTF(
        name=btf.name,
        views=btf.views,
        lights=lights,
        size=(h, w),
        config=config,
        coefficients=q.data.reshape(h, w, -1),
        offset=q.offset,
        scale=q.scale,
        view_factor=view_factor,
        mean=None if pca is None else _f16(pca.mean),
        components=None if pca is None else _f16(pca.components),
        provenance=prov,
    )
