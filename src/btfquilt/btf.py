"""The dense BTF: an array (view, light, row, col, channel) with its direction tables.

On disk a BTF is a Zarr v3 store, ``NAME.btf.zarr``::

    NAME.btf.zarr/
      zarr.json        group attributes: {"btfquilt": {"format": "btf", "version": 1},
                        "name", "color_space": "linear-srgb", "provenance": {...},
                        "views": {"name", "theta_deg": [...], "phi_deg": [...]}, "lights": {...}}
      data/            float16 or float32, shape (V, L, H, W, 3); one shard per view,
                       inner chunks of (1, 9, 128, 128, 3), each with a CRC-32C

so one view is one shard file, and a group of 9 lights or one tile of texels is a set of inner
chunks that are read by byte range without decoding the rest. Values are linear RGB radiance
under a distant light of unit irradiance (normal to the light), the cosine on the macro surface
included, as in measured BTFs. Row 0 is the top row of the image.
"""

from __future__ import annotations

import contextlib
import json
import os
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ._atomic import STORE, atomic_dir, deferred_interrupt, kind_of
from ._remote import RemoteMembers, StoreURL, location, remote_atomic_dir, remote_bytes
from ._store import Members, describe, read_json, shard_key
from .directions import MAX_DIRECTIONS, DirectionSet
from .errors import BtfquiltError

__all__ = [
    "BTF",
    "FORMAT_VERSION",
    "BTFWriter",
    "describe_btf",
    "describe_store",
    "has_checksums",
    "open_btf",
    "verify_btf",
]

FORMAT_VERSION = 1
COLOR_SPACES = ("linear-srgb",)
DTYPES = ("float16", "float32")

F32 = NDArray[np.float32]


def _tile(n: int) -> int:
    """Inner chunk edge for an image edge of ``n`` texels: 128, or all of it when smaller
    (smaller chunks add Zarr's cost per chunk to every read)."""
    return min(128, n)


#: Lights per inner chunk: Zarr's cost per chunk dominates reading a view or a tile, and
#: decoding 9 lights to read one stays cheap.
LIGHT_CHUNK = 9


def _codecs() -> tuple[Any, Any]:
    """The codecs of each inner chunk. Blosc's LZ4 on bit planes: as tight as zstd on half-float
    views and faster to decode, which is most of the time of reading a view. Then a CRC-32C
    (Zarr puts one on each shard index already): damaged bytes are an error on reading, not
    wrong values. Stores written without it still read."""
    import zarr.codecs

    return (
        zarr.codecs.BloscCodec(cname="lz4", clevel=5, shuffle="bitshuffle"),
        zarr.codecs.Crc32cCodec(),
    )


#: Bounds on what a store may declare, checked before anything is allocated.
MAX_EDGE = 1 << 16
#: One view (a shard) is decoded whole into memory.
MAX_VIEW_BYTES = 1 << 34


