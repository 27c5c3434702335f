"""The viewer's files: the page (``static/``), the shader library and a material's render package.

Both the server and the static export lay them out the same way, so the page's relative URLs
work in either::

    index.html          the page
    app/                its ES modules and style sheet
    shaders/            the GLSL files of btfquilt.render (unchanged)
    package/            the render package (btfquilt.viewer.package)
"""

from __future__ import annotations

import json
import os
import shutil
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..btf import BTF
from ..compress.model import CompressedBTF
from ..errors import BtfquiltError
from ..render import glsl
from ..render.material import REALTIME_COMPONENTS, RenderMaterial
from ..render.mesh import BUILTIN_MESHES, Mesh, builtin, get_mesh
from ..render.scene import check_map_sample, open_dense, recorded_dense
from ..synth.quilting_map import QuiltingMap
from .package import write_package

__all__ = ["SHADERS", "STATIC", "Inputs", "load_inputs", "write_package_of", "write_site"]

STATIC = Path(__file__).parent / "static"
SHADERS = Path(glsl.__file__).parent / "shaders"
#: The page's mesh files: the built-ins, then the user's mesh under this name.
CUSTOM_MESH = "custom"
_MODEL_KEYS = ("basis", "light_order", "transfer", "view_stage", "texel_stage", "quantization")


@dataclass
class Inputs:
    """What the page shows: the material, its Quilting Map, the meshes, the information."""

    model: Any  # CompressedBTF
    qmap: QuiltingMap | None
    qmap_source: str  # 'bundle', 'file' or 'identity'
    meshes: dict[str, Mesh]
    initial_mesh: str
    info: dict[str, Any] = field(default_factory=dict)
    dense: BTF | None = None  # the dense sample, where available


def _bundle_qmap(path: Path) -> QuiltingMap | None:
    """The bundle's own Quilting Map, where the bundle format has one."""
    from ..compress import bundle

    load = getattr(bundle, "load_quilting_map", None)
    if load is None:
        return None
    qm = load(path)
    return qm if isinstance(qm, QuiltingMap) else None


def _metrics(path: Path) -> dict[str, Any]:
    try:
        man = json.loads((path / "manifest.json").read_text())
        metrics = man.get("extra", {}).get("metrics", {})
    except (OSError, ValueError, AttributeError):
        return {}
    return metrics if isinstance(metrics, dict) else {}


def _number(x: Any) -> float | None:
    return float(x) if isinstance(x, int | float) and not isinstance(x, bool) else None


def load_inputs(
    bundle: str | os.PathLike[str],
    qmap: str | os.PathLike[str] | None = None,
    mesh: str | os.PathLike[str] | None = None,
    dense: str | os.PathLike[str] | None = None,
    *,
    any_sample: bool = False,
) -> Inputs:
    """Open the bundle, the Quilting Map, the meshes and the dense sample, validating them.

    The Quilting Map: ``qmap`` when given (made from this bundle's material, its
    ``sample_hash`` checked, unless ``any_sample``), else the bundle's own (when the bundle
    format holds one), else the identity map (the raw sample). ``mesh``: a built-in name or a
    mesh file, shown first (default 'plane'); the built-ins are always offered. The dense
    sample (for the page's toggle): ``dense`` when given, else the store the bundle records as
    its input (``provenance.input``) where it exists, matches and fits, else none.

    Raises
    ------
    BtfquiltError
        For a missing or invalid bundle, Quilting Map, mesh file or ``dense`` store.
    """
    from ..btf import store_bytes
    from ..compress import load_bundle

    path = Path(bundle)
    if not path.exists():
        raise BtfquiltError("no such material bundle", path=path)
    model = load_bundle(path)
    source = "identity"
    qm: QuiltingMap | None = None
    if qmap is not None:
        qm, source = QuiltingMap.load(qmap), "file"
        if not any_sample:
            check_map_sample(qm, model, path, qmap)
    else:
        qm = _bundle_qmap(path)
        if qm is not None:
            source = "bundle"
    if qm is not None and qm.sample_shape != tuple(model.size):
        raise BtfquiltError(
            f"the Quilting Map indexes a {qm.sample_shape[0]}x{qm.sample_shape[1]} sample, the "
            f"material is {model.size[0]}x{model.size[1]}",
            path=qmap if qmap is not None else path,
            field="quilting_map",
        )
    meshes = {name: builtin(name) for name in BUILTIN_MESHES}
    spec = "plane" if mesh is None else mesh
    if isinstance(spec, str) and spec in BUILTIN_MESHES:
        initial = spec
    else:
        meshes[CUSTOM_MESH] = get_mesh(spec)
        initial = CUSTOM_MESH
    sample, dense_info = _dense(model, dense)
    metrics = _metrics(path)
    h, w = model.size
    dense_bytes = _number(metrics.get("input_bytes_dense_8bit")) or float(
        len(model.views) * len(model.lights) * h * w * 3
    )
    on_disk = store_bytes(path)
    map_meta: dict[str, Any] = {}
    if qm is not None:
        map_meta = {k: qm.meta[k] for k in ("patch", "overlap", "tileable") if k in qm.meta}
    info = {
        "bundle": path.name,
        "views": len(model.views),
        "lights": len(model.lights),
        "view_set": model.views.name,
        "light_set": model.lights.name,
        "model": {k: v for k, v in model.config.as_dict().items() if k in _MODEL_KEYS},
        "bundle_bytes": on_disk,
        "ratio": round(dense_bytes / max(on_disk, 1), 2),
        "psnr": _number(metrics.get("psnr")),
        "psnr_heldout": _number(metrics.get("psnr_heldout")),
        "quilting_map": {
            "source": source,
            "size": list(qm.size) if qm is not None else [h, w],
            **map_meta,
        },
        "dense": dense_info,
    }
    return Inputs(model, qm, source, meshes, initial, info, sample)


