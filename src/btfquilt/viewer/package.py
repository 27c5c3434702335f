"""The render package: what the browser uploads, exactly the arrays the headless renderer uploads.

A folder (format ``btfquilt-render-package``, version :data:`PACKAGE_VERSION`, see
``docs/viewer.md``)::

    material.json              defines, uniforms, textures, the raw-sample variant, info, meshes
    u_NAME.bin                 one raw little-endian file per texture: levels[0] of
                               RenderMaterial.textures[u_NAME] (C order, no header)
    raw-u_NAME.bin             the textures that differ under the identity map (raw sample)
    dense.json                 the dense sample's form (its own program), where packaged:
    dense-u_NAME.bin           its textures,
    dense-raw-u_NAME.bin       and those that differ under the identity map
    meshes/NAME.json           a mesh: counts, the vertex layout, bounds, its two files
    meshes/NAME.vertices.bin   Mesh.interleaved(): float32, position | normal | tangent | uv
    meshes/NAME.indices.bin    uint32 triangle indices
    env-NAME.bin               an environment map the page lights by: (64, 128, 3) float16 RGB,
                               linear radiance (ENV_PIXELS), area-averaged
    env-light-functions.bin    the texel-PCA form's G_v (float32): what the page's environment
                               table contracts the environment's coefficients with

A texture that several forms or variants share is written once. Only level 0 of a texture is
written: the renderer uploads ``levels[0]`` and lets GL build the mip chain
(``generateMipmap``) for ``trilinear`` ones, and so does the page.

The environment table (``btfquilt.render.environment.EnvironmentTable``) is built on the page
from what ``material.json``'s ``environment`` gives (so any map works in a static export): the
grid, the basis, the maps and, for the texel-PCA form, ``G_v``, which the page cannot compute
cheaply (a regression over the sample's texels for a bundle fitted in the sRGB domain).

The dense form is a file of its own so that it can be written after the rest
(:func:`write_dense`): ``material.json`` announces it (``variants.dense``: the file and what it
uploads) and the page fetches it on first use; ``btfquilt view`` builds it only then.
"""

from __future__ import annotations

import hashlib
import json
import re
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..errors import BtfquiltError
from ..render.environment import (
    ENV_GRID,
    ENV_PIXELS,
    Environment,
    _pca_light_functions,
    env_defines,
    grid_angles,
)
from ..render.glsl import WEBGL2, shader_names
from ..render.material import MAX_LIGHTS, RenderMaterial, Texture
from ..render.mesh import VERTEX_ATTRIBUTES, Mesh

__all__ = [
    "DENSE_FILE",
    "ENV_MAP_DTYPE",
    "PACKAGE_FORMAT",
    "PACKAGE_VERSION",
    "TEXTURE_FORMATS",
    "env_map",
    "mesh_json",
    "texture_bytes",
    "write_dense",
    "write_mesh",
    "write_package",
]

PACKAGE_FORMAT = "btfquilt-render-package"
PACKAGE_VERSION = 3
#: The environment maps' files: half floats, as the page uploads them (clipped to the largest).
ENV_MAP_DTYPE = "<f2"
_ENV_MAX = 65000.0
#: The dense form's description, beside material.json.
DENSE_FILE = "dense.json"
#: Per texture format: the little-endian dtype of its file and its channels.
TEXTURE_FORMATS = {"rgba8": ("u1", 4), "rgba16f": ("<f2", 4), "rgb16f": ("<f2", 3),
                   "rg16ui": ("<u2", 2), "rgba16ui": ("<u2", 4)}  # fmt: skip
_SIZES = (3, 3, 4, 2)  # floats of each vertex attribute, in VERTEX_ATTRIBUTES order
_NAME = re.compile(r"^[a-z0-9][a-z0-9_-]{0,63}$")


def texture_bytes(t: Texture) -> bytes:
    """The file of ``t``: ``levels[0]`` as raw little-endian bytes, C order."""
    if t.format not in TEXTURE_FORMATS:
        raise BtfquiltError(f"unknown texture format {t.format!r}", field="format")
    dtype, channels = TEXTURE_FORMATS[t.format]
    a = np.asarray(t.levels[0])
    if a.ndim != (4 if t.array else 3) or a.shape[-1] != channels:
        raise BtfquiltError(
            f"shape {a.shape} does not fit a{'n array' if t.array else ''} {t.format} texture",
            field="texture",
        )
    if np.dtype(dtype).kind != a.dtype.kind or np.dtype(dtype).itemsize != a.dtype.itemsize:
        raise BtfquiltError(f"dtype {a.dtype} does not fit {t.format}", field="texture")
    return np.ascontiguousarray(a, dtype=dtype).tobytes()


