"""The material bundle: a compressed BTF on disk, ready for upload as GPU textures.

A bundle is a folder ``NAME.btfc`` holding ``manifest.json`` and one raw little-endian binary
file per array (no header, no compression), each laid out as the texture it becomes, so that
Python memory-maps it (``numpy.memmap``) and a browser ``fetch``-es it into a typed array and
hands it to ``texImage3D`` unchanged. The format is documented in ``docs/format-bundle.md``;
:data:`FORMAT_VERSION` is its version. Loading validates the manifest (format, version, fields,
shapes and dtypes against the model), every file's byte length and, unless ``verify=False``, its
SHA-256; a failure is a :class:`~btfquilt.errors.BtfquiltError` naming the file and field.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import math
import os
import stat
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any, BinaryIO

import numpy as np
from numpy.typing import NDArray

from .._atomic import BUNDLE, atomic_dir, atomic_file, deferred_interrupt, kind_of, open_regular
from ..directions import DirectionSet
from ..errors import BtfquiltError
from ..quilting_map import QuiltingMap, sample_hash
from .config import LUT_RESOLUTION, CompressionConfig
from .model import CompressedBTF

__all__ = [
    "FORMAT",
    "FORMAT_VERSION",
    "Bundle",
    "attach_quilting_map",
    "load_bundle",
    "load_quilting_map",
    "open_bundle",
    "save_bundle",
]

FORMAT = "btfquilt-material"
FORMAT_VERSION = 1
MAX_MANIFEST_BYTES = 16 * 2**20
DTYPES = {"float16": "<f2", "float32": "<f4", "uint8": "u1", "uint16": "<u2"}
SH_CONVENTION = (
    "real, orthonormal, index k = l*(l+1)+m, no Condon-Shortley phase "
    "(Y_1^-1 = +c*y, Y_1^0 = +c*z, Y_1^1 = +c*x); hsh: Gautron et al. 2004, same indexing"
)


def _pack(x: NDArray[Any], channels: int) -> NDArray[Any]:
    """(..., C) -> (..., ceil(C/4), 4) zero-padded, then the layer axis moved first for an
    image (H, W, C) -> (layers, H, W, 4)."""
    c = x.shape[-1]
    pad = -(-c // 4) * 4 - c
    if pad:
        x = np.concatenate([x, np.zeros((*x.shape[:-1], pad), x.dtype)], axis=-1)
    del channels
    return x


def _arrays(model: CompressedBTF) -> dict[str, NDArray[Any]]:
    h, w = model.size
    j, k = model.n_view_weights, model.basis.count
    c = model.coefficients.shape[-1]
    coef = _pack(np.asarray(model.coefficients), c).reshape(h, w, -1, 4).transpose(2, 0, 1, 3)
    out: dict[str, NDArray[Any]] = {
        "coefficients": np.ascontiguousarray(coef),
        "coefficient_offset": _pack(model.offset.astype("<f4"), c).reshape(-1, 4),
        "coefficient_scale": _pack(model.scale.astype("<f4"), c).reshape(-1, 4),
    }
    if model.view_factor is not None:
        out["view_factor"] = model.view_factor.astype("<f2")
    if model.components is not None and model.mean is not None:
        m = model.components.shape[0]
        out["mean"] = _pack(model.mean.reshape(j, k, 3), 3).astype("<f2")
        out["components"] = _pack(model.components.reshape(m, j, k, 3), 3).astype("<f2")
    idx, wt = model.views.enclosing_table(LUT_RESOLUTION)
    out["view_lut_index"] = _pack(idx.astype("<u2"), 3)
    out["view_lut_weight"] = _pack(wt.astype("<f2"), 3)
    return out


def _table(d: DirectionSet) -> dict[str, Any]:
    t, p = d.degrees()
    return {"name": d.name, "theta_deg": t, "phi_deg": p}


def manifest(model: CompressedBTF, arrays: dict[str, NDArray[Any]]) -> dict[str, Any]:
    """The manifest of ``model`` (without the per-file hashes)."""
    cfg = model.config
    j, k = model.n_view_weights, model.basis.count
    return {
        "format": FORMAT,
        "version": FORMAT_VERSION,
        "name": model.name,
        "color_space": "linear-srgb",
        "size": list(model.size),
        "views": _table(model.views),
        "lights": _table(model.lights),
        "model": {
            "basis": cfg.basis,
            "light_order": cfg.light_order,
            "light_coefficients": k,
            "sh_convention": SH_CONVENTION,
            "transfer": cfg.transfer,
            "view_stage": cfg.view_stage,
            "view_weights": j,
            "texel_stage": cfg.texel_stage,
            "texel_components": None if model.components is None else model.components.shape[0],
            "vector_size": model.vector_size,
            "stored_channels": int(model.coefficients.shape[-1]),
            "quantization": cfg.quantization,
            "shader_cost": model.shader_cost(),
        },
        "config": cfg.as_dict(),
        "provenance": model.provenance,
        "arrays": {
            name: {
                "file": f"{name}.bin",
                "dtype": str(a.dtype.name),
                "shape": list(a.shape),
                "byte_length": int(a.nbytes),
            }
            for name, a in arrays.items()
        },
    }


def save_bundle(
    model: CompressedBTF,
    path: str | os.PathLike[str],
    *,
    force: bool = False,
    extra: dict[str, Any] | None = None,
) -> Path:
    """Write ``model`` as a bundle folder, atomically (nothing appears unless all is written).

    ``extra`` (JSON-serializable, e.g. metrics) is stored under the manifest's ``extra`` key.
    """
    path = Path(path)
    arrays = _arrays(model)
    man = manifest(model, arrays)
    if extra is not None:
        man["extra"] = extra
    try:
        text = json.dumps(man, indent=1, allow_nan=False)
    except (TypeError, ValueError) as e:
        raise BtfquiltError(f"manifest is not JSON-serializable ({e})", path=path) from None
    with atomic_dir(path, force, kind=BUNDLE) as tmp:
        for name, a in arrays.items():
            data = np.ascontiguousarray(a).tobytes()
            (tmp / f"{name}.bin").write_bytes(data)
            man["arrays"][name]["sha256"] = hashlib.sha256(data).hexdigest()
        text = json.dumps(man, indent=1, allow_nan=False)
        (tmp / "manifest.json").write_text(text)
    return path


def _need(d: Any, key: str, typ: Any, path: Path, where: str = "") -> Any:
    field = f"{where}{key}"
    if not isinstance(d, dict) or key not in d:
        raise BtfquiltError("missing", path=path, field=field)
    v = d[key]
    if not isinstance(v, typ) or (isinstance(v, bool) and typ is not bool):
        raise BtfquiltError(f"expected {typ}, got {type(v).__name__}", path=path, field=field)
    return v


def _directions(man: dict[str, Any], key: str, path: Path) -> DirectionSet:
    t = _need(man, key, dict, path)
    try:
        return DirectionSet.from_degrees(str(t.get("name", key)), t["theta_deg"], t["phi_deg"])
    except (KeyError, TypeError, ValueError) as e:
        raise BtfquiltError(f"bad direction table ({e})", path=path, field=key) from None
    except BtfquiltError as e:
        raise BtfquiltError(str(e), path=path, field=key) from None


def _read_array(path: Path, name: str, spec: Any, verify: bool) -> NDArray[Any]:
    where = f"arrays.{name}"
    file = _need(spec, "file", str, path, where + ".")
    if Path(file).name != file or file in ("", ".", "..") or not file.endswith(".bin"):
        raise BtfquiltError(f"expected a plain file name NAME.bin, got {file!r}", path=path,
                            field=where + ".file")  # fmt: skip
    dtype = _need(spec, "dtype", str, path, where + ".")
    if dtype not in DTYPES:
        raise BtfquiltError(f"expected one of {sorted(DTYPES)}, got {dtype!r}", path=path,
                            field=where + ".dtype")  # fmt: skip
    shape = _need(spec, "shape", list, path, where + ".")
    if not shape or not all(isinstance(s, int) and not isinstance(s, bool) and s > 0
                            for s in shape):  # fmt: skip
        raise BtfquiltError(f"expected positive integers, got {shape}", path=path,
                            field=where + ".shape")  # fmt: skip
    f = path / file
    nbytes = math.prod(shape) * np.dtype(DTYPES[dtype]).itemsize
    declared = spec.get("byte_length")
    if declared != nbytes or isinstance(declared, bool):
        raise BtfquiltError(
            f"expected {nbytes} (shape {shape} of {dtype}), got {declared!r}"[:200],
            path=path / "manifest.json",
            field=where + ".byte_length",
        )
    size = _member_size(f, where)
    if size != nbytes:
        raise BtfquiltError(
            f"expected {nbytes} bytes for shape {shape} of {dtype}, the file has {size} "
            "(truncated or corrupted)",
            path=f,
            field=where,
        )
    if verify:
        h = hashlib.sha256()
        with _open_member(f, where) as fh:
            for chunk in iter(lambda: fh.read(1 << 22), b""):
                h.update(chunk)
                if fh.tell() > nbytes:  # grew since it was checked
                    raise BtfquiltError("the file changed while it was read", path=f, field=where)
        if h.hexdigest() != spec.get("sha256"):
            raise BtfquiltError("SHA-256 mismatch: the file is corrupted", path=f, field=where)
    return np.memmap(f, dtype=DTYPES[dtype], mode="r", shape=tuple(shape))


def _member_size(f: Path, where: str | None = None) -> int:
    """The size of the bundle member ``f``, refused unless it is a regular file inside the
    bundle (a symbolic link, a FIFO, a device or a folder is never opened)."""
    try:
        st = f.lstat()
    except FileNotFoundError:
        raise BtfquiltError("missing file", path=f, field=where) from None
    except OSError as e:
        raise BtfquiltError(f"cannot read ({e.strerror or e})", path=f, field=where) from None
    if stat.S_ISLNK(st.st_mode):
        raise BtfquiltError("a symbolic link; a bundle's files are refused as links", path=f,
                            field=where)  # fmt: skip
    if not stat.S_ISREG(st.st_mode):
        what = "a folder" if stat.S_ISDIR(st.st_mode) else "not a regular file"
        raise BtfquiltError(f"{what}; expected a file", path=f, field=where)
    return st.st_size


@contextlib.contextmanager
def _open_member(f: Path, where: str | None = None) -> Iterator[BinaryIO]:
    """The bundle member ``f`` opened for reading, after :func:`_member_size`'s checks; opened
    without following a link or blocking on a FIFO, and checked again once open."""
    _member_size(f, where)
    with open_regular(
        f,
        follow_links=False,
        refused=lambda mode: BtfquiltError(
            "not a regular file; expected a file", path=f, field=where
        ),  # replaced since it was checked
        unreadable=lambda e: BtfquiltError(f"cannot read ({e.strerror or e})", path=f, field=where),
    ) as fh:
        yield fh


def _manifest_of(path: Path) -> dict[str, Any]:
    """The bundle's manifest, checked to be one (its version is checked by the caller)."""
    mpath = path / "manifest.json"
    if not path.is_dir() or not os.path.lexists(mpath):
        if not os.path.lexists(path):
            raise BtfquiltError("no such file or folder", path=path)
        what = kind_of(path) or ("a folder without manifest.json" if path.is_dir() else "a file")
        raise BtfquiltError(f"{what}, expected a material bundle (.btfc)", path=path)
    if _member_size(mpath) > MAX_MANIFEST_BYTES:
        raise BtfquiltError("manifest larger than 16 MiB", path=mpath)
    with _open_member(mpath) as fh:
        data = fh.read(MAX_MANIFEST_BYTES + 1)
    if len(data) > MAX_MANIFEST_BYTES:
        raise BtfquiltError("manifest larger than 16 MiB", path=mpath)
    try:
        man = json.loads(data.decode("utf-8"))
    except (ValueError, UnicodeDecodeError) as e:
        raise BtfquiltError(f"not valid JSON ({e})", path=mpath) from None
    except RecursionError:
        raise BtfquiltError("not valid JSON (nested too deep)", path=mpath) from None
    if not isinstance(man, dict) or man.get("format") != FORMAT:
        raise BtfquiltError(f"expected format {FORMAT!r}", path=mpath, field="format")
    return man


