"""Import a measured BTF into a ``.btf.zarr`` store, streaming one view at a time.

Peak memory is one decoded view (lights x rows x cols x 3 float32) plus what the reader keeps (a
UBO2014 file's factors of the cropped texels, a few images in flight), far below the decoded size
of the whole BTF. The store appears only when every view is written (see
:class:`~btfquilt.btf.BTFWriter`); a failed or interrupted import leaves nothing behind.
"""

from __future__ import annotations

import os
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np

from .._atomic import STORE
from .._progress import progress_bar
from .._remote import check_store_output, location
from ..btf import BTF, BTFWriter, open_btf
from ..directions import DirectionSet, direction_set
from ..errors import BtfquiltError
from ._lazy import crop as crop_btf
from ._resample import resample

__all__ = ["FLOAT16_MAX", "import_btf"]

#: The largest finite float16; larger values would be stored as inf.
FLOAT16_MAX = float(np.finfo(np.float16).max)


def _directions(d: str | DirectionSet) -> DirectionSet:
    return direction_set(d) if isinstance(d, str) else d


def import_btf(
    source: str | os.PathLike[str],
    output: str | os.PathLike[str],
    *,
    format: str | None = None,
    crop: str | tuple[int, int, int, int] | None = None,
    views: str | DirectionSet | None = None,
    lights: str | DirectionSet | None = None,
    dtype: str = "float16",
    force: bool = False,
    progress: bool | None = None,
) -> BTF:
    """Convert a measured BTF (any format of :data:`btfquilt.io.FORMATS`) to a Zarr store.

    Parameters
    ----------
    source : path-like
        The file or folder as downloaded.
    output : path-like
        ``NAME.btf.zarr``; must not exist unless ``force``.
    format : str, optional
        Skip detection.
    crop : str or tuple of 4 ints, optional
        ``"ROW0:ROW1,COL0:COL1"`` (half-open, row 0 at the top) or the tuple; only these texels
        are decoded.
    views, lights : str or DirectionSet, optional
        Resample to these directions (a name for :func:`~btfquilt.directions.direction_set`:
        ``ubo2003``, ``ubo2014``, ``uniform-N``), barycentric on the hemisphere; ``lights``
        defaults to ``views``.
    dtype : {"float16", "float32"}
        Storage type.
    force : bool
        Replace an existing output.
    progress : bool, optional
        Show a bar (default: when stderr is a terminal).

    Returns
    -------
    BTF
        The written store, opened lazily.

    Examples
    --------
    >>> import_btf("UBO_CORDUROY256.zip", "c.btf.zarr", crop="96:160,96:160")  # doctest: +SKIP
    """
    from . import open as open_source

    src, out = Path(source), location(output)  # the output may be a URL (s3://...)
    if isinstance(out, Path) and out.exists() and src.exists() and out.resolve() == src.resolve():
        raise BtfquiltError("the output would replace the source", path=out)
    check_store_output(out, force, STORE)  # fail before decoding anything
    btf = open_source(src, format)
    if crop is not None:
        btf = crop_btf(btf, crop)
    if views is not None or lights is not None:
        v = _directions(views) if views is not None else btf.views
        btf = resample(btf, v, _directions(lights) if lights is not None else v)
    provenance = {"tool": "btfquilt import", **btf.provenance}
    nv = btf.shape[0]
    with BTFWriter(
        out,
        btf.views,
        btf.lights,
        btf.size,
        name=btf.name,
        provenance=provenance,
        dtype=dtype,
        force=force,
    ) as w:
        desc = f"import {provenance.get('format', '')}".strip()
        # Decode the next view on a thread while this one is compressed and written.
        ahead = ThreadPoolExecutor(1, thread_name_prefix="btfquilt-import")
        try:
            upcoming = ahead.submit(btf.read, 0)
            for i in progress_bar(range(nv), total=nv, desc=desc, unit="view", enabled=progress):
                block = upcoming.result()
                if i + 1 < nv:
                    upcoming = ahead.submit(btf.read, i + 1)
                _write(w, i, block, dtype, src)
        finally:
            ahead.shutdown(wait=True, cancel_futures=True)
    return open_btf(out)


def _write(w: BTFWriter, i: int, block: np.ndarray, dtype: str, src: Path) -> None:
    if dtype == "float16":
        peak = max(float(block.max()), -float(block.min()))
        if peak > FLOAT16_MAX:
            raise BtfquiltError(
                f"view {i} holds {peak:g}, beyond float16's {FLOAT16_MAX:g}; use --dtype float32",
                path=src,
                field="--dtype",
            )
    w.write_view(i, block)
