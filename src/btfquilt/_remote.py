"""Stores addressed by URL: ``s3://bucket/name.btf.zarr`` or any filesystem of fsspec's, read
through Zarr's fsspec store, so that the workers of a cluster read their tiles straight from
object storage. ``file://`` URLs and plain paths (a shared file system) are local paths.

Credentials come from where the storage's own clients look (for S3: ``AWS_ACCESS_KEY_ID``,
``AWS_SECRET_ACCESS_KEY``, ``AWS_ENDPOINT_URL``, ``~/.aws``; fsspec's configuration,
``FSSPEC_S3_*``); a URL that carries them (``s3://key:secret@bucket``) is refused without being
repeated, and errors of the storage are said in our words, never in its clients' (which may
quote a request). The members of a store on a URL are read as untrusted as local ones
(:class:`RemoteMembers`): objects only, sizes checked before reading, every shard present.

Outputs on object storage, which has no rename: written under a temporary prefix beside the
target (:func:`remote_atomic_dir`), then copied into place with the group's ``zarr.json`` last,
so that a reader never opens a store that is not whole (docs/format-store.md).
"""

from __future__ import annotations

import contextlib
import os
import re
import stat
from collections.abc import Iterator
from pathlib import Path
from typing import Any
from urllib.parse import unquote

from ._atomic import OutputKind, check_output, deferred_interrupt, temporary_path
from ._store import SHARDS, Members
from .errors import BtfquiltError

__all__ = [
    "StoreURL",
    "check_store_output",
    "is_url",
    "location",
    "remote_atomic_dir",
    "remote_bytes",
    "remote_store",
]

_URL = re.compile(r"(?P<scheme>[A-Za-z][A-Za-z0-9+.-]*)://(?P<rest>.*)", re.DOTALL)
#: fsspec's protocol and the extra that installs it, for the message when it is missing.
_EXTRAS = {"s3": "s3", "s3a": "s3"}


def is_url(path: Any) -> bool:
    """Whether ``path`` is a store's URL (not a local path, nor ``file://``)."""
    if isinstance(path, StoreURL):
        return True
    m = _URL.match(path) if isinstance(path, str) else None
    return m is not None and m["scheme"].lower() != "file"


def location(path: str | os.PathLike[str] | StoreURL) -> Path | StoreURL:
    """A local path, or the :class:`StoreURL` of a URL (``file://`` URLs are local paths)."""
    if isinstance(path, StoreURL | Path):
        return path
    if isinstance(path, str):
        m = _URL.match(path)
        if m is not None:
            if m["scheme"].lower() != "file":
                return StoreURL(path)
            rest = m["rest"]
            if rest.startswith("localhost/"):
                rest = rest[len("localhost") :]
            if not rest.startswith("/"):
                raise BtfquiltError(
                    "expected file:///absolute/path (a file URL names no other host)",
                    path=path,
                )
            return Path(unquote(rest))
    return Path(path)


def _why(e: BaseException) -> str:
    """An error of a storage client in our words (its text may quote a request's headers)."""
    name = type(e).__name__
    if isinstance(e, FileNotFoundError):
        return "no such object"
    if isinstance(e, PermissionError) or name in ("AccessDenied", "InvalidAccessKeyId"):
        return "access denied: check the credentials"
    if name in ("NoCredentialsError", "PartialCredentialsError"):
        return "no credentials found (AWS_ACCESS_KEY_ID and AWS_SECRET_ACCESS_KEY, or ~/.aws)"
    if "Connect" in name or "Endpoint" in name or isinstance(e, ConnectionError | TimeoutError):
        return "cannot connect to the storage service"
    if name == "NoSuchBucket":
        return "no such bucket"
    return f"the storage service refused ({name})"


