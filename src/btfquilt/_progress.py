"""Progress bars (tqdm on stderr), shown only on a terminal unless asked for, and the Ctrl-C
they pass on (:func:`ctrl_c_checked`), as SIGTERM and SIGHUP."""

from __future__ import annotations

import contextlib
import signal
import sys
import threading
from collections.abc import Iterable, Iterator
from functools import cache
from typing import TYPE_CHECKING, Any, TypeVar

from ._atomic import STOP_SIGNALS, interrupt_for

if TYPE_CHECKING:
    from tqdm.std import tqdm

T = TypeVar("T")

#: The stop signal caught within ctrl_c_checked, first one (read from any thread).
_caught: list[int] = []


def progress_bar(
    items: Iterable[T],
    *,
    total: int | None = None,
    desc: str = "",
    unit: str = "it",
    enabled: bool | None = None,
) -> Iterator[T]:
    """Iterate ``items`` with a bar; ``enabled=None`` shows it only when stderr is a terminal."""
    if enabled is False or (enabled is None and not _on_terminal()):
        for item in items:  # no bar: tqdm is not even loaded
            _check()
            yield item
        return
    yield from _bar(items, total=total, desc=desc, unit=unit, enabled=enabled)


def _on_terminal() -> bool:
    """tqdm's own test for ``disable=None``: stderr is a terminal."""
    isatty = getattr(sys.stderr, "isatty", None)
    return isatty is None or bool(isatty())


def progress_counter(
    total: int, *, desc: str = "", unit: str = "it", enabled: bool | None = None
) -> tqdm:
    """A bar to ``update`` by hand, where the work is not one loop; close it (a context
    manager)."""
    return _bar(None, total=total, desc=desc, unit=unit, enabled=enabled)


@contextlib.contextmanager
def ctrl_c_checked() -> Iterator[None]:
    """Within the block, Ctrl-C raises KeyboardInterrupt as usual, SIGTERM and SIGHUP raise
    :class:`~btfquilt._atomic.Terminated` (a KeyboardInterrupt, so the same cleanup runs), and
    the signal is also remembered: every later step of a progress bar raises it again, and any
    error after it leaves the block as that interrupt. While numba compiles, a
    KeyboardInterrupt is printed and dropped in a ctypes callback of llvmlite: the work went on,
    or numba's cache failed with a RuntimeError. Only on the main thread, and only for signals
    at their default disposition (a background job ignores Ctrl-C, ``nohup`` SIGHUP)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def handler(signum: int, frame: Any) -> None:
        if not _caught:
            _caught.append(signum)
        raise interrupt_for(signum)

    _caught.clear()
    previous: dict[int, Any] = {}
    for s in STOP_SIGNALS:
        default = signal.default_int_handler if s == signal.SIGINT else signal.SIG_DFL
        if signal.getsignal(s) is default:
            previous[s] = signal.signal(s, handler)
    try:
        yield
    except Exception:
        if _caught:
            raise interrupt_for(_caught[0]) from None
        raise
    finally:
        for s, h in previous.items():
            signal.signal(s, h)
        _caught.clear()


def _check() -> None:
    if _caught:
        raise interrupt_for(_caught[0])


@cache
def _bar_type() -> type[tqdm]:
    """tqdm's bar whose every step raises a remembered Ctrl-C (see :func:`ctrl_c_checked`).
    Made on first use: tqdm loads logging and package metadata, which a command's start-up
    does without; tqdm.std, not tqdm.auto, which loads asyncio."""
    from tqdm.std import tqdm

    class Bar(tqdm):
        def __iter__(self) -> Iterator[Any]:
            for item in super().__iter__():
                _check()
                yield item

        def update(self, n: float | None = 1) -> bool | None:
            _check()
            return super().update(n)

    return Bar


def _bar(
    items: Iterable[T] | None, *, total: int | None, desc: str, unit: str, enabled: bool | None
) -> tqdm:
    disable = None if enabled is None else not enabled
    return _bar_type()(
        items, total=total, desc=desc, unit=unit, disable=disable, leave=False, dynamic_ncols=True
    )
