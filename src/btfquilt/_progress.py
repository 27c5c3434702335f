"""Progress bars (tqdm on stderr), shown only on a terminal unless asked for, and the Ctrl-C
they pass on (:func:`ctrl_c_checked`)."""

from __future__ import annotations

import contextlib
import signal
import threading
from collections.abc import Iterable, Iterator
from typing import Any, TypeVar

from tqdm.auto import tqdm

T = TypeVar("T")

_ctrl_c = threading.Event()


def progress_bar(
    items: Iterable[T],
    *,
    total: int | None = None,
    desc: str = "",
    unit: str = "it",
    enabled: bool | None = None,
) -> Iterator[T]:
    """Iterate ``items`` with a bar; ``enabled=None`` shows it only when stderr is a terminal."""
    yield from _bar(items, total=total, desc=desc, unit=unit, enabled=enabled)


def progress_counter(
    total: int, *, desc: str = "", unit: str = "it", enabled: bool | None = None
) -> tqdm:
    """A bar to ``update`` by hand, where the work is not one loop; close it (a context
    manager)."""
    return _bar(None, total=total, desc=desc, unit=unit, enabled=enabled)


@contextlib.contextmanager
def ctrl_c_checked() -> Iterator[None]:
    """Within the block, Ctrl-C raises KeyboardInterrupt as usual and is also remembered: every
    later step of a progress bar raises it again, and any error after it leaves the block as
    KeyboardInterrupt. While numba compiles, a KeyboardInterrupt is printed and dropped in a
    ctypes callback of llvmlite: the work went on, or numba's cache failed with a RuntimeError.
    Only on the main thread, and only where Ctrl-C is not ignored (a background job)."""
    if (
        threading.current_thread() is not threading.main_thread()
        or signal.getsignal(signal.SIGINT) is not signal.default_int_handler
    ):
        yield
        return

    def handler(signum: int, frame: Any) -> None:
        _ctrl_c.set()
        raise KeyboardInterrupt

    _ctrl_c.clear()
    previous = signal.signal(signal.SIGINT, handler)
    try:
        yield
    except Exception:
        if _ctrl_c.is_set():
            raise KeyboardInterrupt from None
        raise
    finally:
        signal.signal(signal.SIGINT, previous)
        _ctrl_c.clear()


def _check() -> None:
    if _ctrl_c.is_set():
        raise KeyboardInterrupt


class _Bar(tqdm):
    """A bar whose every step raises a remembered Ctrl-C (see :func:`ctrl_c_checked`)."""

    def __iter__(self) -> Iterator[Any]:
        for item in super().__iter__():
            _check()
            yield item

    def update(self, n: float | None = 1) -> bool | None:
        _check()
        return super().update(n)


def _bar(
    items: Iterable[T] | None, *, total: int | None, desc: str, unit: str, enabled: bool | None
) -> tqdm:
    disable = None if enabled is None else not enabled
    return _Bar(
        items, total=total, desc=desc, unit=unit, disable=disable, leave=False, dynamic_ncols=True
    )