class StoreURL:
    """The URL of a store or of one of its members: what a message names, and the fsspec
    filesystem that reads it. Immutable; compares as its text."""

    __slots__ = ("_fs", "scheme", "url")

    def __init__(self, url: str) -> None:
        m = _URL.fullmatch(url)
        if m is None:
            raise BtfquiltError(f"not a URL: {url[:100]!r}")
        scheme, rest = m["scheme"].lower(), m["rest"].rstrip("/")
        host = rest.split("/", 1)[0]
        if "@" in host:  # never repeated: it may be a secret
            raise BtfquiltError(
                f"{scheme}://...: a URL with credentials in it is refused; give them in the "
                "environment or the storage's configuration files (AWS_ACCESS_KEY_ID, ~/.aws)"
            )
        if "?" in rest or "#" in rest:
            raise BtfquiltError(f"expected {scheme}://BUCKET/PATH, without ? or #", path=url)
        if not host:
            raise BtfquiltError(f"expected {scheme}://BUCKET/PATH", path=url)
        self.scheme, self.url = scheme, f"{scheme}://{rest}"
        self._fs: Any = None

    def __str__(self) -> str:
        return self.url

    def __repr__(self) -> str:
        return f"StoreURL({self.url!r})"

    def __eq__(self, other: object) -> bool:
        return isinstance(other, StoreURL) and other.url == self.url

    def __hash__(self) -> int:
        return hash(self.url)

    def __truediv__(self, key: str) -> StoreURL:
        return StoreURL(f"{self.url}/{key}")

    def __reduce__(self) -> tuple[Any, ...]:  # the filesystem is made again where it is used
        return (StoreURL, (self.url,))

    @property
    def name(self) -> str:
        return self.url.rsplit("/", 1)[-1]

    @property
    def parent(self) -> StoreURL:
        head = self.url.rsplit("/", 1)[0]
        return StoreURL(head) if head.count("/") >= 2 and not head.endswith(":/") else self

    def resolve(self) -> StoreURL:
        return self

    def filesystem(self) -> tuple[Any, str]:
        """(fsspec filesystem, the path on it)."""
        if self._fs is None:
            try:
                import fsspec

                self._fs = fsspec.url_to_fs(self.url)
            except ImportError:
                extra = _EXTRAS.get(self.scheme)
                hint = f"install btfquilt[{extra}]" if extra else "install its fsspec backend"
                raise BtfquiltError(
                    f"reading {self.scheme}:// needs a package that is not installed ({hint})",
                    path=self,
                ) from None
            except ValueError:
                raise BtfquiltError(
                    f"unknown URL scheme {self.scheme!r} (expected s3:// or another of fsspec's)",
                    path=self,
                ) from None
        fs, root = self._fs
        return fs, root

    def call(self, what: str, fn: str, *args: Any, **kw: Any) -> Any:
        """``fs.fn(path, *args)``, a failure one :class:`BtfquiltError` naming the URL."""
        fs, root = self.filesystem()
        try:
            return getattr(fs, fn)(root, *args, **kw)
        except BtfquiltError:
            raise
        except Exception as e:
            raise BtfquiltError(f"cannot {what} ({_why(e)})", path=self) from None


def _object_stat(size: int) -> os.stat_result:
    return os.stat_result((stat.S_IFREG | 0o444, 0, 0, 1, 0, 0, size, 0, 0, 0))


class RemoteMembers(Members):
    """:class:`~._store.Members` of a store on a URL: objects checked by their listing (a
    "folder" there is a prefix; there are no links, FIFOs or devices), each checked once."""

    def __init__(self, root: StoreURL, *, require_shards: bool = True) -> None:
        self.url = root
        self.root = root  # type: ignore[assignment]  # in messages only, as root / key
        self.require_shards = require_shards
        self._seen: dict[str, os.stat_result] = {}

    def check(self, key: str, *, required: bool | None = None) -> os.stat_result | None:
        if required is None:
            required = self.require_shards and key.startswith(SHARDS)
        if any(p in ("", ".", "..") for p in key.split("/")):
            raise BtfquiltError(f"unexpected member name {key!r}", path=self.root)
        if key in self._seen:
            return self._seen[key]
        url = self.url / key
        fs, path = url.filesystem()
        try:
            info = fs.info(path)
        except FileNotFoundError:
            info = None
        except Exception as e:
            _, fld = self._where(key)
            raise BtfquiltError(f"cannot read ({_why(e)})", path=url, field=fld) from None
        what = self._what(key, "the object")
        if info is None or info.get("type") == "directory":
            if info is not None and not key.startswith(SHARDS) and key.endswith(".json"):
                raise BtfquiltError(f"{what} is a folder, not an object; refused", path=url)
            if required or info is not None:
                raise self._missing(key)
            return None
        size = int(info.get("size") or 0)
        if size <= 0:
            raise BtfquiltError(
                f"{what} is empty (an incomplete or damaged store)",
                path=url,
                field=self._where(key)[1],
            )
        st = _object_stat(size)
        self._seen[key] = st
        return st

    def read(self, key: str, limit: int) -> bytes:
        url = self.url / key
        data: bytes = url.call("read it", "cat_file", start=0, end=limit)
        return data