@dataclass(frozen=True, eq=False)
class Bundle:
    """A bundle read once: its material (arrays memory-mapped) and its manifest, from which its
    Quilting Map and ``extra`` are read on request."""

    path: Path
    model: CompressedBTF
    manifest: dict[str, Any]
    verify: bool = True

    @property
    def extra(self) -> dict[str, Any]:
        """The manifest's ``extra`` (``metrics``: the compression report); {} when it has none."""
        extra = self.manifest.get("extra")
        return extra if isinstance(extra, dict) else {}

    def quilting_map(self) -> QuiltingMap | None:
        """The bundle's Quilting Map, validated as :func:`load_quilting_map` does; None when it
        has none."""
        return _quilting_map_of(self.path, self.manifest, self.model, self.verify)

    @property
    def holds_quilting_map(self) -> bool:
        """Whether the bundle holds a Quilting Map (or its file), which storing another one
        would replace."""
        return _holds_quilting_map(self.path, self.manifest)


def open_bundle(path: str | os.PathLike[str], *, verify: bool = True) -> Bundle:
    """Open a bundle, memory-mapping its arrays, after validating it (see the module docstring).

    Parameters
    ----------
    path : path-like
        The ``.btfc`` folder.
    verify : bool
        Check every file's SHA-256 (reads them once); sizes and shapes are always checked.
    """
    path = Path(path)
    man = _manifest_of(path)
    return Bundle(path, _model_of(path, man, verify), man, verify)


