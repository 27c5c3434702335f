"""Compression of a dense BTF into a :class:`~.model.CompressedBTF`, streaming over its views.

Two passes over the views, each read and fitted on threads while the caller works on the last
one: with the view stage, the first reads only the few chunk tiles of the view statistics
(:func:`~.tiled.view_sample`); the second fits every view and, with the view stage, projects a
batch of views at a time onto the view basis, keeping only the texel vectors. :mod:`.tiled`
computes the same model streaming over tiles of texels through Dask instead, in memory bounded
by the tile (and on a cluster), with the same arithmetic per texel.

Memory: the texel vectors (H*W x J*K*3 float32), a batch of :data:`VIEW_BATCH` views' light
coefficients (K/L of a float32 view each) and :data:`FIT_AHEAD` more, and the views being read.

Stages (see :mod:`.config`): for each view, the light fit is one (K, L) matrix times the view's
(L, H*W*3) samples; the view stage is the eigen-decomposition of the V x V Gram matrix of those
coefficients; the texel stage a PCA (:mod:`.pca`) of the texels' J*K*3 vectors.

References
----------
.. [1] Jyo, Kawasaki, Furukawa, Ohsawa, "BTF synthesis for hardware accelerated real-time
   rendering" (light SH per texel and view, the ``paper`` preset).
.. [2] Mueller, Meseth, Klein, "Compression and real-time rendering of measured BTFs using local
   PCA", VMV 2003; Koudelka et al., Texture 2003 (PCA across texels).
"""

from __future__ import annotations

from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import ThreadPoolExecutor
from typing import Any, TypeVar

import numba
import numpy as np
import zarr
from numpy.typing import NDArray

from .._blas import one_blas_thread
from .._progress import progress_bar
from ..btf import BTF
from ..directions import DirectionSet
from ..errors import BtfquiltError
from . import _kernels
from .config import CompressionConfig
from .fit import fit_matrix
from .model import CompressedBTF
from .pca import PCA, LocalBlocks, fit_pca
from .quantize import quantize

__all__ = [
    "compress",
    "payload_bytes",
    "subset_lights",
    "texel_components_for_ratio",
]

F32 = NDArray[np.float32]
T = TypeVar("T")
LUT_RESOLUTION = 64
MAX_TEXEL_COMPONENTS = 4096  # CompressionConfig's bound
#: Threads that read (and fit) views ahead of the one being processed: zarr's decoding, the
#: kernels and BLAS release the GIL.
READ_AHEAD = 2
#: Zarr settings while reading: a shard's inner chunks decode a batch at a time, concurrently
#: (by default one at a time, each a round trip to a thread: a third slower, on one core).
ZARR_READ = {"codec_pipeline.batch_size": 64}
#: Readers of the view statistics: those read a chunk tile of each view, whose chunks zarr
#: fetches one at a time, so the reads wait more than they compute.
PARTIAL_READERS = 4
#: Views fitted ahead (their coefficients, K/L of a view, wait while a batch is projected): a
#: batch's worth, so the readers fill the next batch while the last one is projected. 8 instead
#: of 4 measured 15.5-16.5 s against 16.6-18.7 s (balanced, weave, 3 runs each, alternated), for
#: about 100 MiB more at the peak.
FIT_AHEAD = 8
#: Views whose light coefficients are projected onto the view basis together: each pass adds
#: to every texel vector, so fewer passes read them less often, but each view held is 27 MiB
#: at 256x256 texels and HSH order 6. 8 views measured as fast as 16 (balanced, weave, 3 runs
#: each: 14-16 s against 15-17 s) and held about 220 MiB less at the peak (2018-2057 MiB instead
#: of 2235-2277); 4 held 90 MiB less again, about a second slower.
VIEW_BATCH = 8
#: Texels per block of the light fit (a few MB of samples) and of the view projection.
FIT_BLOCK = 2048
TEXEL_BLOCK = 128


def subset_lights(lights: DirectionSet, index: Sequence[int] | None) -> DirectionSet:
    """The lights of ``index`` (all when None) as a set of their own."""
    if index is None:
        return lights
    return DirectionSet(f"{lights.name}-fit{len(index)}", lights.vectors[np.asarray(index)])


