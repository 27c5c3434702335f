"""The Quilting Map: the synthesis result as an index image into the sample.

Each output texel holds r = (row, col), the coordinate of a sample texel; the synthesized BTF is
Q(r), the sample's value there. Stored as ``NAME.qmap.npz`` (a NumPy zip, read without pickle):

    indices    uint16 (H, W, 2)   sample (row, col) of each output texel; row 0 on top
    patch_ids  uint32 (H, W)      which placed patch each texel shows (for seam maps)
    meta       str (JSON)         {"format": "qmap", "version": 1, "sample_shape": [Hs, Ws],
                                   "sample_hash", "patch", "overlap", "p", "rule", "candidates",
                                   "ssd_weight", "usage_weight", "tolerance", "seed",
                                   "tileable", "cut", "cut_cost", "cut_jump", "sample_wraps",
                                   "margin", "features"}

For the renderer, a map can also live inside the material bundle (``quilting_map.bin``, see
``docs/format-bundle.md`` and :func:`btfquilt.compress.bundle.attach_quilting_map`).
"""

from __future__ import annotations

import contextlib
import hashlib
import io
import json
import math
import os
import stat
import zipfile
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, BinaryIO

import numpy as np
from numpy.typing import NDArray

from ._atomic import atomic_file, kind_of, open_regular
from .errors import BtfquiltError

__all__ = ["FORMAT_VERSION", "QuiltingMap", "sample_hash"]

FORMAT_VERSION = 1
#: Limits of reading a map, those of import's zip archives (``btfquilt.io._container``): the
#: largest array member, the largest metadata, the ratio of declared to stored bytes beyond which
#: a member (over ``_RATIO_FLOOR`` bytes) or the whole file is a zip bomb, and the largest
#: ``.npy`` header.
MAX_MEMBER_BYTES = 1 << 30
MAX_META_BYTES = 16 << 20
MAX_RATIO = 100
_RATIO_FLOOR = 1 << 20
MAX_HEADER_BYTES = 10000
#: The largest sample edge a map can index (uint16 indices).
MAX_SAMPLE_EDGE = 65536


def sample_hash(array: NDArray[Any]) -> str:
    """A short, stable identity of a sample: SHA-256 of its shape, dtype and bytes."""
    a = np.ascontiguousarray(array)
    h = hashlib.sha256(f"{a.shape}{a.dtype.str}".encode())
    h.update(a.data)  # the bytes, without a copy
    return h.hexdigest()[:16]