def _texture_spec(t: Texture, file: str, data: bytes) -> dict[str, Any]:
    return {
        "file": file,
        "format": t.format,
        "array": t.array,
        "shape": [int(s) for s in t.levels[0].shape],
        "filter": t.filter,
        "wrap": t.wrap,
        "byte_length": len(data),
    }


def _uniform(a: NDArray[np.float32]) -> dict[str, Any]:
    a = np.asarray(a, dtype=np.float32)
    return {"shape": list(a.shape), "data": [float(x) for x in a.reshape(-1)]}


def mesh_json(name: str, mesh: Mesh) -> dict[str, Any]:
    """The description of ``mesh`` (file names relative to the JSON's folder)."""
    lo, hi = mesh.bounds()
    offset, attrs = 0, {}
    for attr, size in zip(VERTEX_ATTRIBUTES, _SIZES, strict=True):
        attrs[attr] = {"size": size, "offset": offset}
        offset += 4 * size
    return {
        "name": name,
        "label": mesh.name,
        "vertex_count": mesh.n_vertices,
        "index_count": 3 * mesh.n_triangles,
        "stride": offset,
        "attributes": attrs,
        "vertices": f"{name}.vertices.bin",
        "indices": f"{name}.indices.bin",
        "bounds": [[float(x) for x in lo], [float(x) for x in hi]],
    }


def write_mesh(folder: Path, name: str, mesh: Mesh) -> dict[str, Any]:
    """Write ``NAME.json``, ``NAME.vertices.bin`` and ``NAME.indices.bin`` into ``folder``."""
    if not _NAME.match(name):
        raise BtfquiltError(f"expected a lower-case file name, got {name!r}", field="mesh")
    spec = mesh_json(name, mesh)
    (folder / spec["vertices"]).write_bytes(mesh.interleaved().astype("<f4").tobytes())
    (folder / spec["indices"]).write_bytes(
        np.ascontiguousarray(mesh.indices, dtype="<u4").tobytes()
    )
    (folder / f"{name}.json").write_text(json.dumps(spec, indent=1))
    return spec


def _same(a: Texture, b: Texture) -> bool:
    return (a.format, a.array, a.filter, a.wrap) == (b.format, b.array, b.filter, b.wrap) and (
        a.levels[0].shape == b.levels[0].shape and np.array_equal(a.levels[0], b.levels[0])
    )


def _texture_key(fmt: str, array: bool, shape: Any, filt: str, wrap: str, data: bytes) -> Any:
    return (
        fmt,
        bool(array),
        tuple(int(x) for x in shape),
        filt,
        wrap,
        hashlib.sha256(data).digest(),
    )


class _Files:
    """The texture files of a package: one per distinct texture, shared by the forms and
    variants that hold the same one (also with the files a package already holds)."""

    def __init__(self, out: Path) -> None:
        self.out = out
        self.written: dict[Any, dict[str, Any]] = {}

    @classmethod
    def of_package(cls, out: Path, doc: Mapping[str, Any]) -> _Files:
        """The files of the package ``doc`` (its material.json) in ``out``, to share."""
        files = cls(out)
        raw = doc["variants"].get("raw", {})
        for spec in [*doc["textures"].values(), *raw.get("textures", {}).values()]:
            data = (out / spec["file"]).read_bytes()
            key = _texture_key(spec["format"], spec["array"], spec["shape"], spec["filter"],
                               spec["wrap"], data)  # fmt: skip
            files.written.setdefault(key, spec)
        return files

    def spec(self, name: str, t: Texture, prefix: str = "") -> dict[str, Any]:
        data = texture_bytes(t)
        key = _texture_key(t.format, t.array, t.levels[0].shape, t.filter, t.wrap, data)
        if key in self.written:
            return self.written[key]
        file = f"{prefix}{name}.bin"
        (self.out / file).write_bytes(data)
        spec = _texture_spec(t, file, data)
        self.written[key] = spec
        return spec

    def variant(self, prefix: str, mat: RenderMaterial, base: RenderMaterial) -> dict[str, Any]:
        """The textures and uniforms of ``mat`` that differ from ``base``'s."""
        return {
            "textures": {
                name: self.spec(name, t, prefix)
                for name, t in mat.textures.items()
                if not _same(t, base.textures[name])
            },
            "uniforms": {
                k: _uniform(v)
                for k, v in mat.uniforms.items()
                if not np.array_equal(v, base.uniforms[k])
            },
        }


