"""One BLAS thread for linear algebra that runs beside other work.

NumPy's OpenBLAS threads every call above a small size. When the machine's cores are busy, each
call then waits until its whole thread team is scheduled, and the hundreds of small calls of an
eigendecomposition wait hundreds of times. One thread is as fast at these sizes and never waits;
where our own threads already split the work (one view each), it is the right count at any size.
"""

from __future__ import annotations

import contextlib
import functools
from collections.abc import Callable, Iterator
from typing import ParamSpec, TypeVar

from threadpoolctl import ThreadpoolController

__all__ = ["blas_threads", "one_blas_thread", "single_threaded"]

P = ParamSpec("P")
R = TypeVar("R")


@functools.cache
def _controller() -> ThreadpoolController:
    return ThreadpoolController()  # inspects the loaded libraries once


def blas_threads() -> int:
    """The BLAS thread count now (the largest of the loaded BLAS libraries'; 1 if none)."""
    return max((p["num_threads"] for p in _controller().select(user_api="blas").info()), default=1)


@contextlib.contextmanager
def one_blas_thread() -> Iterator[None]:
    """Run the block with one BLAS thread, then restore the count (process-wide)."""
    with _controller().limit(limits=1, user_api="blas"):
        yield


def single_threaded(fn: Callable[P, R]) -> Callable[P, R]:
    """Decorate ``fn`` to run with :func:`one_blas_thread`."""

    @functools.wraps(fn)
    def wrapper(*args: P.args, **kwargs: P.kwargs) -> R:
        with one_blas_thread():
            return fn(*args, **kwargs)

    return wrapper