@dataclass(eq=False)
class QuiltingMap:
    """An index image into the sample, with how it was made.

    Attributes
    ----------
    indices : ndarray of uint16, shape (H, W, 2)
        Sample (row, col) of each output texel.
    patch_ids : ndarray of uint32, shape (H, W)
        The patch each texel came from, in placement order.
    meta : dict
        ``sample_shape``, ``sample_hash``, ``patch``, ``overlap``, ``p``, ``seed``, ``tileable``...
    """

    indices: NDArray[np.uint16]
    patch_ids: NDArray[np.uint32]
    meta: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        i = self.indices
        if i.ndim != 3 or i.shape[2] != 2 or i.dtype != np.uint16:
            raise BtfquiltError(
                f"expected uint16 (H, W, 2), got {i.dtype} {i.shape}", field="indices"
            )
        if self.patch_ids.shape != i.shape[:2]:
            raise BtfquiltError("expected the shape of the indices", field="patch_ids")
        hs, ws = self.sample_shape
        if i.size and (int(i[..., 0].max()) >= hs or int(i[..., 1].max()) >= ws):
            raise BtfquiltError(f"indices outside the {hs} x {ws} sample", field="indices")

    @property
    def size(self) -> tuple[int, int]:
        """(rows, cols) of the output."""
        return self.indices.shape[0], self.indices.shape[1]

    @property
    def sample_shape(self) -> tuple[int, int]:
        hs, ws = self.meta.get("sample_shape", (65536, 65536))
        return int(hs), int(ws)

    @property
    def tileable(self) -> bool:
        return bool(self.meta.get("tileable", False))

    def apply(self, sample: NDArray[Any], axes: tuple[int, int] = (0, 1)) -> NDArray[Any]:
        """Gather ``sample`` through the map along its (row, col) ``axes``.

        A (Hs, Ws, ...) array gives (H, W, ...); a dense BTF (V, L, Hs, Ws, 3) with
        ``axes=(2, 3)`` gives (V, L, H, W, 3).
        """
        a = np.asarray(sample)
        if (a.shape[axes[0]], a.shape[axes[1]]) != self.sample_shape:
            raise BtfquiltError(
                f"the map indexes a {self.sample_shape} sample, got {a.shape} on axes {axes}"
            )
        a = np.moveaxis(a, axes, (0, 1))
        out = a[self.indices[..., 0], self.indices[..., 1]]
        return np.moveaxis(out, (0, 1), axes)

    def seam_pairs(self) -> tuple[NDArray[np.intp], NDArray[np.intp]]:
        """Adjacent output texels (horizontal and vertical, across the wrap when tileable) whose
        sample texels are not adjacent: two (n, 2) arrays of output (row, col), a and its
        right or lower neighbour b."""
        h, w = self.size
        hs, ws = self.sample_shape
        wraps = bool(self.meta.get("sample_wraps", False))
        idx = self.indices.astype(np.int64)
        firsts, seconds = [], []
        for axis, step in ((1, (0, 1)), (0, (1, 0))):
            nb = np.roll(idx, -1, axis=axis)
            expect = idx + np.array(step)
            if wraps:
                expect %= np.array([hs, ws])
            broken = np.any(nb != expect, axis=-1)
            if not self.tileable:  # no pair across the output's edge
                if axis == 1:
                    broken[:, w - 1] = False
                else:
                    broken[h - 1, :] = False
            a = np.argwhere(broken)
            b = a + np.array(step)
            b %= np.array([h, w])
            firsts.append(a)
            seconds.append(b)
        return np.concatenate(firsts), np.concatenate(seconds)

    def seam_mask(self) -> NDArray[np.bool_]:
        """Output texels that lie on a seam (either side of a broken adjacency), (H, W)."""
        a, b = self.seam_pairs()
        m = np.zeros(self.size, dtype=bool)
        m[a[:, 0], a[:, 1]] = True
        m[b[:, 0], b[:, 1]] = True
        return m

    # -- storage -------------------------------------------------------------------------------
    def save(self, path: str | os.PathLike[str], force: bool = False) -> Path:
        """Write ``path`` (``*.qmap.npz``) atomically."""
        meta = {"format": "qmap", "version": FORMAT_VERSION, **self.meta}
        with atomic_file(path, force) as tmp:
            with open(tmp, "wb") as f:
                np.savez(
                    f,
                    indices=self.indices,
                    patch_ids=self.patch_ids,
                    meta=np.array(json.dumps(meta)),
                )
        return Path(path)

    @classmethod
    def load(cls, path: str | os.PathLike[str]) -> QuiltingMap:
        """Read and validate a ``*.qmap.npz``, as untrusted input.

        Read with the limits of import's zip archives (:mod:`btfquilt.io._container`): only a
        regular file (a FIFO, a device or a folder is refused before it is read), members'
        declared sizes checked against the archive before anything is inflated (at most
        :data:`MAX_MEMBER_BYTES`, at most :data:`MAX_RATIO`-fold), each array's header checked
        (dtype, shape, a bounded header) and its size matched to the member's before its data
        is read; the metadata must be JSON naming its format, version and ``sample_shape``.
        """
        path = Path(path)
        with _open_regular(path) as f:
            size = os.fstat(f.fileno()).st_size
            if size == 0:
                raise BtfquiltError("empty file; expected a Quilting Map (.qmap.npz)", path=path)
            if f.read(6) == b"\x93NUMPY":
                raise BtfquiltError(
                    "a single NumPy array (.npy), not a Quilting Map (a .qmap.npz holding "
                    "indices, patch_ids and meta)",
                    path=path,
                )
            f.seek(0)
            try:
                z = zipfile.ZipFile(f)
            except Exception:  # zipfile raises many types on a corrupt archive
                what = kind_of(path)
                if what is None or what == "a zip archive":
                    what = "a damaged zip archive, or none"
                raise BtfquiltError(
                    f"not a Quilting Map file (.qmap.npz): {what}", path=path
                ) from None
            with z:
                infos = _map_members(z, path, size)
                arrays = {k: _read_npy(z, infos[k], path, k) for k in _MEMBERS}
        try:
            meta = json.loads(str(arrays["meta"]))
        except json.JSONDecodeError as e:
            raise BtfquiltError(f"not JSON ({e})", path=path, field="meta") from None
        except RecursionError:
            raise BtfquiltError("JSON nested too deep", path=path, field="meta") from None
        if not isinstance(meta, dict) or meta.get("format") != "qmap":
            raise BtfquiltError('expected {"format": "qmap"}', path=path, field="meta")
        version = meta.get("version")
        if not isinstance(version, int) or isinstance(version, bool) or version > FORMAT_VERSION:
            raise BtfquiltError(
                f"format version {meta.get('version')!r} is not one this btfquilt reads "
                f"(<= {FORMAT_VERSION})",
                path=path,
                field="meta.version",
            )
        shape = meta.get("sample_shape")
        if shape is None:
            raise BtfquiltError("missing", path=path, field="meta.sample_shape")
        if not (
            isinstance(shape, list)
            and len(shape) == 2
            and all(isinstance(s, int) and not isinstance(s, bool) for s in shape)
            and all(1 <= s <= MAX_SAMPLE_EDGE for s in shape)
        ):
            raise BtfquiltError(
                f"expected [rows, cols], each 1 to {MAX_SAMPLE_EDGE}, got {shape!r}"[:200],
                path=path,
                field="meta.sample_shape",
            )
        if not isinstance(meta.get("sample_hash", ""), str):
            raise BtfquiltError("expected a string", path=path, field="meta.sample_hash")
        try:
            return cls(arrays["indices"], arrays["patch_ids"], meta)
        except BtfquiltError as e:
            raise BtfquiltError(str(e), path=path) from None

    def check_sample(
        self,
        array: NDArray[Any],
        what: str = "the sample",
        *,
        path: str | os.PathLike[str] | None = None,
        hint: str | None = None,
    ) -> None:
        """Refuse ``array`` unless it is the sample this map was made from (its
        ``sample_hash``); a map without a hash is refused too. ``path`` (the map) and ``hint``
        (how to override) go into the message."""
        expected = self.meta.get("sample_hash")
        got = sample_hash(array)
        if expected != got:
            if expected:
                message = f"this Quilting Map was made from sample {expected}, but {what} is {got}"
            else:
                message = f"this Quilting Map names no sample_hash to check against {what} ({got})"
            raise BtfquiltError(
                message + (f"; {hint}" if hint else ""), path=path, field="sample_hash"
            )


