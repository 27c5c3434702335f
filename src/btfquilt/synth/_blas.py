"""One BLAS thread for the small linear algebra of the synthesis.

NumPy's OpenBLAS threads every call above a small size. When the machine's cores are busy with
other work, each call then waits until its threads are scheduled: the hundreds of small calls of
an eigendecomposition of 228 x 228 took 0.005 s alone and 0.8 s beside one other job on two
cores, and the features of a 64 x 64 sample 2 to 20 times longer than with one thread (measured
on the build machine). One thread is as fast at these sizes and never waits. ``threadpoolctl``
does this in general; it is not a dependency, so this finds the OpenBLAS bundled with NumPy
itself and does nothing where there is none (another BLAS, another layout).
"""

from __future__ import annotations

import contextlib
import ctypes
import functools
import glob
import os
from collections.abc import Callable, Iterator
from typing import Any, ParamSpec, TypeVar

import numpy as np

__all__ = ["one_blas_thread", "single_threaded"]

P = ParamSpec("P")
R = TypeVar("R")

#: (set, get) of the thread count, as the OpenBLAS builds that NumPy ships name them.
_NAMES = (
    ("scipy_openblas_set_num_threads64_", "scipy_openblas_get_num_threads64_"),
    ("scipy_openblas_set_num_threads", "scipy_openblas_get_num_threads"),
    ("openblas_set_num_threads64_", "openblas_get_num_threads64_"),
    ("openblas_set_num_threads", "openblas_get_num_threads"),
)


@functools.cache
def _openblas() -> tuple[Callable[[int], None], Callable[[], int]] | None:
    """NumPy's OpenBLAS thread-count functions, or None."""
    root = os.path.dirname(os.path.dirname(os.path.abspath(np.__file__)))
    for folder in ("numpy.libs", os.path.join("numpy", ".dylibs")):
        for path in sorted(glob.glob(os.path.join(root, folder, "*openblas*"))):
            try:
                lib = ctypes.CDLL(path)  # already loaded by NumPy: the same library
            except OSError:
                continue
            for set_name, get_name in _NAMES:
                if hasattr(lib, set_name) and hasattr(lib, get_name):
                    return _wrap(getattr(lib, set_name), getattr(lib, get_name))
    return None


def _wrap(setter: Any, getter: Any) -> tuple[Callable[[int], None], Callable[[], int]]:
    setter.argtypes, setter.restype = [ctypes.c_int], None
    getter.argtypes, getter.restype = [], ctypes.c_int
    return (lambda n: setter(n)), (lambda: int(getter()))


@contextlib.contextmanager
def one_blas_thread() -> Iterator[None]:
    """Run the block with one BLAS thread (where NumPy's OpenBLAS is found), then restore."""
    found = _openblas()
    if found is None:
        yield
        return
    setter, getter = found
    before = getter()
    if before <= 1:
        yield
        return
    setter(1)
    try:
        yield
    finally:
        setter(before)


def single_threaded(fn: Callable[P, R]) -> Callable[P, R]:
    """Decorate ``fn`` to run with :func:`one_blas_thread`."""

    @functools.wraps(fn)
    def wrapper(*args: P.args, **kwargs: P.kwargs) -> R:
        with one_blas_thread():
            return fn(*args, **kwargs)

    return wrapper
