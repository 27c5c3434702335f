"""``btfquilt export``: the viewer as a static folder that any web server can host (``--html``),
or as one HTML file that opens from disk (``--single-file``)."""

from __future__ import annotations

import os
import shlex
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from .._atomic import VIEWER, atomic_dir, atomic_file, check_name, check_output, check_outputs
from ..btf import store_bytes
from ..render.environment import BUILTIN_ENVIRONMENTS
from .single_file import PAGE, single_file_page
from .site import load_inputs, write_site

__all__ = ["export_html", "export_single_file", "human_bytes"]

#: The port the printed serve command uses.
SERVE_PORT = 8000


def human_bytes(n: int) -> str:
    """``n`` bytes in binary units: 612 B, 830.2 KiB, 5.7 MiB, 1.2 GiB."""
    size = float(n)
    for unit in ("B", "KiB", "MiB", "GiB"):
        if size < 1024 or unit == "GiB":
            return f"{int(size)} B" if unit == "B" else f"{size:.1f} {unit}"
        size /= 1024
    raise AssertionError("unreachable")


def _env_file(env_options: Mapping[str, Any] | None) -> str | None:
    """The map file among the environment options (an input no output may replace)."""
    env = (env_options or {}).get("env")
    return None if env is None or env in (*BUILTIN_ENVIRONMENTS, "none") else str(env)


def export_html(
    out: str | os.PathLike[str],
    bundle: str | os.PathLike[str],
    *,
    qmap: str | os.PathLike[str] | None = None,
    mesh: str | os.PathLike[str] | None = None,
    force: bool = False,
    dense: str | os.PathLike[str] | bool = False,
    any_sample: bool = False,
    env_options: Mapping[str, Any] | None = None,
) -> dict[str, Any]:
    """Write the page, its modules, the shaders and the render package into the folder ``out``.

    The dense sample is left out unless ``dense``: True for the store the bundle records as
    its input, or a store. Atomic: the folder appears complete or not at all; an existing one
    is replaced only with ``force``, and only when it is an export (index.html and
    package/material.json of the render package's format); never an input, inside one or
    holding one. See :func:`.site.load_inputs` for ``qmap``, ``mesh``, ``any_sample`` and
    ``env_options`` (its ``env``, ``env_rotation``, ``env_intensity``, ``background``).

    Returns
    -------
    dict
        A summary: the folder, its size, how to serve it, the material, its Quilting Map and
        dense sample, the meshes, the files and bytes.
    """
    dense_store = dense if not isinstance(dense, bool) else None
    env = _env_file(env_options)
    check_outputs([bundle, qmap, mesh, dense_store, env], {"--html": out})
    out = check_output(out, force, VIEWER)
    inputs = load_inputs(bundle, qmap, mesh, dense, any_sample=any_sample, **(env_options or {}))
    with atomic_dir(out, force, kind=VIEWER) as tmp:
        doc = write_site(tmp, inputs)
    files = [p for p in Path(out).rglob("*") if p.is_file()]
    size = sum(p.stat().st_size for p in files)
    return {
        "output": str(out),
        "index": str(Path(out) / "index.html"),
        "size": human_bytes(size),
        "serve": f"python3 -m http.server -d {shlex.quote(str(out))} {SERVE_PORT}, then open "
        f"http://localhost:{SERVE_PORT}/ (a page opened from disk cannot load its files)",
        "material": doc["info"]["name"],
        "quilting_map": doc["info"]["quilting_map"],
        "dense": doc["info"]["dense"],
        "meshes": [m["name"] for m in doc["meshes"]],
        "environment": inputs.environment,
        "files": len(files),
        "bytes": size,
    }


def export_single_file(
    out: str | os.PathLike[str],
    bundle: str | os.PathLike[str],
    *,
    qmap: str | os.PathLike[str] | None = None,
    mesh: str | os.PathLike[str] | None = None,
    force: bool = False,
    any_sample: bool = False,
    env_options: Mapping[str, Any] | None = None,
) -> dict[str, Any]:
    """Write the viewer as one self-contained HTML file ``out`` that opens from disk
    (:mod:`.single_file`): the page with the ``mesh`` (default the plane) and no dense sample.

    Atomic; an existing file is replaced only with ``force``, and only when it is such a page;
    never an input. See :func:`.site.load_inputs` for ``qmap``, ``mesh``, ``any_sample`` and
    ``env_options``.

    Returns
    -------
    dict
        A summary: the file, its size and bytes beside the bundle's, the material, its
        Quilting Map, the mesh.
    """
    check_outputs([bundle, qmap, mesh, _env_file(env_options)], {"--single-file": out})
    out = check_name(check_output(out, force, PAGE), "html", "--single-file")
    inputs = load_inputs(bundle, qmap, mesh, False, any_sample=any_sample, **(env_options or {}))
    page, summary = single_file_page(inputs)
    with atomic_file(out, force, kind=PAGE) as tmp:
        tmp.write_bytes(page)
    bundle_bytes = store_bytes(bundle)
    return {
        "output": str(out),
        "size": human_bytes(len(page)),
        "open": f"{Path(out).resolve().as_uri()} (from disk, or from any web server)",
        "material": inputs.model.name,
        "quilting_map": inputs.info["quilting_map"],
        "mesh": inputs.initial_mesh,
        "environment": inputs.environment,
        "bytes": len(page),
        "bundle_bytes": bundle_bytes,
        "bytes_per_bundle_byte": round(len(page) / max(bundle_bytes, 1), 3),
        "derived_textures": len(summary["derived"]),
    }