def env_map(env: Environment) -> NDArray[np.float16]:
    """The map the package holds for ``env``: its :data:`ENV_PIXELS` downsampling in half
    floats (rows, cols, 3)."""
    return np.minimum(env.downsampled(ENV_PIXELS), _ENV_MAX).astype(ENV_MAP_DTYPE)


def _write_environment(
    out: Path,
    material: RenderMaterial,
    maps: Mapping[str, Environment],
    labels: Mapping[str, str],
    initial: Mapping[str, Any],
) -> dict[str, Any]:
    """The environment's files and its entry of material.json (docs/viewer.md)."""
    model = material.model
    assert model is not None
    entries = []
    for i, (name, env) in enumerate(maps.items()):
        file = f"env-{name}.bin" if _NAME.match(name) else f"env-file-{i}.bin"
        a = env_map(env)
        (out / file).write_bytes(a.tobytes())
        entries.append({"name": name, "label": labels.get(name, name), "file": file,
                        "shape": list(a.shape)})  # fmt: skip
    functions = None
    if material.pca:
        g = _pca_light_functions(material).astype("<f4")
        (out / "env-light-functions.bin").write_bytes(g.tobytes())
        functions = {"file": "env-light-functions.bin", "shape": list(g.shape)}
    d = material.defines
    return {
        "grid": list(ENV_GRID),
        "theta": [float(x) for x in grid_angles(ENV_GRID)[0]],  # the table's normals
        "pixels": list(ENV_PIXELS),
        "basis": {
            "order": model.basis.order,
            "count": model.basis.count,
            "hsh": model.basis.kind == "hsh",
        },
        "form": "texel-pca" if material.pca else "per-view",
        "layers": d["TEXEL_LAYERS"] if material.pca else d["VIEW_LAYERS"],
        "views": d["VIEW_COUNT"],
        "light_functions": functions,
        "maps": entries,
        "initial": dict(initial),
    }


def _dumps(doc: Mapping[str, Any], out: Path, name: str) -> str:
    try:
        return json.dumps(doc, indent=1, allow_nan=False)
    except (TypeError, ValueError) as e:
        raise BtfquiltError(f"{name} is not JSON-serializable ({e})", path=out) from None