# -- reading a map as untrusted input ----------------------------------------------------------

_MEMBERS = ("indices", "patch_ids", "meta")


@contextlib.contextmanager
def _open_regular(path: Path) -> Iterator[BinaryIO]:
    """``path`` opened for reading, refused unless it is a regular file (a FIFO opens without
    blocking and is refused, as are devices, sockets and folders)."""

    def refused(mode: int) -> BtfquiltError:
        what = (kind_of(path) or "a folder") if stat.S_ISDIR(mode) else "not a regular file"
        return BtfquiltError(f"not a Quilting Map file (.qmap.npz): {what}", path=path)

    def unreadable(e: OSError) -> BtfquiltError:
        if isinstance(e, FileNotFoundError):
            return BtfquiltError("no such file", path=path)
        if isinstance(e, IsADirectoryError):
            return refused(stat.S_IFDIR)
        return BtfquiltError(f"cannot read ({e.strerror or e})", path=path)

    with open_regular(path, refused=refused, unreadable=unreadable) as f:
        yield f


def _map_members(z: zipfile.ZipFile, path: Path, size: int) -> dict[str, zipfile.ZipInfo]:
    """The members ``indices``, ``patch_ids`` and ``meta`` (``NAME.npy``), checked as import
    checks a zip: no links, no encryption, no duplicates, declared sizes within the limits."""
    found: dict[str, zipfile.ZipInfo] = {}
    total = 0
    for info in z.infolist():
        name = info.filename.removesuffix(".npy")
        if name not in _MEMBERS:
            continue
        if name in found:
            raise BtfquiltError(f"member {info.filename!r} appears twice", path=path, field=name)
        if stat.S_ISLNK(info.external_attr >> 16) or info.is_dir():
            raise BtfquiltError(f"member {info.filename!r} is not a file", path=path, field=name)
        if info.flag_bits & 0x1:
            raise BtfquiltError("encrypted members are not supported", path=path, field=name)
        limit = MAX_META_BYTES if name == "meta" else MAX_MEMBER_BYTES
        if info.file_size > limit:
            raise BtfquiltError(
                f"declares {info.file_size} bytes; members over {limit} bytes are refused",
                path=path,
                field=name,
            )
        if info.file_size > _RATIO_FLOOR and info.file_size > MAX_RATIO * max(
            info.compress_size, 1
        ):
            raise BtfquiltError(
                f"expands {info.file_size / max(info.compress_size, 1):.0f}-fold (from "
                f"{info.compress_size} to {info.file_size} bytes); more than {MAX_RATIO}-fold "
                "is refused as a zip bomb",
                path=path,
                field=name,
            )
        total += info.file_size
        found[name] = info
    for name in _MEMBERS:
        if name not in found:
            raise BtfquiltError(f"missing array {name!r}", path=path, field=name)
    if total > _RATIO_FLOOR and total > MAX_RATIO * max(size, 1):
        raise BtfquiltError(
            f"members declare {total} bytes in all from a file of {size} bytes; more than "
            f"{MAX_RATIO}-fold is refused as a zip bomb",
            path=path,
        )
    return found


