"""The viewer's files: the page (``static/``), the shader library and a material's render package.

Both the server and the static export lay them out the same way, so the page's relative URLs
work in either::

    index.html          the page
    app/                its ES modules and style sheet
    shaders/            the GLSL files of btfquilt.render (unchanged)
    package/            the render package (btfquilt.viewer.package)
"""

from __future__ import annotations

import math
import os
import shutil
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..btf import BTF, store_bytes
from ..compress.bundle import open_bundle
from ..compress.config import RATIO_DEFINITION, compression_ratio, payload_bytes
from ..compress.model import CompressedBTF
from ..errors import BtfquiltError
from ..quilting_map import QuiltingMap
from ..render import glsl
from ..render.environment import (
    BUILTIN_ENVIRONMENTS,
    Environment,
    builtin_environment,
    load_environment,
)
from ..render.material import REALTIME_COMPONENTS, VIEW_FACES_RES, RenderMaterial, dense_layout
from ..render.mesh import BUILTIN_MESHES, Mesh, builtin, get_mesh
from ..render.scene import check_map_sample, open_dense, recorded_dense, warn_identity_map
from .package import write_package

__all__ = [
    "SHADERS",
    "STATIC",
    "Inputs",
    "dense_upload_bytes",
    "load_inputs",
    "render_materials",
    "write_package_of",
    "write_site",
]

STATIC = Path(__file__).parent / "static"
SHADERS = Path(glsl.__file__).parent / "shaders"
#: The page's mesh files: the built-ins, then the user's mesh under this name.
CUSTOM_MESH = "custom"
#: The page's first environment state without --env: the studio, as it is.
DEFAULT_ENVIRONMENT = {"env": "studio", "rotation": 0.0, "intensity": 1.0, "background": False}
_MODEL_KEYS = ("basis", "light_order", "transfer", "view_stage", "texel_stage", "quantization")


@dataclass
class Inputs:
    """What the page shows: the material, its Quilting Map, the meshes, the information."""

    model: CompressedBTF
    qmap: QuiltingMap | None
    qmap_source: str  # 'bundle', 'file' or 'identity'
    meshes: dict[str, Mesh]
    initial_mesh: str
    info: dict[str, Any] = field(default_factory=dict)
    dense: BTF | None = None  # the dense sample, where available
    env_file: Environment | None = None  # --env FILE, offered after the built-ins
    environment: dict[str, Any] = field(default_factory=lambda: dict(DEFAULT_ENVIRONMENT))

    def environments(self) -> tuple[dict[str, Environment], dict[str, str]]:
        """The maps the page offers (the built-ins, made here, then the file) and their
        labels."""
        maps = {name: builtin_environment(name) for name in BUILTIN_ENVIRONMENTS}
        labels = {}
        if self.env_file is not None:
            maps[self.env_file.name] = self.env_file
            labels[self.env_file.name] = f"{self.env_file.name} (file)"
        return maps, labels


def _metrics(extra: dict[str, Any]) -> dict[str, Any]:
    """The compression report the bundle carries (``extra.metrics``), {} when it has none."""
    metrics = extra.get("metrics")
    return metrics if isinstance(metrics, dict) else {}


def _number(x: Any) -> float | None:
    return float(x) if isinstance(x, int | float) and not isinstance(x, bool) else None


def load_inputs(
    bundle: str | os.PathLike[str],
    qmap: str | os.PathLike[str] | None = None,
    mesh: str | os.PathLike[str] | None = None,
    dense: str | os.PathLike[str] | bool | None = None,
    *,
    any_sample: bool = False,
    env: str | os.PathLike[str] | None = None,
    env_rotation: float = 0.0,
    env_intensity: float = 1.0,
    background: bool = False,
) -> Inputs:
    """Open the bundle, the Quilting Map, the meshes and the dense sample, validating them.

    The Quilting Map: ``qmap`` when given (made from this bundle's material, its
    ``sample_hash`` checked, unless ``any_sample``), else the bundle's own, else the identity
    map (the raw sample, with a warning). ``mesh``: a built-in name or a mesh file, shown
    first (default 'plane'); the built-ins are always offered. ``env``: the environment the
    page lights by first, a built-in name, ``"none"`` or an .hdr / .exr map (read here, offered
    after the built-ins; default the studio), with ``env_rotation`` (degrees),
    ``env_intensity`` and ``background`` (the map behind the object). The dense sample (for the
    page's
    toggle): ``dense`` when it names a store; None: the store the bundle records as its input
    (``provenance.input``) where it exists, matches and fits, else none; True: that store, an
    error where there is none; False: none.

    Raises
    ------
    BtfquiltError
        For a missing or invalid bundle, Quilting Map, mesh file or ``dense`` store.
    """
    path = Path(bundle)
    if not path.exists():
        raise BtfquiltError("no such material bundle", path=path)
    opened = open_bundle(path)
    model = opened.model
    source = "identity"
    qm: QuiltingMap | None = None
    if qmap is not None:
        qm, source = QuiltingMap.load(qmap), "file"
        if not any_sample:
            check_map_sample(qm, model, path, qmap)
    else:
        qm = opened.quilting_map()
        if qm is not None:
            source = "bundle"
        else:
            warn_identity_map(path, model.size)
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
    sample, dense_info = _dense(model, dense, path)
    env_file, environment = _environment(env, env_rotation, env_intensity, background)
    metrics = _metrics(opened.extra)
    h, w = model.size
    shape = (len(model.views), len(model.lights), h, w, 3)
    payload = payload_bytes(model.config, shape)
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
        "payload_bytes": payload,
        "ratio": compression_ratio(shape, payload),
        "ratio_definition": RATIO_DEFINITION,
        "psnr": _number(metrics.get("psnr")),
        "psnr_heldout": _number(metrics.get("psnr_heldout")),
        "quilting_map": {
            "source": source,
            "size": list(qm.size) if qm is not None else [h, w],
            **map_meta,
        },
        "dense": dense_info,
    }
    return Inputs(model, qm, source, meshes, initial, info, sample, env_file, environment)


