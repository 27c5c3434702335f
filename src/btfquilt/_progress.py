"""Progress bars (tqdm on stderr), shown only on a terminal unless asked for."""

from __future__ import annotations

from collections.abc import Iterable, Iterator
from typing import TypeVar

from tqdm.auto import tqdm

T = TypeVar("T")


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


def _bar(
    items: Iterable[T] | None, *, total: int | None, desc: str, unit: str, enabled: bool | None
) -> tqdm:
    disable = None if enabled is None else not enabled
    return tqdm(
        items, total=total, desc=desc, unit=unit, disable=disable, leave=False, dynamic_ncols=True
    )