def _read_npy(z: zipfile.ZipFile, info: zipfile.ZipInfo, path: Path, name: str) -> NDArray[Any]:
    """Member ``name``: its header read (bounded) and checked for the dtype and the number of
    dimensions the map's arrays have, its data size matched to the member's, then its data."""
    kind, itemsizes, ndim = {
        "indices": ("u", (2,), 3),
        "patch_ids": ("u", (1, 2, 4), 2),
        "meta": ("U", None, 0),
    }[name]
    fmt = np.lib.format
    try:
        with z.open(info) as m:
            # The header's declared length is checked before the header is read.
            head = m.read(12)
            if head[:6] != fmt.MAGIC_PREFIX or len(head) < 10:
                raise BtfquiltError("not a .npy array", path=path, field=name)
            if head[6] not in (1, 2) or head[7] != 0:
                raise BtfquiltError(f".npy version {head[6]}.{head[7]} is not read (1.0, 2.0)",
                                    path=path, field=name)  # fmt: skip
            start = 10 if head[6] == 1 else 12  # a 2-byte length, or a 4-byte one
            hlen = int.from_bytes(head[8:start], "little")
            if hlen > MAX_HEADER_BYTES:
                raise BtfquiltError(
                    f"an array header of {hlen} bytes; at most {MAX_HEADER_BYTES} are read",
                    path=path,
                    field=name,
                )
            buf = io.BytesIO(head + m.read(max(start + hlen - len(head), 0)))
            version = fmt.read_magic(buf)
            read_header = fmt.read_array_header_1_0 if version == (1, 0) else (
                fmt.read_array_header_2_0
            )  # fmt: skip
            shape, fortran, dtype = read_header(buf, MAX_HEADER_BYTES)
            if (
                dtype.hasobject
                or dtype.kind != kind
                or len(shape) != ndim
                or any(d < 0 for d in shape)
                or (itemsizes is not None and dtype.itemsize not in itemsizes)
            ):
                raise BtfquiltError(
                    f"expected a {ndim}-D array of kind {kind!r}, got {dtype.str} {shape}"[:200],
                    path=path,
                    field=name,
                )
            nbytes = math.prod(shape) * dtype.itemsize
            held = info.file_size - buf.tell()
            if nbytes != held:
                raise BtfquiltError(
                    f"its header declares {nbytes} bytes of data (shape {list(shape)} of "
                    f"{dtype.str}), the member holds {held}",
                    path=path,
                    field=name,
                )
            data = m.read(nbytes + 1)
    except BtfquiltError:
        raise
    except Exception as e:  # header syntax, zlib, CRC: ValueError, SyntaxError, BadZipFile ...
        message = f"unreadable array ({type(e).__name__}: {e})"[:300]
        raise BtfquiltError(message, path=path, field=name) from None
    if len(data) != nbytes:
        raise BtfquiltError(f"holds {len(data)} bytes of data, expected {nbytes}", path=path,
                            field=name)  # fmt: skip
    a = np.frombuffer(data, dtype=dtype).reshape(shape, order="F" if fortran else "C")
    native = {"indices": np.uint16, "patch_ids": np.uint32}.get(name)
    return a if native is None else np.ascontiguousarray(a, dtype=native)