def _pad4(n: int) -> int:
    return -(-n // 4) * 4


def payload_bytes(config: CompressionConfig, shape: Sequence[int]) -> int:
    """Bytes of the arrays of a bundle for a BTF of ``shape`` (V, L, H, W, 3) (the manifest,
    a few kB, not counted)."""
    v, _, h, w = shape[:4]
    k = config.light_basis.count
    j = config.view_components if config.view_stage == "pca" else v
    d = j * k * 3
    c = config.texel_components if config.texel_stage == "pca" else d
    per = 1 if config.quantization == "uint8" else 2
    total = h * w * _pad4(c) * per + 2 * _pad4(c) * 4
    if config.view_stage == "pca":
        total += v * j * 2
    if config.texel_stage == "pca":
        total += (c + 1) * j * k * 4 * 2
    return total + LUT_RESOLUTION * LUT_RESOLUTION * 4 * (2 + 2)


def texel_components_for_ratio(
    config: CompressionConfig, shape: Sequence[int], ratio: float
) -> int:
    """The most texel components M whose payload is at most ``dense 8-bit bytes / ratio``
    (at least 1, at most the texels, the vector size or :data:`MAX_TEXEL_COMPONENTS`)."""
    dense = int(np.prod(shape))
    budget = dense / ratio
    v, _, h, w = shape[:4]
    k = config.light_basis.count
    j = config.view_components if config.view_stage == "pca" else v
    lo, hi = 1, min(h * w, j * k * 3, MAX_TEXEL_COMPONENTS)
    while lo < hi:
        mid = (lo + hi + 1) // 2
        cfg = config.with_(texel_stage="pca", texel_components=mid)
        if payload_bytes(cfg, shape) <= budget:
            lo = mid
        else:
            hi = mid - 1
    return lo


def resolve(config: CompressionConfig, shape: Sequence[int]) -> CompressionConfig:
    """``config`` with ``texel_components`` set from ``target_ratio`` (when both apply)."""
    if config.texel_stage != "pca" or config.target_ratio is None:
        return config
    m = texel_components_for_ratio(config, shape, config.target_ratio)
    return config.with_(texel_components=m)


def iter_ahead(
    fn: Callable[[int], T],
    n: int,
    progress: bool | None = None,
    desc: str = "read",
    ahead: int = READ_AHEAD,
    threads: int = READ_AHEAD,
) -> Iterator[tuple[int, T]]:
    """``(i, fn(i))`` for ``i`` in ``range(n)``, in order, computed on ``threads`` threads up
    to ``ahead`` calls ahead of the caller. The threads are the parallelism: the numba kernels
    they call run on the calling thread, and the caller should hold
    :func:`~.._blas.one_blas_thread` where ``fn`` does linear algebra."""
    pool = ThreadPoolExecutor(threads, initializer=numba.set_num_threads, initargs=(1,))
    with pool, zarr.config.set(ZARR_READ):
        pending = [pool.submit(fn, i) for i in range(min(ahead, n))]
        for i in progress_bar(range(n), desc=desc, unit="view", enabled=progress):
            x = pending.pop(0).result()
            if i + ahead < n:
                pending.append(pool.submit(fn, i + ahead))
            yield i, x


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


def _fitter(
    btf: BTF,
    p: F32,
    sel: NDArray[np.intp] | None,
    transfer: str,
    picks: Sequence[tuple[slice, slice, int]] = ((slice(None), slice(None), 1),),
) -> Callable[[int], F32]:
    """``fn(v)``: the light coefficients (n, K, 3) of view ``v`` at the texels of ``picks``
    (``(rows, cols, stride)``, concatenated)."""

    def fit(v: int) -> F32:
        parts = [fit_view(btf, v, p, sel, transfer, r, c, s) for r, c, s in picks]
        return parts[0] if len(parts) == 1 else np.concatenate(parts)

    return fit


def view_gram(
    btf: BTF, p: F32, sel: NDArray[np.intp] | None, transfer: str, progress: bool | None
) -> NDArray[np.float64]:
    """The V x V Gram matrix of the light coefficients at the texels of
    :func:`~.tiled.view_sample` (those of the tiled path), reading only their chunk tiles."""
    from .tiled import tiles_for, view_sample

    chunks = tiles_for(btf)
    picks = [
        (slice(r0, r1), slice(c0, c1), s)
        for (r0, r1, c0, c1), s in ((chunks[i], s) for i, s in view_sample(chunks))
    ]
    fit = _fitter(btf, p, sel, transfer, picks)
    sample: F32 | None = None
    n = PARTIAL_READERS
    for i, a in iter_ahead(fit, btf.shape[0], progress, "view basis", n, n):
        if sample is None:
            sample = np.empty((btf.shape[0], a.size), np.float32)
        sample[i] = a.reshape(-1)  # texel-major, the same order for every view
    assert sample is not None
    return gram(sample)


def texel_vectors(
    btf: BTF,
    p: F32,
    sel: NDArray[np.intp] | None,
    transfer: str,
    view_factor: F32 | None,
    progress: bool | None,
) -> F32:
    """(H*W, J*K*3) texel vectors, order (j, k, c), streaming over the views: each view's light
    coefficients are projected onto the view factor (V, J) a batch of views at a time, or
    without it written into place, so that only the output is held whole."""
    v, _, h, w, _ = btf.shape
    n, k = h * w, p.shape[0]
    fit = _fitter(btf, p, sel, transfer)
    if view_factor is None:
        x = np.empty((n, v, k, 3), np.float32)
        for i, a in iter_ahead(fit, v, progress, "fit lights", FIT_AHEAD):
            x[:, i] = a
        return x.reshape(n, -1)
    # Zeroed before the readers start: its page faults, taken while they map and unmap their
    # buffers, stalled the first batch by 1-4 s (weave, fresh processes; 0.5 s this way).
    x = np.empty((n, view_factor.shape[1], k * 3), np.float32)
    x.fill(0.0)
    batch: list[F32] = []  # a few views' coefficients, (n, K*3) each, as the readers return them
    for i, a in iter_ahead(fit, v, progress, "fit lights", FIT_AHEAD):
        batch.append(a.reshape(n, k * 3))
        if len(batch) == VIEW_BATCH or i == v - 1:
            add_projection(x, batch, view_factor[i + 1 - len(batch) : i + 1])
            batch.clear()
    return x.reshape(n, -1)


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
    vectors: F32 | None,
    pca: PCA | None,
    coefficients: F32,
    view_factor: F32 | None,
    provenance: dict[str, Any] | None = None,
) -> CompressedBTF:
    """Quantize and wrap the fitted stages into a :class:`CompressedBTF`.

    ``coefficients`` is (H*W, C): the texel vectors, or their texel-PCA coefficients.
    """
    h, w = btf.size
    del vectors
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