def _dense(
    model: CompressedBTF, store: str | os.PathLike[str] | None
) -> tuple[BTF | None, dict[str, Any]]:
    """The dense sample and what the page says about it: ``source`` ('file' or 'bundle') and
    ``path`` (the store's name: an export does not tell where files were), or ``unavailable``
    (why there is none)."""
    if store is not None:
        return open_dense(store, model), {"source": "file", "path": Path(store).name}
    recorded = recorded_dense(model)
    if recorded is None:
        return None, {"unavailable": "no dense sample: give one with --dense STORE.btf.zarr"}
    try:
        return open_dense(recorded, model), {"source": "bundle", "path": recorded.name}
    except BtfquiltError as e:  # the bundle's own input is optional: the page says why not
        why = str(e).removeprefix(f"{e.path}: ")
        return None, {"unavailable": f"the bundle's input {recorded.name} cannot be shown: {why}"}


def write_package_of(out: Path, inputs: Inputs) -> dict[str, Any]:
    """Build the render materials (the map and the identity map) and write the package."""
    mat = RenderMaterial.build(inputs.model, inputs.qmap, components=REALTIME_COMPONENTS)
    # On the identity map already, there is no other raw sample to show.
    raw = (
        None
        if inputs.qmap is None
        else RenderMaterial.build(inputs.model, None, components=REALTIME_COMPONENTS)
    )
    dense = None if inputs.dense is None else RenderMaterial.dense(inputs.dense, inputs.qmap)
    return write_package(
        out,
        mat,
        inputs.meshes,
        raw=raw,
        dense=dense,
        initial_mesh=inputs.initial_mesh,
        info=inputs.info,
    )


def _copy_tree(src: Path, dst: Path) -> None:
    """Copy the plain files of ``src`` (no links, no hidden or cache files) into ``dst``."""
    dst.mkdir(exist_ok=True)
    for p in sorted(src.iterdir()):
        if p.name.startswith((".", "__")) or p.is_symlink():
            continue
        if p.is_dir():
            _copy_tree(p, dst / p.name)
        elif p.is_file():
            shutil.copyfile(p, dst / p.name)


def write_site(dest: Path, inputs: Inputs) -> dict[str, Any]:
    """Write the whole site (page, shaders, package) into the existing folder ``dest``."""
    shutil.copyfile(STATIC / "index.html", dest / "index.html")
    _copy_tree(STATIC / "app", dest / "app")
    _copy_tree(SHADERS, dest / "shaders")
    (dest / "package").mkdir()
    return write_package_of(dest / "package", inputs)
