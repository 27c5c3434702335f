"""Work done ahead of its caller on a few threads: views of a BTF read (and fitted) while the
caller processes the last one.

The threads are the parallelism: the numba kernels they call run on the calling thread (one
numba thread each), and the caller should hold :func:`~._blas.one_blas_thread` where the work
does linear algebra.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from concurrent.futures import ThreadPoolExecutor
from typing import TypeVar

import numba
import zarr

from ._progress import progress_bar

__all__ = ["READ_AHEAD", "iter_ahead"]

T = TypeVar("T")
#: Threads that read (and fit) views ahead of the one being processed: zarr's decoding, the
#: kernels and BLAS release the GIL.
READ_AHEAD = 2
#: Zarr settings while reading: a shard's inner chunks decode a batch at a time, concurrently
#: (by default one at a time, each a round trip to a thread).
ZARR_READ = {"codec_pipeline.batch_size": 64}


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
    :func:`~._blas.one_blas_thread` where ``fn`` does linear algebra."""
    pool = ThreadPoolExecutor(threads, initializer=numba.set_num_threads, initargs=(1,))
    with pool, zarr.config.set(ZARR_READ):
        pending = [pool.submit(fn, i) for i in range(min(ahead, n))]
        for i in progress_bar(range(n), desc=desc, unit="view", enabled=progress):
            x = pending.pop(0).result()
            if i + ahead < n:
                pending.append(pool.submit(fn, i + ahead))
            yield i, x
