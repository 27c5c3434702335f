"""The files of a BTF store read as untrusted input.

Only regular files in real folders of the store are read: a symbolic link (to a device, a FIFO,
anything), a FIFO, a device or a socket is refused before it is opened, so that a store can
neither hang a reader nor feed it an endless stream. Metadata is bounded in size and nesting
before it is parsed. Every view's shard must be present in a store written with checksums (Zarr
would return zeros for a missing one; older versions left out all-zero views), and a read that
fails in Zarr's decoding (a checksum, a truncated shard) names the shard (:mod:`._zarr_store`).
"""

from __future__ import annotations

import json
import os
import re
import stat
from pathlib import Path
from typing import Any

import numpy as np

from ._atomic import open_regular
from .errors import BtfquiltError

__all__ = [
    "MAX_JSON_DEPTH",
    "MAX_METADATA_BYTES",
    "Members",
    "describe",
    "read_json",
    "shard_key",
]

#: The largest zarr.json read (direction tables of 2 x 65536 angles take about 2 MB).
MAX_METADATA_BYTES = 4 << 20
#: The deepest nesting of objects and lists in a zarr.json (btfquilt writes 4 or 5).
MAX_JSON_DEPTH = 64

SHARDS = "data/c/"
_STRING = re.compile(rb'"[^"\\]*(?:\\.[^"\\]*)*"', re.DOTALL)
_KINDS = (
    (stat.S_ISLNK, "a symbolic link"),
    (stat.S_ISDIR, "a folder"),
    (stat.S_ISFIFO, "a FIFO"),
    (stat.S_ISCHR, "a character device"),
    (stat.S_ISBLK, "a block device"),
    (stat.S_ISSOCK, "a socket"),
    (stat.S_ISREG, "a file"),
)


def shard_key(view: int) -> str:
    """The key of view ``view``'s shard: Zarr's default chunk keys, one shard per view."""
    return f"{SHARDS}{view}/0/0/0/0"


def _kind(mode: int) -> str:
    return next((name for test, name in _KINDS if test(mode)), "not a regular file")


