"""A generic image set: images of any names with a direction table, from any other rig.

The table is CSV (a header row, then one row per image) or JSON (a list of objects, or an object
with such a list under ``"images"``), with the fields

    file, theta_l, phi_l, theta_v, phi_v

``file`` is the image's path relative to the table (or inside the zip); the angles are in degrees,
theta from the surface normal in [0, 90], phi from the image's +x (columns) towards +y (up the
rows). Every view must have every light. Views and lights keep the order in which the table first
names them. Images may be JPEG, PNG, BMP (sRGB, decoded to linear), OpenEXR (R, G, B linear, or
X, Y, Z converted) or Radiance HDR.

A table is found as the argument itself (``table.csv``), or in a folder or zip as its one
top-level ``.csv`` / ``.json`` file (``directions.csv`` or ``directions.json`` when there are
several).
"""

from __future__ import annotations

import csv
import io
import json
import math
import os
from pathlib import Path, PurePosixPath
from typing import Any

from ..btf import BTF
from ..errors import BtfquiltError
from ._container import Container, Folder, open_container
from ._imageset import (
    ImageSetArray,
    Key,
    check_product,
    direction_key,
    direction_set_of,
    source_name,
)

__all__ = ["FIELDS", "TABLE_SUFFIXES", "find_table", "open_table", "read_table"]

FIELDS = ("file", "theta_l", "phi_l", "theta_v", "phi_v")
TABLE_SUFFIXES = (".csv", ".json")
_MAX_TABLE_BYTES = 64 << 20

Row = tuple[str, float, float, float, float]


def find_table(names: list[str]) -> str | None:
    """The direction table among a container's member names, or None."""
    top = [n for n in names if "/" not in n and n.lower().endswith(TABLE_SUFFIXES)]
    if len(top) <= 1:
        return top[0] if top else None
    preferred = [n for n in top if n.lower() in ("directions.csv", "directions.json")]
    if len(preferred) == 1:
        return preferred[0]
    raise BtfquiltError(
        f"several tables {top}; keep one, or name it directions.csv or directions.json"
    )


def _number(value: Any, where: str, line: int, field: str) -> float:
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise BtfquiltError(
            f"row {line}: expected a number in degrees, got {value!r}", path=where, field=field
        ) from None
    if not math.isfinite(x):
        raise BtfquiltError(f"row {line}: {x} is not finite", path=where, field=field)
    if field.startswith("theta") and not 0.0 <= x <= 90.0:
        raise BtfquiltError(
            f"row {line}: theta {x:g} outside [0, 90] degrees", path=where, field=field
        )
    return x


def _records(text: str, where: str, is_json: bool) -> list[tuple[int, dict[str, Any]]]:
    if is_json:
        try:
            doc = json.loads(text)
        except json.JSONDecodeError as e:
            raise BtfquiltError(f"not valid JSON ({e})", path=where) from None
        except RecursionError:
            raise BtfquiltError("JSON nested too deep", path=where) from None
        items = doc.get("images") if isinstance(doc, dict) else doc
        if not isinstance(items, list) or not all(isinstance(r, dict) for r in items):
            raise BtfquiltError(
                "expected a list of objects {file, theta_l, phi_l, theta_v, phi_v}, or an "
                "object with such a list under 'images'",
                path=where,
            )
        return [(i + 1, r) for i, r in enumerate(items)]
    try:
        reader = csv.DictReader(io.StringIO(text, newline=""), skipinitialspace=True)
        header = [h.strip().lower() for h in (reader.fieldnames or [])]
        reader.fieldnames = header
        rows = [(reader.line_num, row) for row in reader]
    except csv.Error as e:
        raise BtfquiltError(f"not valid CSV ({e})", path=where) from None
    missing = [f for f in FIELDS if f not in header]
    if missing:
        raise BtfquiltError(
            f"missing column(s) {missing}; the header must name {', '.join(FIELDS)}",
            path=where,
            field=missing[0],
        )
    return rows