def prepare(
    btf: BTF, config: CompressionConfig, light_index: Sequence[int] | None
) -> tuple[DirectionSet, CompressionConfig]:
    """The fitted light samples and the config resolved for ``btf``, both checked: what the
    in-memory and the tiled paths share before they fit."""
    v, _, h, w, _ = btf.shape
    lights = subset_lights(btf.lights, light_index)
    config = resolve(config, btf.shape)
    config.check_shape(v, len(lights), h * w)
    if light_index is not None and len(set(light_index)) != len(light_index):
        raise BtfquiltError("repeated light indices", field="light_index")
    return lights, config


def compress(
    btf: BTF,
    config: CompressionConfig,
    *,
    light_index: Sequence[int] | None = None,
    progress: bool | None = None,
) -> CompressedBTF:
    """Compress ``btf`` (in memory or a lazily opened store) with ``config``.

    Parameters
    ----------
    btf : BTF
        Shape (V, L, H, W, 3), finite (checked as it is read).
    config : CompressionConfig
    light_index : sequence of int, optional
        Fit only these light samples (to measure the error at the others).
    progress : bool, optional
        Show progress bars (default: when stderr is a terminal).

    Returns
    -------
    CompressedBTF

    Examples
    --------
    >>> from btfquilt.compress import compress, preset  # doctest: +SKIP
    >>> model = compress(open_btf("beetle.btf.zarr"), preset("balanced"))  # doctest: +SKIP
    """
    lights, config = prepare(btf, config, light_index)
    p = fit_matrix(config.light_basis, lights, config.regularization).astype(np.float32)
    sel = None if light_index is None else np.asarray(light_index, dtype=np.intp)
    view_factor = None
    with one_blas_thread():  # the passes over the views split the work on their own threads
        if config.view_stage == "pca":
            g = view_gram(btf, p, sel, config.transfer, progress)
            view_factor = view_basis(g, config.view_components)
        x = texel_vectors(btf, p, sel, config.transfer, view_factor, progress)
    pca = None
    if config.texel_stage == "pca":
        pca = as_stored(
            fit_pca(
                LocalBlocks(x),
                config.texel_components,
                power_iters=config.power_iters,
                seed=config.seed,
            )
        )
        coefficients = pca.project(x)
    else:
        coefficients = x
    return assemble(btf, config, lights, None, pca, coefficients, view_factor)
