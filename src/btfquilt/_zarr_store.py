"""Zarr over a store's checked files (:mod:`btfquilt._store`): a Zarr store that reads only the
members :class:`~btfquilt._store.Members` allows, and the data array read shard by shard, so that
a failure in Zarr's decoding names its shard. Apart from :mod:`._store` so that reading a store's
metadata (``btfquilt info``) needs no Zarr."""

from __future__ import annotations

from collections.abc import Iterable
from typing import Any

import numpy as np
import zarr
from zarr.abc.store import ByteRequest
from zarr.core.buffer import Buffer, BufferPrototype
from zarr.storage import LocalStore

from ._store import MAX_METADATA_BYTES, SHARDS, Members, describe, shard_key
from .errors import BtfquiltError

__all__ = ["CheckedStore", "StoreArray"]


class CheckedStore(LocalStore):
    """A read-only LocalStore that reads only what :class:`Members` allows and refuses, rather
    than reads as absent, a missing shard."""

    def __init__(self, members: Members) -> None:
        super().__init__(members.root, read_only=True)
        self.members = members

    def _allowed(self, key: str) -> bool:
        st = self.members.check(key)
        if st is not None and not key.startswith(SHARDS) and st.st_size > MAX_METADATA_BYTES:
            raise BtfquiltError(
                f"metadata over {MAX_METADATA_BYTES} bytes is refused", path=self.members.root / key
            )
        return st is not None

    async def get(
        self,
        key: str,
        prototype: BufferPrototype | None = None,
        byte_range: ByteRequest | None = None,
    ) -> Buffer | None:
        if not self._allowed(key):
            return None
        return await super().get(key, prototype, byte_range)

    async def get_partial_values(
        self,
        prototype: BufferPrototype,
        key_ranges: Iterable[tuple[str, ByteRequest | None]],
    ) -> list[Buffer | None]:
        key_ranges = list(key_ranges)
        for key, _ in key_ranges:
            self._allowed(key)
        return await super().get_partial_values(prototype, key_ranges)


class StoreArray(zarr.Array):
    """The store's data array. Each read is made shard by shard (a view at a time), each shard
    checked by :class:`Members` first, so that a failure in Zarr's decoding names its shard
    (and never leaves Zarr's tasks for other shards pending)."""

    def __init__(self, array: zarr.Array, members: Members) -> None:
        super().__init__(array.async_array)
        self.members = members

    def _read_shard(self, view: int, selection: Any) -> Any:
        key = shard_key(view)
        self.members.check(key)
        try:
            return zarr.Array.__getitem__(self, selection)
        except (BtfquiltError, IndexError):  # ours, or a selection out of bounds
            raise
        except Exception as e:  # checksums, truncated shards, codecs: ValueError, RuntimeError..
            raise BtfquiltError(
                f"the shard of view {view} is damaged ({describe(e)})",
                path=self.members.root / key,
                field="data",
            ) from None

    def __getitem__(self, selection: Any) -> Any:
        sel = selection if isinstance(selection, tuple) else (selection,)
        n = self.shape[0]
        first = sel[0] if sel else Ellipsis
        if isinstance(first, int | np.integer) and not isinstance(first, bool):
            v = int(first) + n if int(first) < 0 else int(first)
            if not 0 <= v < n:
                return zarr.Array.__getitem__(self, selection)  # Zarr's IndexError
            return self._read_shard(v, selection)
        if first is Ellipsis:
            views, rest = range(n), sel
        elif isinstance(first, slice):
            views, rest = range(*first.indices(n)), sel[1:]
        else:  # an index array: rare; checked, read in one go
            for v in range(n):
                self.members.check(shard_key(v))
            return zarr.Array.__getitem__(self, selection)
        if len(views) <= 1:
            return (
                self._read_shard(views[0], selection)
                if views
                else zarr.Array.__getitem__(self, selection)
            )
        out: np.ndarray | None = None
        for k, v in enumerate(views):
            part = np.asarray(self._read_shard(v, (v, *rest)))
            if out is None:
                out = np.empty((len(views), *part.shape), part.dtype)
            out[k] = part
        return out