@dataclass(eq=False)
class BTF:
    """A dense BTF, in memory (numpy) or lazily on disk (a Zarr array).

    Parameters
    ----------
    data : ndarray or zarr.Array of shape (V, L, H, W, 3)
        Linear RGB; float32 in memory, float16 or float32 on disk.
    views, lights : DirectionSet
        The V view and L light directions, in the tangent frame.
    name : str
    color_space : str
        Only ``"linear-srgb"``.
    provenance : dict
        JSON-serializable: what made it (tool, material, seed, source file, ...).
    path : Path, optional
        The store it was opened from, for error messages.
    """

    data: Any
    views: DirectionSet
    lights: DirectionSet
    name: str = "btf"
    color_space: str = "linear-srgb"
    provenance: dict[str, Any] = field(default_factory=dict)
    path: Path | StoreURL | None = None

    def __post_init__(self) -> None:
        where = self.path
        shape = tuple(self.data.shape)
        if len(shape) != 5 or shape[4] != 3:
            raise BtfquiltError(
                f"expected shape (view, light, row, col, 3), got {shape}", path=where, field="data"
            )
        if shape[0] != len(self.views):
            raise BtfquiltError(
                f"{shape[0]} views in the data but {len(self.views)} in the table",
                path=where,
                field="views",
            )
        if shape[1] != len(self.lights):
            raise BtfquiltError(
                f"{shape[1]} lights in the data but {len(self.lights)} in the table",
                path=where,
                field="lights",
            )
        if min(shape) == 0:
            raise BtfquiltError(f"empty array of shape {shape}", path=where, field="data")
        if np.dtype(self.data.dtype).name not in DTYPES:
            raise BtfquiltError(
                f"expected dtype float16 or float32, got {self.data.dtype}",
                path=where,
                field="data",
            )
        if self.color_space not in COLOR_SPACES:
            raise BtfquiltError(
                f"unsupported colour space {self.color_space!r}; expected one of {COLOR_SPACES}",
                path=where,
                field="color_space",
            )
        if isinstance(self.data, np.ndarray):
            self._check_finite(self.data, "the data")

    # -- shape ---------------------------------------------------------------------------------
    @property
    def shape(self) -> tuple[int, int, int, int, int]:
        s = tuple(self.data.shape)
        return (s[0], s[1], s[2], s[3], s[4])

    @property
    def size(self) -> tuple[int, int]:
        """(rows, cols) of the texture."""
        return self.shape[2], self.shape[3]

    @property
    def is_lazy(self) -> bool:
        return not isinstance(self.data, np.ndarray)

    # -- reading -------------------------------------------------------------------------------
    def _check_finite(self, a: np.ndarray, what: str) -> None:
        if not np.all(np.isfinite(a)):
            raise BtfquiltError(
                f"non-finite values (NaN or inf) in {what}", path=self.path, field="data"
            )

    def read(
        self,
        view: Any = slice(None),
        light: Any = slice(None),
        rows: Any = slice(None),
        cols: Any = slice(None),
    ) -> F32:
        """Read a block as float32, reading from disk only the chunks it touches."""
        a = np.asarray(self.data[view, light, rows, cols, :], dtype=np.float32)
        if self.is_lazy:
            self._check_finite(a, f"view {view}, light {light}, rows {rows}, cols {cols}")
        return a

    def view(self, i: int) -> F32:
        """All light images of view ``i``: (L, H, W, 3)."""
        return self.read(i)

    def light(self, j: int) -> F32:
        """All view images of light ``j``: (V, H, W, 3)."""
        return self.read(slice(None), j)

    def tile(self, row0: int, row1: int, col0: int, col1: int) -> F32:
        """Every direction pair of a rectangle of texels: (V, L, row1-row0, col1-col0, 3)."""
        return self.read(slice(None), slice(None), slice(row0, row1), slice(col0, col1))

    def load(self) -> BTF:
        """This BTF with its data read into memory as float32."""
        return BTF(
            self.read(),
            self.views,
            self.lights,
            self.name,
            self.color_space,
            dict(self.provenance),
            self.path,
        )

    def iter_views(self) -> Iterator[tuple[int, F32]]:
        """(index, (L, H, W, 3)) for each view, one at a time."""
        for i in range(self.shape[0]):
            yield i, self.view(i)

    # -- writing -------------------------------------------------------------------------------
    def save(
        self,
        path: str | os.PathLike[str],
        *,
        dtype: str = "float16",
        force: bool = False,
        progress: bool = False,
    ) -> Path | StoreURL:
        """Write to a ``.btf.zarr`` store atomically; see the module docstring for the layout."""
        from ._progress import progress_bar

        with BTFWriter(
            path,
            self.views,
            self.lights,
            self.size,
            name=self.name,
            provenance=self.provenance,
            dtype=dtype,
            force=force,
        ) as w:
            for i, block in progress_bar(
                self.iter_views(), total=self.shape[0], desc="write", unit="view", enabled=progress
            ):
                w.write_view(i, block)
        return w.path

    def attrs(self) -> dict[str, Any]:
        """The store's group attributes."""

        def table(d: DirectionSet) -> dict[str, Any]:
            t, p = d.degrees()
            return {"name": d.name, "theta_deg": t, "phi_deg": p}

        return {
            "btfquilt": {"format": "btf", "version": FORMAT_VERSION},
            "name": self.name,
            "color_space": self.color_space,
            "provenance": self.provenance,
            "views": table(self.views),
            "lights": table(self.lights),
        }


