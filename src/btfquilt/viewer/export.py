"""``btfquilt export --html``: the viewer as a static folder that any web server can host."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

from .._atomic import VIEWER, atomic_dir, check_output, check_outputs
from .site import load_inputs, write_site

__all__ = ["export_html"]


def export_html(
    out: str | os.PathLike[str],
    bundle: str | os.PathLike[str],
    *,
    qmap: str | os.PathLike[str] | None = None,
    mesh: str | os.PathLike[str] | None = None,
    force: bool = False,
    dense: str | os.PathLike[str] | None = None,
    any_sample: bool = False,
) -> dict[str, Any]:
    """Write the page, its modules, the shaders and the render package into the folder ``out``.

    Atomic: the folder appears complete or not at all; an existing one is replaced only with
    ``force``, and only when it is an export (index.html and package/material.json of the
    render package's format); never an input, inside one or holding one. See
    :func:`.site.load_inputs` for ``qmap``, ``mesh``, ``dense`` and ``any_sample``.

    Returns
    -------
    dict
        A summary: the folder, its files and bytes, the material and its Quilting Map.
    """
    check_outputs([bundle, qmap, mesh, dense], {"--html": out})
    out = check_output(out, force, VIEWER)
    inputs = load_inputs(bundle, qmap, mesh, dense, any_sample=any_sample)
    with atomic_dir(out, force, kind=VIEWER) as tmp:
        doc = write_site(tmp, inputs)
    files = [p for p in Path(out).rglob("*") if p.is_file()]
    return {
        "output": str(out),
        "index": str(Path(out) / "index.html"),
        "material": doc["info"]["name"],
        "quilting_map": doc["info"]["quilting_map"],
        "dense": doc["info"]["dense"],
        "meshes": [m["name"] for m in doc["meshes"]],
        "files": len(files),
        "bytes": sum(p.stat().st_size for p in files),
    }
