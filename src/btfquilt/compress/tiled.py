"""Compression streamed over tiles of texels through Dask, on one machine or on a cluster.

The dense BTF is never held whole: each task reads one tile of texels (aligned with the store's
inner chunks, so no chunk is decoded twice) one view at a time, fits the light basis and, with
the view stage, projects onto the view basis as it goes, and keeps only the tile's texel vectors
(J*K*3 values per texel, J*K*3 / (V*L*3) of the dense tile). The stages run as passes of tasks:

1. *view basis* (with the view stage): the V x V Gram matrix of the light coefficients over the
   texels of :func:`~._arithmetic.view_sample` (a strided subset of a few of the store's chunk
   tiles, whatever the tile size of the fit; in bands of rows, each task's coefficients
   bounded), summed, then its top eigenvectors (:func:`~._arithmetic.view_basis`);
2. *fit*: per tile, the (n, J*K*3) texel vectors; they stay where they were computed (in memory
   locally, on the workers of a cluster);
3. *texel PCA*: :func:`~.pca.fit_pca` over those blocks through the :class:`~.pca.Blocks`
   map-reduce (tree-summed), then the projection of each block;
4. the coefficients are gathered in texel order and quantized as in :func:`~.memory.compress`.

The same functions run on Dask's threaded scheduler (``client=None``) or, given a
``dask.distributed.Client``, on its workers, which then open the store by its path. Both compute
the model of :func:`~.memory.compress`, its sibling (the same view-statistics texels, the same
PCA, the arithmetic of :mod:`._arithmetic`), up to floating-point summation order.

Memory of a task: one view of its tile (float32, L x n x 3), a batch of
:data:`~._arithmetic.VIEW_BATCH` views' light coefficients, and its texel vectors; the client
holds the PCA's D x D statistics and the gathered coefficients (the output's size in float32).
"""

from __future__ import annotations

import contextlib
import functools
import os
import time
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .._blas import one_blas_thread
from .._progress import progress_counter
from .._remote import StoreURL
from ..btf import BTF, open_btf
from ..directions import DirectionSet
from ..errors import BtfquiltError
from ._arithmetic import (
    VIEW_BATCH,
    Tile,
    add_projection,
    as_stored,
    assemble,
    fit_view,
    gram,
    prepare,
    tiles_for,
    view_basis,
    view_sample,
)
from .config import CompressionConfig
from .fit import fit_matrix
from .model import CompressedBTF
from .pca import fit_pca

__all__ = ["compress_tiled"]

F32 = NDArray[np.float32]
F64 = NDArray[np.float64]


# -- tasks (module-level, so that workers can unpickle them) --------------------------------------
class _Local:
    """An in-memory (or lazily opened) BTF handed to threads as is (Dask does not traverse it)."""

    __slots__ = ("btf",)

    def __init__(self, btf: BTF) -> None:
        self.btf = btf


@functools.lru_cache(maxsize=4)
def _open(path: str) -> BTF:
    return open_btf(path)


def _source(src: _Local | str) -> BTF:
    return src.btf if isinstance(src, _Local) else _open(src)


def _fit(
    btf: BTF,
    v: int,
    tile: Tile,
    p: F32,
    sel: NDArray[np.intp] | None,
    transfer: str,
    stride: int = 1,
    start: int = 0,
) -> F32:
    """The light coefficients (n, K, 3) of view ``v`` at the tile's texels (every ``stride``-th
    from the ``start``-th, row-major)."""
    r0, r1, c0, c1 = tile
    if start == 0:
        return fit_view(btf, v, p, sel, transfer, slice(r0, r1), slice(c0, c1), stride)
    a = fit_view(btf, v, p, sel, transfer, slice(r0, r1), slice(c0, c1))
    return np.ascontiguousarray(a[start::stride])  # a copy: the band's others are let go


#: The most light coefficients (V x n x K x 3, float32) one task of the view statistics holds:
#: a chunk's texels are split into bands of rows (its Gram matrix is the sum of theirs), so that
#: a worker needs no memory for a whole chunk's.
GRAM_TASK_BYTES = 64 << 20