def read_table(data: bytes, where: str, is_json: bool) -> list[Row]:
    """Parse a direction table: (file, theta_l, phi_l, theta_v, phi_v) per image, in order.

    Parameters
    ----------
    data : bytes
        The table file (UTF-8).
    where : str
        The table, for messages.
    is_json : bool
        JSON rather than CSV.
    """
    if len(data) > _MAX_TABLE_BYTES:
        raise BtfquiltError(f"tables over {_MAX_TABLE_BYTES} bytes are refused", path=where)
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError as e:
        raise BtfquiltError(f"not UTF-8 text ({e})", path=where) from None
    out: list[Row] = []
    for line, rec in _records(text, where, is_json):
        for f in FIELDS:
            if rec.get(f) in (None, ""):
                raise BtfquiltError(f"row {line}: missing value", path=where, field=f)
        name = rec["file"]
        if not isinstance(name, str):
            raise BtfquiltError(f"row {line}: expected a file name", path=where, field="file")
        tl, pl, tv, pv = (_number(rec[f], where, line, f) for f in FIELDS[1:])
        out.append((name.strip(), tl, pl, tv, pv))
    if not out:
        raise BtfquiltError("the table lists no images", path=where)
    return out


def _locate(path: Path) -> tuple[Container, str, str]:
    """(container of the images, table member name, table for messages)."""
    if path.is_file() and path.suffix.lower() in TABLE_SUFFIXES:
        return Folder(path.parent), path.name, str(path)
    container = open_container(path)
    try:
        name = find_table(container.names())
    except BtfquiltError as e:
        raise BtfquiltError(str(e), path=path) from None
    if name is None:
        raise BtfquiltError(
            f"no direction table (a top-level .csv or .json file naming {', '.join(FIELDS)})",
            path=path,
        )
    return container, name, container.where(name)


def open_table(path: str | os.PathLike[str]) -> BTF:
    """Open an image set described by a direction table as a lazily decoded BTF.

    Parameters
    ----------
    path : path-like
        The table (``.csv`` / ``.json``), or a folder or zip holding it and the images.

    Returns
    -------
    BTF
        Data of shape (V, L, H, W, 3), linear RGB; views and lights in the table's order.

    Examples
    --------
    >>> btf = open_table("rig/directions.csv")  # doctest: +SKIP
    """
    path = Path(path)
    container, table, where = _locate(path)
    rows = read_table(container.read(table), where, table.lower().endswith(".json"))
    found: dict[tuple[Key, Key], str] = {}
    files: dict[str, int] = {}
    views: dict[Key, None] = {}
    lights: dict[Key, None] = {}
    base = PurePosixPath(table).parent
    for line, (name, tl, pl, tv, pv) in enumerate(rows, start=1):
        member = (base / name).as_posix() if str(base) != "." else name
        if member in files:
            raise BtfquiltError(
                f"{name!r} is listed twice (rows {files[member]} and {line})", path=where
            )
        files[member] = line
        v, n = direction_key(tv, pv), direction_key(tl, pl)
        if (v, n) in found:
            raise BtfquiltError(
                f"rows {files[found[(v, n)]]} and {line} are both view {tv:g}/{pv:g}, "
                f"light {tl:g}/{pl:g} (theta/phi in degrees)",
                path=where,
            )
        found[(v, n)] = member
        views.setdefault(v)
        lights.setdefault(n)
    view_keys, light_keys = list(views), list(lights)
    check_product(found, view_keys, light_keys, Path(where))
    for member in files:
        if not container.has(member):
            raise BtfquiltError(
                f"row {files[member]}: no image {member!r} in {container.path}",
                path=where,
                field="file",
            )
    members = [[found[(v, n)] for n in light_keys] for v in view_keys]
    return BTF(
        ImageSetArray(container, members),
        direction_set_of(view_keys, Path(where), "views"),
        direction_set_of(light_keys, Path(where), "lights"),
        name=source_name(path.parent if path.suffix.lower() in TABLE_SUFFIXES else path),
        provenance={"format": "table", "source": str(path), "table": where, "images": len(rows)},
        path=path,
    )