def write_package(
    out: str | Path,
    material: RenderMaterial,
    meshes: Mapping[str, Mesh],
    *,
    raw: RenderMaterial | None = None,
    dense: RenderMaterial | None = None,
    dense_info: Mapping[str, Any] | None = None,
    initial_mesh: str | None = None,
    info: Mapping[str, Any] | None = None,
    environments: Mapping[str, Environment] | None = None,
    environment_labels: Mapping[str, str] | None = None,
    initial_environment: Mapping[str, Any] | None = None,
) -> dict[str, Any]:
    """Write the render package of ``material`` into the (existing, empty) folder ``out``.

    Parameters
    ----------
    material : RenderMaterial
        The material with its Quilting Map (``RenderMaterial.build(model, qmap)``).
    meshes : mapping
        File name (lower case, e.g. ``plane``) to mesh; the page offers them in this order.
    raw : RenderMaterial, optional
        The same model on the identity map (the raw sample, tiled): its textures and uniforms
        that differ are written as the ``raw`` variant.
    dense : RenderMaterial, optional
        The dense sample on the same map (``RenderMaterial.dense(btf, qmap)``): written as the
        ``dense`` variant (:func:`write_dense`), a program of its own (with its own ``raw``
        variant when ``raw`` is given).
    dense_info : mapping, optional
        Instead of ``dense``: the dense form's ``info`` (its ``gpu_bytes_total`` at least), to
        announce a dense variant that :func:`write_dense` writes later.
    initial_mesh : str, optional
        The mesh shown first (default: the first).
    info : mapping, optional
        More entries for ``info`` (JSON-serializable): the manifest's metrics and so on.
    environments : mapping, optional
        Name to environment: the maps the page offers to light by (in this order; none: the
        page has no environment lighting).
    environment_labels : mapping, optional
        Name to what the page's picker shows (default the name).
    initial_environment : mapping, optional
        The page's first environment state: ``env`` (a name or ``"none"``), ``rotation``
        (degrees), ``intensity``, ``background`` (default the first map, 0, 1, false).

    Returns
    -------
    dict
        The content of ``material.json``.
    """
    out = Path(out)
    if not meshes:
        raise BtfquiltError("expected at least one mesh", field="meshes")
    initial = initial_mesh if initial_mesh is not None else next(iter(meshes))
    if initial not in meshes:
        raise BtfquiltError(f"{initial!r} is not one of {list(meshes)}", field="mesh")
    if dense is not None and dense_info is not None:
        raise BtfquiltError("expected the dense form or its announcement, not both", field="dense")
    files = _Files(out)
    textures = {name: files.spec(name, t) for name, t in material.textures.items()}
    variants: dict[str, Any] = {}
    if raw is not None:
        if raw.defines != material.defines or set(raw.textures) != set(material.textures):
            raise BtfquiltError("the raw material is not the same model", field="raw")
        (hq, wq), (hr, wr) = material.qmap.size, raw.qmap.size
        variants["raw"] = {
            **files.variant("raw-", raw, material),
            # The UV scale that keeps texels the size they have on the Quilting Map.
            "uv_scale": [wq / wr, hq / hr],
            "info": {"output": list(raw.qmap.size), "gpu_bytes_total": raw.info["gpu_bytes_total"]},
        }
    if dense is not None or dense_info is not None:
        announced = dense.info if dense is not None else dense_info
        variants["dense"] = {"file": DENSE_FILE, "info": dict(announced or {})}
    mesh_dir = out / "meshes"
    mesh_dir.mkdir(exist_ok=True)
    mesh_list = []
    for name, mesh in meshes.items():
        spec = write_mesh(mesh_dir, name, mesh)
        mesh_list.append({"name": name, "label": spec["label"], "file": f"meshes/{name}.json"})
    doc = {
        "format": PACKAGE_FORMAT,
        "version": PACKAGE_VERSION,
        "glsl": {
            "prelude": WEBGL2,
            "vertex": "btf.vert",
            "fragment": "btf.frag",
            "files": shader_names(),  # fetched at once; includes resolved on the page
        },
        "max_lights": MAX_LIGHTS,
        "defines": {**material.defines, **env_defines(material.defines)},
        "uniforms": {k: _uniform(v) for k, v in material.uniforms.items()},
        "textures": textures,
        "variants": variants,
        "environment": None,
        "meshes": mesh_list,
        "initial_mesh": initial,
        "info": {**material.info, **(info or {})},
    }
    if environments:
        first = next(iter(environments))
        initial_env = {"env": first, "rotation": 0.0, "intensity": 1.0, "background": False,
                       **(initial_environment or {})}  # fmt: skip
        if initial_env["env"] not in (*environments, "none"):
            raise BtfquiltError(
                f"{initial_env['env']!r} is not one of {list(environments)}", field="--env"
            )
        doc["environment"] = _write_environment(
            out, material, environments, environment_labels or {}, initial_env
        )
    (out / "material.json").write_text(_dumps(doc, out, "material.json"))
    if dense is not None:
        write_dense(out, dense)
    return doc


def write_dense(out: str | Path, dense: RenderMaterial) -> dict[str, Any]:
    """Write the dense form into the package in ``out`` (its material.json written already):
    its textures, those that differ on the identity map where the package has a ``raw``
    variant, then ``dense.json`` last (the page asks for that file first).

    Returns
    -------
    dict
        The content of ``dense.json``: ``defines``, ``uniforms``, ``textures``, ``info`` and
        ``raw`` (the textures and uniforms that differ on the identity map).
    """
    out = Path(out)
    doc = json.loads((out / "material.json").read_text())
    qmap = (out / doc["textures"]["u_qmap"]["file"]).read_bytes()
    if not dense.is_dense or texture_bytes(dense.textures["u_qmap"]) != qmap:
        raise BtfquiltError("expected the dense form on the same Quilting Map", field="dense")
    files = _Files.of_package(out, doc)
    variant: dict[str, Any] = {
        "defines": {**dense.defines, **env_defines(dense.defines)},
        "uniforms": {k: _uniform(v) for k, v in dense.uniforms.items()},
        "textures": {name: files.spec(name, t, "dense-") for name, t in dense.textures.items()},
        "info": dense.info,
    }
    if "raw" in doc["variants"]:  # the raw variant is the identity map
        variant["raw"] = files.variant("dense-raw-", dense.remapped(None), dense)
    (out / DENSE_FILE).write_text(_dumps(variant, out, DENSE_FILE))
    return variant