def _environment(
    env: str | os.PathLike[str] | None, rotation: float, intensity: float, background: bool
) -> tuple[Environment | None, dict[str, Any]]:
    """The map file of ``env`` (None for a built-in or none) and the page's first
    environment state."""
    if not (math.isfinite(rotation) and abs(rotation) <= 1e6):
        raise BtfquiltError(f"expected degrees, got {rotation!r}", field="--env-rotation")
    if not (math.isfinite(intensity) and 0 < intensity <= 1e12):
        raise BtfquiltError(f"expected > 0 and <= 1e12, got {intensity!r}", field="--env-intensity")
    name = "studio" if env is None else str(env)
    env_file = None
    if name == "none":
        if background:
            raise BtfquiltError(
                "has no effect without an environment (--env)", field="--background"
            )
    elif name not in BUILTIN_ENVIRONMENTS:
        if Path(name).suffix.lower() not in (".hdr", ".exr", ".pic") and not Path(name).exists():
            builtin_environment(name)  # the unknown name's error, with the nearest one
        env_file = load_environment(name)
        name = env_file.name
    state = {"env": name, "rotation": float(rotation), "intensity": float(intensity),
             "background": bool(background)}  # fmt: skip
    return env_file, state


def _dense(
    model: CompressedBTF, store: str | os.PathLike[str] | bool | None, bundle: Path
) -> tuple[BTF | None, dict[str, Any]]:
    """The dense sample and what the page says about it: ``source`` ('file' or 'bundle') and
    ``path`` (the store's name: an export does not tell where files were), or ``unavailable``
    (why there is none). ``store``: as :func:`load_inputs` takes ``dense``."""
    if store is False:
        return None, {"unavailable": "left out of this export (export --html --dense has it)"}
    if store is not None and store is not True:
        return open_dense(store, model), {"source": "file", "path": Path(store).name}
    recorded = recorded_dense(model)
    if recorded is None:
        if store is True:
            raise BtfquiltError(
                "the bundle records no input store that still exists (provenance.input); "
                "give --dense STORE.btf.zarr",
                path=bundle,
                field="dense",
            )
        return None, {"unavailable": "no dense sample: give one with --dense STORE.btf.zarr"}
    if store is True:
        return open_dense(recorded, model), {"source": "bundle", "path": recorded.name}
    try:
        return open_dense(recorded, model), {"source": "bundle", "path": recorded.name}
    except BtfquiltError as e:  # the bundle's own input is optional: the page says why not
        why = str(e).removeprefix(f"{e.path}: ")
        return None, {"unavailable": f"the bundle's input {recorded.name} cannot be shown: {why}"}


def render_materials(inputs: Inputs) -> tuple[RenderMaterial, RenderMaterial | None]:
    """The render materials of the map and of the identity map (None on the identity map
    already: there is no other raw sample to show)."""
    mat = RenderMaterial.build(inputs.model, inputs.qmap, components=REALTIME_COMPONENTS)
    raw = (
        None
        if inputs.qmap is None
        else RenderMaterial.build(inputs.model, None, components=REALTIME_COMPONENTS)
    )
    return mat, raw


def dense_upload_bytes(sample: BTF, material: RenderMaterial) -> int:
    """The bytes that ``RenderMaterial.dense(sample, qmap)`` uploads, from its layout alone
    (without reading the sample): the atlas of half floats, the light directions' faces, and
    the view faces and Quilting Map it shares with ``material`` (the same model's views)."""
    cols, rows, layers = dense_layout(sample.shape, path=sample.path)
    _v, _l, h, w, _c = sample.shape
    shared = sum(material.textures[k].nbytes for k in ("u_view_faces", "u_qmap"))
    return layers * rows * h * cols * w * 3 * 2 + VIEW_FACES_RES**2 * 4 * 2 + shared


def write_package_of(out: Path, inputs: Inputs, *, defer_dense: bool = False) -> dict[str, Any]:
    """Build the render materials (the map and the identity map) and write the package; the
    dense sample's form too, unless ``defer_dense``: then it is only announced, for
    :func:`.package.write_dense` to write when the page asks for it."""
    mat, raw = render_materials(inputs)
    dense, dense_info = None, None
    if inputs.dense is not None and defer_dense:
        dense_info = {"gpu_bytes_total": dense_upload_bytes(inputs.dense, mat)}
    elif inputs.dense is not None:
        dense = RenderMaterial.dense(inputs.dense, inputs.qmap)
    maps, labels = inputs.environments()
    return write_package(
        out,
        mat,
        inputs.meshes,
        raw=raw,
        dense=dense,
        dense_info=dense_info,
        initial_mesh=inputs.initial_mesh,
        info=inputs.info,
        environments=maps,
        environment_labels=labels,
        initial_environment=inputs.environment,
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