class BTFWriter:
    """Write a ``.btf.zarr`` store one view at a time; atomic: it appears only on success.

    Use as a context manager; every view must be written before the block ends.

    Examples
    --------
    >>> import tempfile
    >>> from btfquilt.directions import uniform_hemisphere
    >>> views = lights = uniform_hemisphere(2)
    >>> block = np.zeros((len(lights), 4, 4, 3), np.float32)  # (L, H, W, 3)
    >>> with tempfile.TemporaryDirectory() as tmp:
    ...     with BTFWriter(Path(tmp) / "x.btf.zarr", views, lights, (4, 4)) as w:
    ...         for i in range(len(views)):
    ...             w.write_view(i, block)
    ...     open_btf(Path(tmp) / "x.btf.zarr").shape
    (2, 2, 4, 4, 3)
    """

    def __init__(
        self,
        path: str | os.PathLike[str] | StoreURL,
        views: DirectionSet,
        lights: DirectionSet,
        size: tuple[int, int],
        *,
        name: str = "btf",
        provenance: Mapping[str, Any] | None = None,
        dtype: str = "float16",
        force: bool = False,
    ) -> None:
        if dtype not in DTYPES:
            raise BtfquiltError(f"expected float16 or float32, got {dtype!r}", field="dtype")
        self.path = location(path)
        self._head = BTF(
            np.zeros((len(views), len(lights), 1, 1, 3), np.float32),
            views,
            lights,
            name,
            provenance=dict(provenance or {}),
        )
        json.dumps(self._head.provenance)  # must be JSON-serializable
        self._size, self._dtype, self._force = size, dtype, force
        self._written = np.zeros(len(views), dtype=bool)
        self._stats = _Stats()  # of the values as stored

    def __enter__(self) -> BTFWriter:
        h, w = self._size
        nv, nl = len(self._head.views), len(self._head.lights)
        th, tw, lc = _tile(h), _tile(w), min(LIGHT_CHUNK, nl)
        import zarr

        with contextlib.ExitStack() as stack:
            output: contextlib.AbstractContextManager[Path | StoreURL] = (
                atomic_dir(self.path, self._force, kind=STORE)
                if isinstance(self.path, Path)
                else remote_atomic_dir(self.path, self._force, kind=STORE)
            )
            tmp = stack.enter_context(output)
            with deferred_interrupt():
                self._group = zarr.open_group(store=str(tmp), mode="w", zarr_format=3)
                self._group.attrs.update(self._head.attrs())
                self._array = self._group.create_array(
                    "data",
                    shape=(nv, nl, h, w, 3),
                    dtype=self._dtype,
                    chunks=(1, lc, th, tw, 3),
                    shards=(1, -(-nl // lc) * lc, -(-h // th) * th, -(-w // tw) * tw, 3),
                    compressors=_codecs(),
                    fill_value=0.0,
                    # Every view a shard file, even all zeros: a missing one is then damage.
                    config={"write_empty_chunks": True},
                )
            self._output = stack.pop_all()  # from here on, __exit__ commits or cleans up
        return self

    def write_view(self, i: int, block: np.ndarray) -> None:
        """Write view ``i``: an array of shape (L, H, W, 3), finite."""
        expected = (len(self._head.lights), *self._size, 3)
        if block.shape != expected:
            raise BtfquiltError(
                f"view {i}: expected shape {expected}, got {block.shape}",
                path=self.path,
                field="data",
            )
        if not np.all(np.isfinite(block)):
            raise BtfquiltError(f"view {i}: non-finite values", path=self.path, field="data")
        with np.errstate(over="ignore"):  # overflow is checked for, next
            stored = block.astype(self._dtype)
        if not np.all(np.isfinite(stored)):
            raise BtfquiltError(
                f"view {i}: values above {float(np.finfo(self._dtype).max):g} overflow "
                f"{self._dtype} (store as float32)",
                path=self.path,
                field="data",
            )
        with deferred_interrupt():
            self._array[i] = stored
        self._written[i] = True
        self._stats.add(stored)

    def __exit__(self, exc_type: Any, exc: Any, tb: Any) -> None:
        if exc_type is None and not self._written.all():
            missing = np.flatnonzero(~self._written)
            exc = BtfquiltError(f"views {missing.tolist()} were never written", path=self.path)
            self._output.__exit__(type(exc), exc, None)
            raise exc
        if exc_type is None:  # `info` reads these instead of every shard
            with deferred_interrupt():
                self._group.attrs.update({"stats": self._stats.result()})
        self._output.__exit__(exc_type, exc, tb)


def _short(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


def _table(attrs: Mapping[str, Any], key: str, path: Path | StoreURL) -> DirectionSet:
    t = attrs.get(key)
    if not isinstance(t, dict) or "theta_deg" not in t or "phi_deg" not in t:
        raise BtfquiltError(
            "expected a table {name, theta_deg: [...], phi_deg: [...]}", path=path, field=key
        )
    try:
        d = DirectionSet.from_degrees(str(t.get("name", key)), t["theta_deg"], t["phi_deg"])
    except (TypeError, ValueError) as e:
        raise BtfquiltError(f"not a numeric direction table ({e})", path=path, field=key) from None
    except BtfquiltError as e:
        raise BtfquiltError(str(e), path=path, field=key) from None
    return d


#: Zarr's codecs that a store's data may name; anything else is refused before Zarr reads it.
CODECS = frozenset({"bytes", "blosc", "zstd", "gzip", "crc32c", "transpose", "sharding_indexed"})
_ARRAY_KEYS = "data/zarr.json"


def _int_tuple(value: Any, positive: bool) -> tuple[int, ...] | None:
    if not isinstance(value, list) or len(value) != 5:
        return None
    if not all(isinstance(n, int) and not isinstance(n, bool) for n in value):
        return None
    if any(n < (1 if positive else 0) for n in value):
        return None
    return tuple(value)


def _codec_names(codecs: Any, where: Path | StoreURL, fld: str) -> list[tuple[str, Any]]:
    """(name, configuration) of each codec of a list of Zarr v3 codec entries, all known."""
    if not isinstance(codecs, list) or not codecs:
        raise BtfquiltError(
            f"expected a list of codecs, got {_short(codecs)}", path=where, field=fld
        )
    out = []
    for c in codecs:
        if isinstance(c, dict):
            name, config = c.get("name"), c.get("configuration", {})
        else:  # a name alone
            name, config = c, {}
        if not isinstance(name, str) or name not in CODECS:
            raise BtfquiltError(
                f"unknown codec {_short(name)}; expected one of {', '.join(sorted(CODECS))}",
                path=where,
                field=fld,
            )
        if not isinstance(config, dict):
            raise BtfquiltError(
                f"codec {name}: expected a configuration object", path=where, field=fld
            )
        out.append((name, config))
    return out


def _check_array(meta: Any, where: Path | StoreURL) -> bool:
    """Check the data array's metadata before Zarr reads it, without allocating anything;
    returns whether its chunks carry CRC-32C checksums."""
    if not isinstance(meta, dict):
        raise BtfquiltError("expected a JSON object", path=where)
    if meta.get("node_type") == "group":
        raise BtfquiltError("expected an array, found a group", path=where, field="node_type")
    if meta.get("zarr_format") != 3 or meta.get("node_type") != "array":
        raise BtfquiltError(
            "expected a Zarr v3 array (zarr_format 3, node_type 'array')", path=where
        )
    shape = _int_tuple(meta.get("shape"), positive=False)
    if shape is None or shape[4] != 3:
        raise BtfquiltError(
            f"expected 5 non-negative integers (view, light, row, col, 3), got "
            f"{_short(meta.get('shape'))}",
            path=where,
            field="shape",
        )
    if min(shape) == 0:
        raise BtfquiltError(f"empty array of shape {shape}", path=where, field="shape")
    if max(shape[:2]) > MAX_DIRECTIONS:
        raise BtfquiltError(
            f"{shape[0]} views, {shape[1]} lights; at most {MAX_DIRECTIONS} are read",
            path=where,
            field="shape",
        )
    if max(shape[2:4]) > MAX_EDGE:
        raise BtfquiltError(
            f"{shape[2]} x {shape[3]} texels; at most {MAX_EDGE} a side are read",
            path=where,
            field="shape",
        )
    dtype = meta.get("data_type")
    if not isinstance(dtype, str) or dtype not in DTYPES:
        raise BtfquiltError(
            f"expected float16 or float32, got {_short(dtype)}", path=where, field="data_type"
        )
    item = np.dtype(dtype).itemsize
    if int(np.prod(shape[1:], dtype=object)) * item > MAX_VIEW_BYTES:
        raise BtfquiltError(
            f"a view of {shape[1:]} is over {MAX_VIEW_BYTES} bytes", path=where, field="shape"
        )
    grid = meta.get("chunk_grid")
    chunks = (
        _int_tuple(grid.get("configuration", {}).get("chunk_shape"), positive=True)
        if isinstance(grid, dict)
        and grid.get("name") == "regular"
        and isinstance(grid.get("configuration"), dict)
        else None
    )
    if chunks is None:
        raise BtfquiltError(
            "expected a regular grid of 5 positive integers", path=where, field="chunk_grid"
        )
    if chunks[0] != 1 or any(c < n for c, n in zip(chunks[1:], shape[1:], strict=True)):
        raise BtfquiltError(
            f"expected one chunk (shard) per view, at least (1, *{shape[1:]}), got {chunks}",
            path=where,
            field="chunk_grid",
        )
    if int(np.prod(chunks, dtype=object)) * item > MAX_VIEW_BYTES:
        raise BtfquiltError(
            f"a chunk of {chunks} is over {MAX_VIEW_BYTES} bytes", path=where, field="chunk_grid"
        )
    keys = meta.get("chunk_key_encoding")
    if not (
        isinstance(keys, dict)
        and keys.get("name") == "default"
        and isinstance(keys.get("configuration", {}), dict)
        and keys.get("configuration", {}).get("separator", "/") == "/"
    ):
        raise BtfquiltError(
            "expected Zarr's default keys with '/'", path=where, field="chunk_key_encoding"
        )
    if meta.get("storage_transformers", []) != []:
        raise BtfquiltError(
            "storage transformers are not read", path=where, field="storage_transformers"
        )
    checksums = False
    for name, config in _codec_names(meta.get("codecs"), where, "codecs"):
        checksums |= name == "crc32c"
        if name == "sharding_indexed":
            inner = _int_tuple(config.get("chunk_shape"), positive=True)
            if inner is None or any(c % i for c, i in zip(chunks, inner, strict=True)):
                raise BtfquiltError(
                    f"expected an inner chunk shape of 5 positive integers dividing {chunks}, "
                    f"got {_short(config.get('chunk_shape'))}",
                    path=where,
                    field="codecs",
                )
            inner_codecs = _codec_names(config.get("codecs"), where, "codecs")
            checksums |= any(n == "crc32c" for n, _ in inner_codecs)
            _codec_names(config.get("index_codecs", [{"name": "bytes"}]), where, "index_codecs")
    return checksums


@dataclass(frozen=True)
class _Head:
    """A store's metadata, validated: what can be known of it without Zarr."""

    members: Members
    attrs: dict[str, Any]
    views: DirectionSet
    lights: DirectionSet
    meta: dict[str, Any]
    checksums: bool


def _read_head(path: Path | StoreURL) -> _Head:
    """Read and validate a store's group and array metadata (no Zarr, nothing allocated)."""
    members: Members | None
    if isinstance(path, StoreURL):  # objects: no folder to look at first
        members = RemoteMembers(path)
        group = read_json(members, "zarr.json")
        if group is None:
            raise BtfquiltError("no zarr.json there, expected a BTF store (.btf.zarr)", path=path)
    else:
        if not path.exists():
            raise BtfquiltError("no such file or folder", path=path)
        members = Members(path) if path.is_dir() else None
        group = None if members is None else read_json(members, "zarr.json")
        if members is None or group is None:
            what = kind_of(path) or ("a folder without zarr.json" if path.is_dir() else "a file")
            raise BtfquiltError(f"{what}, expected a BTF store (.btf.zarr)", path=path)
    where = path / "zarr.json"
    if not isinstance(group, dict) or group.get("zarr_format") != 3:
        raise BtfquiltError("not a Zarr v3 store (expected zarr_format 3)", path=where)
    if group.get("node_type") != "group":
        raise BtfquiltError("expected a group (node_type 'group')", path=where, field="node_type")
    attrs = group.get("attributes", {})
    if not isinstance(attrs, dict):
        raise BtfquiltError("expected an object", path=where, field="attributes")
    head = attrs.get("btfquilt")
    if not isinstance(head, dict) or head.get("format") != "btf":
        raise BtfquiltError(
            'not a btfquilt BTF store (expected {"format": "btf"})', path=path, field="btfquilt"
        )
    version = head.get("version")
    if not isinstance(version, int) or isinstance(version, bool) or version < 1:
        raise BtfquiltError(
            f"expected an integer format version, got {_short(version)}",
            path=path,
            field="btfquilt.version",
        )
    if version > FORMAT_VERSION:
        raise BtfquiltError(
            f"format version {version} is newer than this btfquilt reads ({FORMAT_VERSION}); "
            "upgrade btfquilt",
            path=path,
            field="btfquilt.version",
        )
    provenance = attrs.get("provenance", {})
    if not isinstance(provenance, dict):
        raise BtfquiltError("expected an object", path=path, field="provenance")
    views, lights = _table(attrs, "views", path), _table(attrs, "lights", path)
    meta = read_json(members, _ARRAY_KEYS)
    if meta is None:
        raise BtfquiltError("missing array", path=path, field="data")
    where = path / _ARRAY_KEYS
    checksums = _check_array(meta, where)
    shape = meta["shape"]
    for n, d, what in ((shape[0], views, "views"), (shape[1], lights, "lights")):
        if n != len(d):
            raise BtfquiltError(
                f"{n} {what} in the data but {len(d)} in the table", path=path, field=what
            )
    return _Head(members, attrs, views, lights, meta, checksums)


def open_btf(path: str | os.PathLike[str] | StoreURL) -> BTF:
    """Open a ``.btf.zarr`` store lazily, validating its layout and direction tables.

    The store's files are read as untrusted input (:mod:`btfquilt._store`): metadata bounded in
    size and nesting and checked before anything is allocated, only regular files read. Values
    are checked to be finite as they are read, and reads name a damaged or missing shard
    (missing is damage only in a store written with checksums; see :func:`has_checksums`).
    """
    import zarr

    from ._remote import remote_store
    from ._zarr_store import CheckedStore, StoreArray

    path = location(path)
    head = _read_head(path)
    # Stores written with checksums have every shard; older ones left out all-zero views.
    head.members.require_shards = head.checksums
    try:
        array = zarr.open_array(
            store=remote_store(head.members)
            if isinstance(head.members, RemoteMembers)
            else CheckedStore(head.members),
            path="data",
            mode="r",
            zarr_format=3,
        )
    except BtfquiltError:
        raise
    except Exception as e:  # whatever Zarr raises on metadata it cannot use
        raise BtfquiltError(
            f"not a readable Zarr array ({describe(e)})", path=path / _ARRAY_KEYS
        ) from None
    return BTF(
        StoreArray(array, head.members),
        head.views,
        head.lights,
        name=str(head.attrs.get("name", path.name)),
        color_space=str(head.attrs.get("color_space", "")),
        provenance=head.attrs.get("provenance", {}),
        path=path,
    )


def has_checksums(btf: BTF) -> bool:
    """Whether ``btf``'s store checksums its chunks (a CRC-32C codec, written since format
    version 1 stores carry one): damaged bytes then fail to read, and every view has its shard.
    False for an in-memory BTF and for stores written by older versions."""
    import zarr
    from zarr.core.metadata import ArrayV3Metadata

    data = btf.data
    meta = getattr(data, "metadata", None) if isinstance(data, zarr.Array) else None
    if not isinstance(meta, ArrayV3Metadata):
        return False
    codecs: list[Any] = []
    for c in meta.codecs:
        codecs.extend(c.codecs if isinstance(c, zarr.codecs.ShardingCodec) else [c])
    return any(isinstance(c, zarr.codecs.Crc32cCodec) for c in codecs)


def verify_btf(btf: BTF, *, progress: bool | None = None) -> dict[str, Any]:
    """Read every view's shard of an opened store whole: its checksums (when it has them) and
    its values (finite); the first damaged shard raises a :class:`BtfquiltError` naming it.

    Returns ``{"shards", "absent_shards", "checksums", "verdict"}``; absent shards (all-zero
    views) occur only in stores written by older versions, which have no checksums.
    """
    from ._progress import progress_bar
    from ._zarr_store import StoreArray

    data, members = btf.data, getattr(btf.data, "members", None)
    if not isinstance(data, StoreArray) or not isinstance(members, Members):
        raise BtfquiltError("only a store on disk can be verified", path=btf.path)
    checksums, read, absent = has_checksums(btf), 0, 0
    views = range(btf.shape[0])
    for v in progress_bar(views, total=len(views), desc="verify", unit="shard", enabled=progress):
        key = shard_key(v)
        if members.check(key) is None:  # allowed only without checksums
            absent += 1
            continue
        if not np.all(np.isfinite(data[v])):
            raise BtfquiltError(
                f"the shard of view {v} holds non-finite values (NaN or inf)",
                path=members.root / key,
                field="data",
            )
        read += 1
    if checksums:
        verdict = f"ok: {read} shards read whole, every CRC-32C checksum matched, values finite"
    else:
        zeros = f", {absent} absent (all-zero views)" if absent else ""
        verdict = (
            f"ok without checksums: {read} shards read whole{zeros}, values finite; written by "
            "an older btfquilt, so damaged bytes that still decode would go unnoticed"
        )
    return {"shards": read, "absent_shards": absent, "checksums": checksums, "verdict": verdict}


class _Stats:
    """The range and mean of a BTF's values, added a view's block at a time."""

    def __init__(self) -> None:
        self.lo, self.hi, self.total, self.count = np.inf, -np.inf, np.zeros(3), 0

    def add(self, block: NDArray[Any]) -> None:
        self.lo, self.hi = min(self.lo, float(block.min())), max(self.hi, float(block.max()))
        self.total += block.reshape(-1, 3).sum(axis=0, dtype=np.float64)
        self.count += block.size // 3

    def result(self) -> dict[str, Any]:
        mean = self.total / max(self.count, 1)
        return {"min": self.lo, "max": self.hi, "mean_rgb": [round(float(x), 6) for x in mean]}


def _recorded_stats(attrs: Mapping[str, Any], path: Path | StoreURL) -> dict[str, Any] | None:
    """The value statistics a store's writer recorded (None in stores of older versions)."""
    stats = attrs.get("stats")
    if stats is None:
        return None
    mean = stats.get("mean_rgb") if isinstance(stats, dict) else None
    numbers = [stats.get("min"), stats.get("max"), *mean] if isinstance(mean, list) else []
    if not (
        len(numbers) == 5
        and all(isinstance(x, int | float) and not isinstance(x, bool) for x in numbers)
        and np.all(np.isfinite(numbers))
        and numbers[0] <= min(numbers[2:]) <= max(numbers[2:]) <= numbers[1]
    ):
        raise BtfquiltError(
            "expected {min, max, mean_rgb: [r, g, b]}, finite, min <= mean <= max, got "
            f"{_short(stats)}",
            path=path,
            field="stats",
        )
    return {"min": stats["min"], "max": stats["max"], "mean_rgb": mean}


def _description(
    path: Path | StoreURL | None,
    shape: tuple[int, ...],
    views: DirectionSet,
    lights: DirectionSet,
    **fields: Any,
) -> dict[str, Any]:
    def directions(d: DirectionSet) -> dict[str, Any]:
        rings = sorted({round(float(t), 2) for t in np.degrees(d.theta)})
        return {"name": d.name, "count": len(d), "theta_rings_deg": rings}

    axes = ("views", "lights", "rows", "cols", "channels")
    return {
        "path": None if path is None else str(path),
        "name": fields["name"],
        "shape": dict(zip(axes, shape, strict=True)),
        "dtype": fields["dtype"],
        "chunks": fields["chunks"],
        "shards": fields["shards"],
        "color_space": fields["color_space"],
        "views": directions(views),
        "lights": directions(lights),
        "bytes_on_disk": None if path is None else store_bytes(path),
        "bytes_dense_8bit": int(np.prod(shape)),
        **fields["stats"],
        "provenance": fields["provenance"],
    }


def describe_btf(btf: BTF, *, progress: bool | None = None) -> dict[str, Any]:
    """What ``btfquilt info`` reports of a BTF: shape, layout, direction sets, size, and the
    range and mean of its values, read one view at a time.

    Returns ``{"path", "name", "shape", "dtype", "chunks", "shards", "color_space", "views",
    "lights", "bytes_on_disk", "bytes_dense_8bit", "min", "max", "mean_rgb", "provenance"}``;
    the path and bytes on disk are None (the chunks and shards empty) in memory.
    """
    from ._progress import progress_bar

    stats = _Stats()
    views = btf.iter_views()
    for _, block in progress_bar(
        views, total=btf.shape[0], desc="scan", unit="view", enabled=progress
    ):
        stats.add(block)
    return _description(
        btf.path,
        btf.shape,
        btf.views,
        btf.lights,
        name=btf.name,
        dtype=str(btf.data.dtype),
        chunks=list(getattr(btf.data, "chunks", None) or []),
        shards=list(getattr(btf.data, "shards", None) or []),
        color_space=btf.color_space,
        provenance=btf.provenance,
        stats=stats.result(),
    )


def describe_store(
    path: str | os.PathLike[str] | StoreURL, *, progress: bool | None = None
) -> dict[str, Any]:
    """:func:`describe_btf` of the store at ``path``, from its metadata alone where its writer
    recorded the values' statistics (since this version); stores of older versions are read,
    one view at a time. Reads no shard, so checks no checksum: ``btfquilt info --verify`` does."""
    path = location(path)
    head = _read_head(path)
    stats = _recorded_stats(head.attrs, path / "zarr.json")
    if stats is None:
        return describe_btf(open_btf(path), progress=progress)
    meta, attrs = head.meta, head.attrs
    shards = meta["chunk_grid"]["configuration"]["chunk_shape"]
    inner = [c for n, c in _codec_names(meta["codecs"], path, "codecs") if n == "sharding_indexed"]
    return _description(
        path,
        tuple(meta["shape"]),
        head.views,
        head.lights,
        name=str(attrs.get("name", path.name)),
        dtype=meta["data_type"],
        chunks=list(inner[0]["chunk_shape"] if inner else shards),
        shards=list(shards) if inner else [],
        color_space=str(attrs.get("color_space", "")),
        provenance=attrs.get("provenance", {}),
        stats=stats,
    )


def store_bytes(path: str | os.PathLike[str] | StoreURL) -> int:
    """Bytes on disk of a file or a folder store (stored under its URL, for a URL)."""
    p = location(path)
    if isinstance(p, StoreURL):
        return remote_bytes(p)
    if p.is_file():
        return p.stat().st_size
    return sum(f.stat().st_size for f in p.rglob("*") if f.is_file())