class Members:
    """Checks of a store's members by ``lstat``: each folder on the way checked once.

    ``require_shards``: a missing shard is an error (a store written with every shard); False
    for stores of older versions, which left out the shards of all-zero views.
    """

    def __init__(self, root: Path, *, require_shards: bool = True) -> None:
        self.root = root
        self.require_shards = require_shards
        self._folders: set[str] = set()
        self._prefix = os.path.join(os.fspath(root), "")  # lstat on strings: no Path per read

    def _where(self, key: str) -> tuple[Path, str | None]:
        return self.root / key, "data" if key.startswith(SHARDS) else None

    @staticmethod
    def _what(key: str, default: str) -> str:
        """ "the shard of view N" for a key in a view's shard's path, else ``default``."""
        view = key[len(SHARDS) :].split("/", 1)[0] if key.startswith(SHARDS) else ""
        return f"the shard of view {view}" if view else default

    def _missing(self, key: str) -> BtfquiltError:
        path, fld = self._where(key)
        if fld:
            return BtfquiltError(
                f"{self._what(key, '')} is missing (an incomplete or damaged store)",
                path=path,
                field=fld,
            )
        return BtfquiltError("no such file", path=path)

    def _lstat(self, key: str, required: bool) -> os.stat_result | None:
        try:
            return os.lstat(self._prefix + key)
        except FileNotFoundError:
            if required:
                raise self._missing(key) from None
            return None
        except OSError as e:
            path, fld = self._where(key)
            raise BtfquiltError(f"cannot read ({e.strerror or e})", path=path, field=fld) from None

    def read(self, key: str, limit: int) -> bytes:
        """At most ``limit`` bytes of member ``key``, a regular file (checked again as opened)."""
        path = self.root / key

        def cannot_read(e: OSError) -> BtfquiltError:
            return BtfquiltError(f"cannot read ({e.strerror or e})", path=path)

        try:
            with open_regular(
                path,
                follow_links=False,
                refused=lambda mode: BtfquiltError("expected a file; refused", path=path),
                unreadable=cannot_read,
            ) as f:  # a regular file when checked, refused if replaced since
                return f.read(limit)
        except OSError as e:
            raise cannot_read(e) from None

    def check(self, key: str, *, required: bool | None = None) -> os.stat_result | None:
        """The ``lstat`` of member ``key`` if it is a non-empty regular file in real folders of
        the store; None if it is absent and not ``required`` (default: shards are, when
        ``require_shards``)."""
        if required is None:
            required = self.require_shards and key.startswith(SHARDS)
        parts = key.split("/")
        if any(p in ("", ".", "..") for p in parts):
            raise BtfquiltError(f"unexpected member name {key!r}", path=self.root)
        checked = key.rpartition("/")[0] in self._folders  # each folder on the way, then
        for i in range(1, 1 if checked else len(parts)):
            folder = "/".join(parts[:i])
            if folder in self._folders:
                continue
            st = self._lstat(folder, required)
            if st is None:
                return None
            if not stat.S_ISDIR(st.st_mode):
                what = self._what(folder + "/", "a folder of the store")
                raise BtfquiltError(
                    f"{what}: expected a folder, found {_kind(st.st_mode)}; refused",
                    path=self.root / folder,
                )
            self._folders.add(folder)
        st = self._lstat(key, required)
        if st is None:
            return None
        if stat.S_ISREG(st.st_mode) and st.st_size > 0:
            return st
        path, fld = self._where(key)
        what = self._what(key, "the file")
        if not stat.S_ISREG(st.st_mode):
            raise BtfquiltError(
                f"{what} is {_kind(st.st_mode)}, not a regular file; refused", path=path, field=fld
            )
        raise BtfquiltError(
            f"{what} is empty (an incomplete or damaged store)", path=path, field=fld
        )


def _depth(text: bytes) -> int:
    """The deepest nesting of brackets outside strings, without recursion."""
    b = np.frombuffer(_STRING.sub(b"", text), np.uint8)
    opens = (b == ord("[")).astype(np.int32) + (b == ord("{"))
    closes = (b == ord("]")).astype(np.int32) + (b == ord("}"))
    return int(np.cumsum(opens - closes).max(initial=0))


def read_json(members: Members, key: str) -> Any:
    """Member ``key`` parsed as JSON; None if absent. At most :data:`MAX_METADATA_BYTES`,
    nested at most :data:`MAX_JSON_DEPTH` deep."""
    st = members.check(key, required=False)
    if st is None:
        return None
    path = members.root / key
    if st.st_size > MAX_METADATA_BYTES:
        raise BtfquiltError(
            f"{st.st_size} bytes; metadata over {MAX_METADATA_BYTES} bytes is refused", path=path
        )

    text = members.read(key, MAX_METADATA_BYTES + 1)
    if len(text) > MAX_METADATA_BYTES:
        raise BtfquiltError(f"metadata over {MAX_METADATA_BYTES} bytes is refused", path=path)
    depth = _depth(text)
    if depth > MAX_JSON_DEPTH:
        raise BtfquiltError(
            f"JSON nested {depth} deep; at most {MAX_JSON_DEPTH} levels are read", path=path
        )
    try:
        return json.loads(text)
    except (ValueError, RecursionError) as e:  # JSONDecodeError, UnicodeDecodeError
        raise BtfquiltError(f"not valid JSON ({e})", path=path) from None


def describe(e: BaseException) -> str:
    """An exception of Zarr's or a codec's in our words (its own text is Zarr's internals): a
    mismatched checksum, or bytes that do not decode."""
    if "checksum" in str(e).lower():
        return "a CRC-32C checksum does not match: damaged bytes"
    return "its bytes or metadata do not decode as the store's codecs say"
