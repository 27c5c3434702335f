"""Readers of measured BTFs, lazily decoded, and their import into the dense Zarr store.

Formats (see ``docs/formats-import.md``):

========  ===================================================================================
ubo2003   UBO2003 / ATRIUM image sets (Bonn): a zip or folder of ``tl015 pl060 tv030 pv120.jpg``
utia      UTIA image sets (Prague): ``tv030_pv120/tl015_pl060_tv030_pv120.png`` or ``.exr``
ubo2014   UBO2014 ``.btf`` files (Bonn): a truncated SVD per colour channel (``!DFMF08FC``)
table     any image set with a direction table (CSV or JSON: file, theta_l, phi_l, ...)
btfquilt  a ``.btf.zarr`` store written by btfquilt (so that it can be cropped or resampled)
========  ===================================================================================

:func:`open` detects the format and returns a :class:`~btfquilt.btf.BTF` whose data decodes only
what is indexed; :func:`import_btf` streams it, view by view, into a ``.btf.zarr`` store.

Examples
--------
>>> from btfquilt import io
>>> btf = io.open("UBO_CORDUROY256.zip")  # doctest: +SKIP
>>> top = btf.read(0, 0)  # one image, (256, 256, 3) linear RGB  # doctest: +SKIP
>>> io.import_btf("UBO_CORDUROY256.zip", "corduroy.btf.zarr", crop="0:64,0:64")  # doctest: +SKIP
"""

from __future__ import annotations

import builtins
import os
from collections.abc import Callable
from pathlib import Path

from .._atomic import kind_of
from ..btf import BTF, open_btf
from ..errors import BtfquiltError
from ._container import Container, open_container
from ._imageset import ANGLES, VIEW_FOLDER
from ._lazy import LazyArray, crop, parse_crop
from ._resample import resample
from .bonn import open_ubo2003
from .convert import import_btf
from .table import find_table, open_table
from .ubo2014 import OTHER_SIGNATURES, SIGNATURE, open_ubo2014
from .utia import open_utia

__all__ = [
    "FORMATS",
    "LazyArray",
    "crop",
    "detect",
    "import_btf",
    "open",
    "open_table",
    "open_ubo2003",
    "open_ubo2014",
    "open_utia",
    "parse_crop",
    "resample",
]

#: Format name -> reader.
FORMATS: dict[str, Callable[[Path], BTF]] = {
    "ubo2003": open_ubo2003,
    "utia": open_utia,
    "ubo2014": open_ubo2014,
    "table": open_table,
    "btfquilt": open_btf,
}


#: What import reads, as a message says it.
_EXPECTED = (
    "a measured BTF: a UBO2014 .btf file (signature !DFMF08FC), a zip or folder of angle-named "
    "images, a direction table (.csv, .json) or a BTF store (.btf.zarr)"
)
#: Kinds of :func:`~btfquilt._atomic.kind_of` that import may read.
_MEASURED_KINDS = ("a BTF store (.btf.zarr)", "a UBO2014 BTF file (.btf)", "a zip archive")


def _detect_images(container: Container) -> str:
    names = container.names()
    if find_table(names) is not None:
        return "table"
    angled = [n for n in names if ANGLES.search(n.rsplit("/", 1)[-1])]
    if not angled:
        raise BtfquiltError(
            "no angle-named images ('tl015 pl060 tv030 pv120.jpg', UBO2003 / ATRIUM; "
            "'tv030_pv120/tl015_pl060_tv030_pv120.png', UTIA) and no direction table "
            "(a top-level .csv or .json)",
            path=container.path,
        )
    utia = any(n.lower().endswith(".exr") for n in angled) or any(
        VIEW_FOLDER.match(part) for n in angled for part in n.split("/")[:-1]
    )
    return "utia" if utia else "ubo2003"


def detect(path: str | os.PathLike[str]) -> str:
    """The format of ``path``: a key of :data:`FORMATS`.

    A file starting with ``!DFMF`` (or another Bonn signature) is ``ubo2014``; a ``.csv`` or
    ``.json`` file is a direction ``table``; a folder holding ``zarr.json`` is a ``btfquilt``
    store; in a zip or a folder, a top-level table makes it ``table``, EXR images or per-view
    folders ``tv030_pv120`` make it ``utia``, other angle-named images ``ubo2003``.
    """
    path = Path(path)
    if not path.exists():
        raise BtfquiltError("no such file or folder", path=path)
    what = kind_of(path)
    if what is not None and what not in _MEASURED_KINDS:
        raise BtfquiltError(f"{what}, expected {_EXPECTED}", path=path)
    if path.is_dir():
        if (path / "zarr.json").is_file():
            return "btfquilt"
        return _detect_images(open_container(path))
    try:
        with builtins.open(path, "rb") as f:
            head = f.read(16)
    except OSError as e:
        raise BtfquiltError(f"cannot read ({e.strerror or e})", path=path) from None
    if head.startswith(SIGNATURE) or any(head.startswith(k) for k in OTHER_SIGNATURES):
        return "ubo2014"
    if path.suffix.lower() in (".csv", ".json"):
        return "table"
    if head.startswith(b"PK"):
        return _detect_images(open_container(path))
    raise BtfquiltError(
        f"unrecognised file (starts {head[:10]!r}), expected {_EXPECTED}", path=path
    )


def open(path: str | os.PathLike[str], format: str | None = None) -> BTF:
    """Open a measured BTF lazily, in any of :data:`FORMATS`.

    Parameters
    ----------
    path : path-like
        A file or folder as downloaded (zip, folder, ``.btf``, a table).
    format : str, optional
        One of :data:`FORMATS`; detected by :func:`detect` when not given.

    Returns
    -------
    BTF
        Its ``data`` decodes on indexing only what is asked (an image, a view, a rectangle of
        texels); :meth:`~btfquilt.btf.BTF.read` returns float32 linear RGB, row 0 at the top.
    """
    path = Path(path)
    fmt = detect(path) if format in (None, "auto") else format
    if fmt not in FORMATS:
        raise BtfquiltError(
            f"unknown format {fmt!r}; expected one of {', '.join(FORMATS)} or auto",
            field="--format",
        )
    if not path.exists():
        raise BtfquiltError("no such file or folder", path=path)
    return FORMATS[fmt](path)