def _gram_bands(chunks: Sequence[Tile], v: int, k: int) -> list[tuple[Tile, int, int]]:
    """(band, stride, start) of the texels of :func:`~._arithmetic.view_sample`: the same
    texels as the whole chunks', in bands of at most :data:`GRAM_TASK_BYTES` of coefficients."""
    out = []
    for i, stride in view_sample(chunks):
        r0, r1, c0, c1 = chunks[i]
        w = c1 - c0
        rows = max(1, GRAM_TASK_BYTES * stride // (v * k * 3 * 4 * w))
        for a in range(r0, r1, rows):
            start = (-(a - r0) * w) % stride  # the chunk's row-major stride, carried on
            out.append(((a, min(a + rows, r1), c0, c1), stride, start))
    return out


def _gram_task(
    src: _Local | str,
    tile: Tile,
    stride: int,
    start: int,
    p: F32,
    sel: NDArray[np.intp] | None,
    transfer: str,
) -> F64:
    """V x V Gram matrix of the light coefficients at every ``stride``-th texel of ``tile``
    from the ``start``-th."""
    btf = _source(src)
    v = btf.shape[0]
    coef = np.stack([_fit(btf, i, tile, p, sel, transfer, stride, start) for i in range(v)])
    return gram(coef.reshape(v, -1))


def _fit_task(
    src: _Local | str,
    tile: Tile,
    p: F32,
    sel: NDArray[np.intp] | None,
    transfer: str,
    view_factor: F32 | None,
) -> F32:
    """The tile's texel vectors: (n, J*K*3), texels row-major within the tile, order (j, k, c);
    the arithmetic of :func:`~.memory.texel_vectors`."""
    btf = _source(src)
    v = btf.shape[0]
    k = p.shape[0]
    n = (tile[1] - tile[0]) * (tile[3] - tile[2])
    if view_factor is None:
        x = np.empty((n, v, k, 3), np.float32)
        for i in range(v):
            x[:, i] = _fit(btf, i, tile, p, sel, transfer)
        return x.reshape(n, -1)
    x = np.zeros((n, view_factor.shape[1], k * 3), np.float32)
    for s in range(0, v, VIEW_BATCH):
        views = range(s, min(s + VIEW_BATCH, v))
        batch = [_fit(btf, i, tile, p, sel, transfer).reshape(n, -1) for i in views]
        add_projection(x, batch, view_factor[s : s + len(batch)])
    return x.reshape(n, -1)


def _project_task(x: F32, mean: F32, components: F32) -> F32:
    return ((x - mean) @ components.T).astype(np.float32)


def _stored_task(x: F32, quantization: str) -> NDArray[Any]:
    """Half floats travel as half floats (overflow becomes inf, refused by :func:`quantize`)."""
    if quantization == "float16":
        with np.errstate(over="ignore"):
            return x.astype(np.float16)
    return x


def _add(a: Any, b: Any) -> Any:
    return a + b


def _call(fn: Callable[..., Any], block: Any, args: tuple[Any, ...]) -> Any:
    return fn(block, *args)


# -- runners: the same passes on Dask's threads or on a distributed cluster ------------------------
class _Threads:
    """Dask's threaded scheduler in this process; results stay in memory."""

    def __init__(self, workers: int | None, progress: bool | None) -> None:
        self.workers = workers or os.cpu_count() or 1
        self.progress = progress

    def _compute(self, tasks: list[Any], desc: str) -> list[Any]:
        import dask
        from dask.callbacks import Callback

        pb = progress_counter(len(tasks), desc=desc, unit="task", enabled=self.progress)
        names = {t.key for t in tasks}

        class _Bar(Callback):
            def _posttask(self, key: Any, *_: Any) -> None:
                if key in names:
                    pb.update()

        try:
            with _Bar(), one_blas_thread():  # Dask's threads split the work
                return list(dask.compute(*tasks, scheduler="threads", num_workers=self.workers))
        finally:
            pb.close()

    def map(self, fn: Callable[..., Any], calls: list[tuple[Any, ...]], desc: str) -> list[Any]:
        import dask

        return self._compute([dask.delayed(fn, pure=False)(*a) for a in calls], desc)

    keep = map

    def map_sum(self, fn: Callable[..., Any], blocks: list[Any], args: tuple[Any, ...]) -> Any:
        import dask

        parts = [dask.delayed(_call, pure=False)(fn, b, args) for b in blocks]
        while len(parts) > 1:
            parts = [
                dask.delayed(_add, pure=False)(parts[i], parts[i + 1])
                if i + 1 < len(parts)
                else parts[i]
                for i in range(0, len(parts), 2)
            ]
        with one_blas_thread():
            return dask.compute(parts[0], scheduler="threads", num_workers=self.workers)[0]

    def release(self, blocks: list[Any]) -> None:
        blocks.clear()


#: Seconds between looks at the futures' states while waiting on a cluster.
_POLL = 0.05
#: Seconds between asking the scheduler for its workers (and whether it still answers).
_WATCH = 1.0
#: Seconds a cluster may be without workers, or its scheduler without an answer, before the run
#: is given up (a worker the nanny restarts is back well within it).
LOST_TIMEOUT = 10.0


class _Cluster:
    """A ``dask.distributed`` client: tasks run on its workers, kept results stay there.

    Waiting watches the cluster: a scheduler that stops answering, or that has had no workers
    for :data:`LOST_TIMEOUT` seconds, ends the run with a one-line error, and so do tasks that
    kill their workers (Dask gives up on them); every future submitted is cancelled when the
    run fails or is interrupted (:meth:`cancel`)."""

    def __init__(self, client: Any, progress: bool | None) -> None:
        self.client = client
        self.progress = progress
        self.submitted: list[Any] = []
        self._seen, self._lost_since = 0.0, None  # type: float, float | None

    def _submit(self, fn: Callable[..., Any], *args: Any) -> Any:
        future = self.client.submit(fn, *args, pure=False)
        self.submitted.append(future)
        return future

    def _watch(self) -> None:
        now = time.monotonic()
        if now - self._seen < _WATCH:
            return
        self._seen = now
        try:
            workers = len(self.client.nthreads(callback_timeout=_WATCH * 3))
            why = None if workers else "has no workers left"
        except Exception:  # closed connections, timeouts: the scheduler is gone
            why = "stopped answering"
        if why is None:
            self._lost_since = None
            return
        if self._lost_since is None:
            self._lost_since = now
        elif now - self._lost_since >= LOST_TIMEOUT:
            raise BtfquiltError(
                f"the Dask scheduler {why} (for {LOST_TIMEOUT:.0f} s); nothing was written",
                field="--scheduler",
            )

    def _failed(self, future: Any) -> BtfquiltError:
        if future.status == "cancelled":
            return BtfquiltError(
                "the Dask scheduler cancelled the tasks (its connection lost, or its workers "
                "restarting); nothing was written",
                field="--scheduler",
            )
        e = future.exception()
        if isinstance(e, BtfquiltError):  # the input's fault, raised on a worker
            return e
        from distributed import KilledWorker

        if isinstance(e, KilledWorker):
            return BtfquiltError(
                "tasks killed the workers that ran them (over a worker's memory limit? try "
                "a smaller --tile)",
                field="--scheduler",
            )
        raise e

    def _wait(self, futures: list[Any], desc: str) -> None:
        """Wait for ``futures``, a progress step as each completes."""
        pb = progress_counter(len(futures), desc=desc, unit="task", enabled=self.progress)
        pending = list(futures)
        try:
            while pending:
                still = []
                for f in pending:
                    status = f.status
                    if status == "finished":
                        pb.update()
                    elif status in ("error", "cancelled"):  # "lost": Dask computes it again
                        raise self._failed(f)
                    else:
                        still.append(f)
                pending = still
                if pending:
                    self._watch()
                    time.sleep(_POLL)
        finally:
            pb.close()

    def keep(self, fn: Callable[..., Any], calls: list[tuple[Any, ...]], desc: str) -> list[Any]:
        futures = [self._submit(fn, *a) for a in calls]
        self._wait(futures, desc)
        return futures

    def map(self, fn: Callable[..., Any], calls: list[tuple[Any, ...]], desc: str) -> list[Any]:
        futures = self.keep(fn, calls, desc)
        out: list[Any] = self.client.gather(futures)
        self.release(futures)
        return out

    def map_sum(self, fn: Callable[..., Any], blocks: list[Any], args: tuple[Any, ...]) -> Any:
        shared = []
        for a in args:  # arrays once to every worker, not once per task
            if isinstance(a, np.ndarray):
                a = self.client.scatter(a, broadcast=True)
                self.submitted.append(a)
            shared.append(a)
        parts = [self._submit(_call, fn, b, tuple(shared)) for b in blocks]
        while len(parts) > 1:
            parts = [
                self._submit(_add, parts[i], parts[i + 1]) if i + 1 < len(parts) else parts[i]
                for i in range(0, len(parts), 2)
            ]
        self._wait(parts, "sum")
        return parts[0].result()

    def release(self, blocks: list[Any]) -> None:
        for f in blocks:
            f.release()
        blocks.clear()

    def cancel(self) -> None:
        """Cancel every future this run submitted (a failed or interrupted run)."""
        futures, self.submitted = self.submitted, []
        with contextlib.suppress(Exception):  # a scheduler that is gone has nothing to cancel
            self.client.cancel(futures, force=True)


class TaskBlocks:
    """The :class:`~.pca.Blocks` of texel vectors held by a runner (one block per tile)."""

    def __init__(self, runner: _Threads | _Cluster, blocks: list[Any], n_rows: int, n_cols: int):
        self.runner, self.blocks = runner, blocks
        self.n_rows, self.n_cols = n_rows, n_cols

    def map_sum(self, fn: Callable[..., Any], *args: Any) -> Any:
        return self.runner.map_sum(fn, self.blocks, args)

    def map_gather(self, fn: Callable[..., F32], *args: Any) -> F32:
        calls = [(fn, b, args) for b in self.blocks]
        return np.concatenate(self.runner.map(_call, calls, "gather"), axis=0)


def _untile(blocks: list[NDArray[Any]], tiles: Sequence[Tile], h: int, w: int) -> NDArray[Any]:
    """(H*W, C) in row-major texel order from per-tile (n, C) blocks."""
    c = blocks[0].shape[1]
    out = np.empty((h, w, c), blocks[0].dtype)
    for (r0, r1, c0, c1), b in zip(tiles, blocks, strict=True):
        out[r0:r1, c0:c1] = b.reshape(r1 - r0, c1 - c0, c)
    return out.reshape(h * w, c)


def compress_tiled(
    btf: BTF,
    config: CompressionConfig,
    *,
    light_index: Sequence[int] | None = None,
    client: Any = None,
    tile: int | None = None,
    workers: int | None = None,
    progress: bool | None = None,
) -> CompressedBTF:
    """Compress ``btf`` with ``config`` streaming over tiles of texels (see the module docstring).

    Parameters
    ----------
    btf : BTF
        Shape (V, L, H, W, 3). With ``client``, a store opened from disk (workers read it by its
        path, which they must see).
    config : CompressionConfig
    light_index : sequence of int, optional
        Fit only these light samples.
    client : dask.distributed.Client, optional
        Run on its cluster; default Dask's threaded scheduler here.
    tile : int, optional
        Tile edge in texels (default: the store's inner chunk edge).
    workers : int, optional
        Threads of the local scheduler (default: the CPU count).
    progress : bool, optional
        Progress bars (default: when stderr is a terminal).

    Returns
    -------
    CompressedBTF
        The model of :func:`~.memory.compress`, up to floating-point summation order.
    """
    lights, config = prepare(btf, config, light_index)
    runner: _Threads | _Cluster
    src: _Local | str
    if client is None:
        runner, src = _Threads(workers, progress), _Local(btf)
    else:
        if not btf.is_lazy or btf.path is None:
            raise BtfquiltError(
                "a cluster reads the BTF from its store: save it (BTF.save) and open_btf it",
                field="scheduler",
            )
        # Workers open the store by its URL, or by its absolute path on a shared file system.
        where = btf.path if isinstance(btf.path, StoreURL) else btf.path.absolute()
        runner, src = _Cluster(client, progress), str(where)
    try:
        return _passes(runner, src, btf, config, lights, light_index, tile)
    except BaseException:  # a failed or interrupted run leaves no work on the cluster
        if isinstance(runner, _Cluster):
            runner.cancel()
        raise


def _passes(
    runner: _Threads | _Cluster,
    src: _Local | str,
    btf: BTF,
    config: CompressionConfig,
    lights: DirectionSet,
    light_index: Sequence[int] | None,
    tile: int | None,
) -> CompressedBTF:
    v, _, h, w, _ = btf.shape
    tiles = tiles_for(btf, tile)
    p = fit_matrix(config.light_basis, lights, config.regularization).astype(np.float32)
    sel = None if light_index is None else np.asarray(light_index, dtype=np.intp)
    view_factor = None
    if config.view_stage == "pca":
        chunks = tiles_for(btf)  # the statistics' texels do not depend on ``tile``
        bands = _gram_bands(chunks, v, config.light_basis.count)
        calls = [(src, t, s, a, p, sel, config.transfer) for t, s, a in bands]
        grams = runner.map(_gram_task, calls, "view basis")
        view_factor = view_basis(np.sum(grams, axis=0), config.view_components)
    calls_fit = [(src, t, p, sel, config.transfer, view_factor) for t in tiles]
    blocks = runner.keep(_fit_task, calls_fit, "fit lights")
    pca = None
    if config.texel_stage == "pca":
        j = v if view_factor is None else view_factor.shape[1]
        d = j * config.light_basis.count * 3
        pca = as_stored(
            fit_pca(
                TaskBlocks(runner, blocks, h * w, d),
                config.texel_components,
                power_iters=config.power_iters,
                seed=config.seed,
            )
        )
        mean32 = pca.mean.astype(np.float32)
        comp32 = pca.components.astype(np.float32)
        parts = runner.map(_project_task, [(b, mean32, comp32) for b in blocks], "project")
    else:
        parts = runner.map(_stored_task, [(b, config.quantization) for b in blocks], "gather")
    runner.release(blocks)
    coefficients = _untile(parts, tiles, h, w)
    del parts
    return assemble(btf, config, lights, pca, coefficients, view_factor)