def remote_store(members: RemoteMembers) -> Any:
    """A read-only Zarr store over the members that :class:`RemoteMembers` allows (zarr's
    fsspec store), refusing, rather than reading as absent, a missing shard."""
    from zarr.storage import FsspecStore

    from ._store import MAX_METADATA_BYTES

    class CheckedRemoteStore(FsspecStore):
        def _allowed(self, key: str) -> bool:
            st = members.check(key)
            if st is not None and not key.startswith(SHARDS) and st.st_size > MAX_METADATA_BYTES:
                raise BtfquiltError(
                    f"metadata over {MAX_METADATA_BYTES} bytes is refused", path=members.root / key
                )
            return st is not None

        async def get(self, key: str, prototype: Any = None, byte_range: Any = None) -> Any:
            if not self._allowed(key):
                return None
            return await super().get(key, prototype, byte_range)

        async def get_partial_values(self, prototype: Any, key_ranges: Any) -> Any:
            key_ranges = list(key_ranges)
            for key, _ in key_ranges:
                self._allowed(key)
            return await super().get_partial_values(prototype, key_ranges)

    import fsspec

    fs, root = members.url.filesystem()
    if getattr(fs, "async_impl", False):  # Zarr's store wants one made for its event loop
        fs, root = fsspec.url_to_fs(members.url.url, asynchronous=True)
    else:
        from fsspec.implementations.asyn_wrapper import AsyncFileSystemWrapper

        fs = AsyncFileSystemWrapper(fs)
    return CheckedRemoteStore(fs, read_only=True, path=root)


def remote_bytes(url: StoreURL) -> int:
    """Bytes stored under ``url``."""
    return int(url.call("list it", "du", total=True))


def _holds_store(url: StoreURL) -> bool:
    import json

    try:
        meta = json.loads((url / "zarr.json").call("read it", "cat_file", start=0, end=1 << 22))
    except (BtfquiltError, ValueError):
        return False
    attrs = meta.get("attributes", {}) if isinstance(meta, dict) else {}
    head = attrs.get("btfquilt", {}) if isinstance(attrs, dict) else {}
    return isinstance(head, dict) and head.get("format") == "btf"


def check_store_output(
    path: str | os.PathLike[str] | StoreURL, force: bool, kind: OutputKind
) -> Path | StoreURL:
    """:func:`~._atomic.check_output` of a store's output, on a URL too: an existing store is
    replaced only with ``force``, anything else under the URL never."""
    where = location(path)
    if isinstance(where, Path):
        return check_output(where, force, kind)
    if kind.name != "a btfquilt BTF store":
        raise BtfquiltError(
            f"{kind.name} is written to a local or shared folder, not a URL", path=where
        )
    if where.call("look at it", "exists"):
        if not force:
            raise BtfquiltError("already exists (use --force to overwrite)", path=where)
        if not _holds_store(where):
            raise BtfquiltError(
                f"is not {kind.name}; refusing to replace it even with --force", path=where
            )
    bucket = StoreURL(where.url.split("/", 3)[0] + "//" + where.url.split("/", 3)[2])
    if bucket != where and not bucket.call("look for its bucket", "exists"):
        raise BtfquiltError("no such bucket", path=bucket)
    return where


def _remove(url: StoreURL) -> None:
    with contextlib.suppress(BtfquiltError):
        if url.call("look at it", "exists"):
            url.call("remove it", "rm", recursive=True)


def _commit(tmp: StoreURL, url: StoreURL, force: bool, kind: OutputKind) -> None:
    """Copy ``tmp`` to ``url``, the group's zarr.json last (what makes it a store), then remove
    ``tmp``; an existing store at ``url`` loses its zarr.json first."""
    fs, src = tmp.filesystem()
    _, dst = url.filesystem()
    with deferred_interrupt():
        check_store_output(url, force, kind)  # again: it may have appeared meanwhile
        if url.call("look at it", "exists"):
            with contextlib.suppress(BtfquiltError):
                (url / "zarr.json").call("replace it", "rm")
            url.call("replace it", "rm", recursive=True)
        names = tmp.call("list it", "find")
        head = f"{src}/zarr.json"
        rest = [n for n in names if n != head]
        try:  # the objects together (server-side copies), then what makes them a store
            if rest:
                fs.copy(rest, [dst + n[len(src) :] for n in rest])
            fs.copy(head, f"{dst}/zarr.json")
        except Exception as e:
            raise BtfquiltError(f"cannot write it ({_why(e)})", path=url) from None
        _remove(tmp)


@contextlib.contextmanager
def remote_atomic_dir(url: StoreURL, force: bool, *, kind: OutputKind) -> Iterator[StoreURL]:
    """Yield a temporary prefix beside ``url`` (named as :func:`~._atomic.temporary_path`
    names); it is copied to ``url`` if the block succeeds and removed in any case."""
    check_store_output(url, force, kind)
    tmp = url.parent / temporary_path(Path(url.name)).name
    try:
        yield tmp
        _commit(tmp, url, force, kind)
    except BaseException:
        with deferred_interrupt():
            _remove(tmp)
        raise
