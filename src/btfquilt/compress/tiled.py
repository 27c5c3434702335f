"""Compression streamed over tiles of texels through Dask, on one machine or on a cluster.

The dense BTF is never held whole: each task reads one tile of texels (aligned with the store's
inner chunks, so no chunk is decoded twice) one view at a time, fits the light basis and, with
the view stage, projects onto the view basis as it goes, and keeps only the tile's texel vectors
(J*K*3 values per texel, J*K*3 / (V*L*3) of the dense tile). The stages run as passes of tasks:

1. *view basis* (with the view stage): the V x V Gram matrix of the light coefficients over the
   texels of :func:`~._arithmetic.view_sample` (a strided subset of a few of the store's chunk
   tiles, whatever the tile size of the fit), summed, then its top eigenvectors
   (:func:`~._arithmetic.view_basis`);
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

import functools
import os
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .._blas import one_blas_thread
from .._progress import progress_bar, progress_counter
from ..btf import BTF, open_btf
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
) -> F32:
    """The light coefficients (n, K, 3) of view ``v`` at the tile's texels (every ``stride``-th)."""
    r0, r1, c0, c1 = tile
    return fit_view(btf, v, p, sel, transfer, slice(r0, r1), slice(c0, c1), stride)


def _gram_task(
    src: _Local | str,
    tile: Tile,
    stride: int,
    p: F32,
    sel: NDArray[np.intp] | None,
    transfer: str,
) -> F64:
    """V x V Gram matrix of the light coefficients at every ``stride``-th texel of ``tile``."""
    btf = _source(src)
    v = btf.shape[0]
    coef = np.stack([_fit(btf, i, tile, p, sel, transfer, stride) for i in range(v)])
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


class _Cluster:
    """A ``dask.distributed`` client: tasks run on its workers, kept results stay there."""

    def __init__(self, client: Any, progress: bool | None) -> None:
        self.client = client
        self.progress = progress

    def _wait(self, futures: list[Any], desc: str) -> None:
        from distributed import as_completed

        for _ in progress_bar(
            as_completed(futures), total=len(futures), desc=desc, unit="task", enabled=self.progress
        ):
            pass

    def keep(self, fn: Callable[..., Any], calls: list[tuple[Any, ...]], desc: str) -> list[Any]:
        futures = [self.client.submit(fn, *a, pure=False) for a in calls]
        self._wait(futures, desc)
        return futures

    def map(self, fn: Callable[..., Any], calls: list[tuple[Any, ...]], desc: str) -> list[Any]:
        futures = self.keep(fn, calls, desc)
        out: list[Any] = self.client.gather(futures)
        for f in futures:
            f.release()
        return out

    def map_sum(self, fn: Callable[..., Any], blocks: list[Any], args: tuple[Any, ...]) -> Any:
        submit = self.client.submit
        shared = [
            self.client.scatter(a, broadcast=True) if isinstance(a, np.ndarray) else a for a in args
        ]
        parts = [submit(_call, fn, b, tuple(shared), pure=False) for b in blocks]
        while len(parts) > 1:
            parts = [
                submit(_add, parts[i], parts[i + 1], pure=False) if i + 1 < len(parts) else parts[i]
                for i in range(0, len(parts), 2)
            ]
        return parts[0].result()

    def release(self, blocks: list[Any]) -> None:
        for f in blocks:
            f.release()
        blocks.clear()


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
    v, _, h, w, _ = btf.shape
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
        runner, src = _Cluster(client, progress), str(os.path.abspath(btf.path))
    tiles = tiles_for(btf, tile)
    p = fit_matrix(config.light_basis, lights, config.regularization).astype(np.float32)
    sel = None if light_index is None else np.asarray(light_index, dtype=np.intp)
    view_factor = None
    if config.view_stage == "pca":
        chunks = tiles_for(btf)  # the statistics' texels do not depend on ``tile``
        calls = [(src, chunks[i], s, p, sel, config.transfer) for i, s in view_sample(chunks)]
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