def load_bundle(path: str | os.PathLike[str], *, verify: bool = True) -> CompressedBTF:
    """The material of the bundle ``path``: :func:`open_bundle`'s model."""
    return open_bundle(path, verify=verify).model


def _model_of(path: Path, man: dict[str, Any], verify: bool) -> CompressedBTF:
    """The material of the bundle ``path`` whose manifest is ``man``, validated."""
    mpath = path / "manifest.json"
    version = man.get("version")
    if not isinstance(version, int) or isinstance(version, bool) or version < 1:
        raise BtfquiltError(f"expected an integer version, got {version!r}", path=mpath,
                            field="version")  # fmt: skip
    if version > FORMAT_VERSION:
        raise BtfquiltError(
            f"format version {version} is newer than this btfquilt reads ({FORMAT_VERSION}); "
            "upgrade btfquilt",
            path=mpath,
            field="version",
        )
    views = _directions(man, "views", mpath)
    lights = _directions(man, "lights", mpath)
    size = _need(man, "size", list, mpath)
    if len(size) != 2 or not all(isinstance(s, int) and s > 0 for s in size):
        raise BtfquiltError(f"expected [rows, cols], got {size}", path=mpath, field="size")
    cfg_d = _need(man, "config", dict, mpath)
    try:
        config = CompressionConfig(**cfg_d)
    except TypeError as e:
        raise BtfquiltError(f"unknown or missing settings ({e})", path=mpath,
                            field="config") from None  # fmt: skip
    except BtfquiltError as e:
        raise BtfquiltError(str(e), path=mpath, field=f"config.{e.field}") from None
    specs = _need(man, "arrays", dict, mpath)
    arrays = {n: _read_array(path, n, s, verify) for n, s in specs.items()}
    h, w = size
    k = config.light_basis.count
    v = len(views)

    def need(name: str, shape: tuple[int, ...]) -> NDArray[Any]:
        if name not in arrays:
            raise BtfquiltError("missing array", path=mpath, field=f"arrays.{name}")
        a = arrays[name]
        if a.shape != shape:
            raise BtfquiltError(f"expected shape {list(shape)}, got {list(a.shape)}", path=mpath,
                                field=f"arrays.{name}.shape")  # fmt: skip
        return a

    view_factor = None
    j = v
    if config.view_stage == "pca":
        vf = arrays.get("view_factor")
        if vf is None or vf.ndim != 2 or vf.shape[0] != v:
            raise BtfquiltError(f"expected shape [{v}, J]", path=mpath,
                                field="arrays.view_factor")  # fmt: skip
        j = vf.shape[1]
        view_factor = np.asarray(vf, dtype=np.float32)
    d = j * k * 3
    mean = components = None
    if config.texel_stage == "pca":
        comp = arrays.get("components")
        if comp is None or comp.ndim != 4:
            raise BtfquiltError("expected shape [M, J, K, 4]", path=mpath,
                                field="arrays.components")  # fmt: skip
        m = comp.shape[0]
        need("components", (m, j, k, 4))
        components = np.asarray(comp[..., :3], dtype=np.float32).reshape(m, d)
        mean = np.asarray(need("mean", (j, k, 4))[..., :3], dtype=np.float32).reshape(d)
        c = m
    else:
        c = d
    layers = -(-c // 4)
    coef = need("coefficients", (layers, h, w, 4))
    qdt = "uint8" if config.quantization == "uint8" else "float16"
    if coef.dtype != np.dtype(DTYPES[qdt]):
        raise BtfquiltError(f"expected {qdt} for quantization {config.quantization}",
                            path=mpath, field="arrays.coefficients.dtype")  # fmt: skip
    offset = np.asarray(need("coefficient_offset", (layers, 4)), np.float32).reshape(-1)[:c]
    scale = np.asarray(need("coefficient_scale", (layers, 4)), np.float32).reshape(-1)[:c]
    for name, a in (
        ("coefficient_offset", offset),
        ("coefficient_scale", scale),
        ("view_factor", view_factor),
        ("mean", mean),
        ("components", components),
    ):
        if a is not None and not np.all(np.isfinite(a)):
            raise BtfquiltError("non-finite values", path=mpath, field=f"arrays.{name}")
    need("view_lut_index", (LUT_RESOLUTION, LUT_RESOLUTION, 4))
    need("view_lut_weight", (LUT_RESOLUTION, LUT_RESOLUTION, 4))
    # (layers, H, W, 4) texture layout -> (H, W, C) texel-major: one copy out of the memory map.
    coefficients = coef.transpose(1, 2, 0, 3).reshape(h, w, layers * 4)[..., :c]
    prov = man.get("provenance", {})
    return CompressedBTF(
        name=str(man.get("name", path.name)),
        views=views,
        lights=lights,
        size=(h, w),
        config=config,
        coefficients=coefficients,
        offset=offset,
        scale=scale,
        view_factor=view_factor,
        mean=mean,
        components=components,
        provenance=prov if isinstance(prov, dict) else {},
    )


# -- the Quilting Map in the bundle -------------------------------------------------------------
#
# A synthesized texture for the renderer: ``quilting_map.bin``, (H_out, W_out, 2) uint16, the
# sample (row, col) of each output texel (uploaded as a TEXTURE_2D, RG16UI), described by the
# manifest's ``quilting_map`` entry (docs/format-bundle.md).

QUILTING_MAP = "quilting_map"
QUILTING_MAP_META = ("patch", "overlap", "p", "seed", "tileable", "rule")


def _holds_quilting_map(path: Path, man: dict[str, Any]) -> bool:
    return QUILTING_MAP in man or os.path.lexists(path / f"{QUILTING_MAP}.bin")


def _bundle_sample_hash(
    path: Path, man: dict[str, Any], model: CompressedBTF | None
) -> tuple[str, tuple[int, int]]:
    """The sample hash a Quilting Map of this bundle's material carries, and its size."""
    model = _model_of(path, man, verify=False) if model is None else model
    return sample_hash(np.asarray(model.coefficients)), model.size


def attach_quilting_map(
    bundle_path: str | os.PathLike[str],
    qmap: QuiltingMap,
    force: bool = False,
    *,
    model: CompressedBTF | None = None,
) -> Path:
    """Store ``qmap`` in the bundle as ``quilting_map.bin`` and the manifest's ``quilting_map``.

    The map must have been made from this bundle's material (same sample size and
    ``sample_hash``; ``model``, the loaded bundle, saves reading it again). An existing map is
    replaced only with ``force``. Each file is written under a temporary name and renamed into
    place, the array first and the manifest last, so a reader sees the old map or the new one
    (or, for an instant while one replaces the other, a hash mismatch that load reports), never
    a partly written file.
    """
    path = Path(bundle_path)
    man = _manifest_of(path)
    file = path / f"{QUILTING_MAP}.bin"
    if not force and _holds_quilting_map(path, man):
        raise BtfquiltError(
            "already holds a Quilting Map (use --force to replace it)", path=path,
            field=QUILTING_MAP,
        )  # fmt: skip
    expected, size = _bundle_sample_hash(path, man, model)
    if tuple(qmap.sample_shape) != tuple(size):
        raise BtfquiltError(
            f"the map indexes a {list(qmap.sample_shape)} sample, the bundle's is {list(size)}",
            path=path, field="quilting_map.sample_size",
        )  # fmt: skip
    if qmap.meta.get("sample_hash") != expected:
        raise BtfquiltError(
            f"the map was made from sample {qmap.meta.get('sample_hash')!r}, the bundle's "
            f"material is {expected!r}",
            path=path, field="quilting_map.sample_hash",
        )  # fmt: skip
    a = np.ascontiguousarray(qmap.indices, dtype="<u2")
    data = a.tobytes()
    h, w = qmap.size
    entry: dict[str, Any] = {
        "file": file.name,
        "dtype": "uint16",
        "shape": [h, w, 2],
        "byte_length": len(data),
        "sha256": hashlib.sha256(data).hexdigest(),
        "size": [h, w],
        "sample_size": [int(s) for s in qmap.sample_shape],
        **{k: qmap.meta.get(k) for k in QUILTING_MAP_META},
        "sample_hash": expected,
    }
    man[QUILTING_MAP] = entry
    try:
        text = json.dumps(man, indent=1, allow_nan=False)
    except (TypeError, ValueError) as e:
        raise BtfquiltError(f"manifest is not JSON-serializable ({e})", path=path) from None
    with deferred_interrupt():  # Ctrl-C, SIGTERM: both or neither, the manifest names the map
        with atomic_file(file, force=True) as tmp:
            tmp.write_bytes(data)
        with atomic_file(path / "manifest.json", force=True) as tmp:
            tmp.write_text(text)
    return file


def load_quilting_map(
    bundle_path: str | os.PathLike[str],
    *,
    verify: bool = True,
    model: CompressedBTF | None = None,
) -> QuiltingMap | None:
    """The bundle's Quilting Map, or None when it has none.

    Validated: the manifest entry's fields, the file's byte length and (unless ``verify=False``)
    SHA-256, indices inside the sample, and the ``sample_hash`` against the bundle's material
    (``model``, the loaded bundle, saves reading it again). The map's ``patch_ids`` are not
    stored: they come back as zeros.
    """
    path = Path(bundle_path)
    return _quilting_map_of(path, _manifest_of(path), model, verify)


def _quilting_map_of(
    path: Path, man: dict[str, Any], model: CompressedBTF | None, verify: bool
) -> QuiltingMap | None:
    """The Quilting Map of the bundle ``path`` whose manifest is ``man`` (see
    :func:`load_quilting_map`)."""
    spec = man.get(QUILTING_MAP)
    if spec is None:
        return None
    mpath = path / "manifest.json"
    if not isinstance(spec, dict):
        raise BtfquiltError("expected an object", path=mpath, field=QUILTING_MAP)
    if spec.get("file") != f"{QUILTING_MAP}.bin" or spec.get("dtype") != "uint16":
        raise BtfquiltError(
            f'expected file "{QUILTING_MAP}.bin" of uint16', path=mpath, field=QUILTING_MAP
        )
    shape = _need(spec, "shape", list, mpath, f"{QUILTING_MAP}.")
    if len(shape) != 3 or shape[2] != 2:
        raise BtfquiltError(f"expected [H, W, 2], got {shape}", path=mpath,
                            field=f"{QUILTING_MAP}.shape")  # fmt: skip
    sample_size = _need(spec, "sample_size", list, mpath, f"{QUILTING_MAP}.")
    if len(sample_size) != 2 or not all(isinstance(s, int) and s > 0 for s in sample_size):
        raise BtfquiltError(f"expected [rows, cols], got {sample_size}", path=mpath,
                            field=f"{QUILTING_MAP}.sample_size")  # fmt: skip
    stored_hash = _need(spec, "sample_hash", str, mpath, f"{QUILTING_MAP}.")
    a = np.array(_read_array(path, QUILTING_MAP, spec, verify))
    expected, size = _bundle_sample_hash(path, man, model)
    if list(sample_size) != list(size):
        raise BtfquiltError(f"expected the bundle's size {list(size)}, got {sample_size}",
                            path=mpath, field=f"{QUILTING_MAP}.sample_size")  # fmt: skip
    if stored_hash != expected:
        raise BtfquiltError(
            f"the map was made from sample {stored_hash!r}, the bundle's material is "
            f"{expected!r}",
            path=mpath, field=f"{QUILTING_MAP}.sample_hash",
        )  # fmt: skip
    meta = {k: spec.get(k) for k in QUILTING_MAP_META}
    meta.update(sample_shape=list(size), sample_hash=stored_hash, source=str(path))
    try:
        return QuiltingMap(a, np.zeros(a.shape[:2], np.uint32), meta)
    except BtfquiltError as e:
        raise BtfquiltError(str(e), path=path / f"{QUILTING_MAP}.bin", field=QUILTING_MAP) from None
