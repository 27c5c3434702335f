"""Meshes from OBJ, PLY, glTF and GLB files (through trimesh)."""

from __future__ import annotations

import os
import warnings
from pathlib import Path
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from ..._atomic import kind_of
from ...errors import BtfquiltError, BtfquiltWarning, did_you_mean
from ._frames import generate_normals, generate_tangents, unit
from ._mesh import Mesh, drop_degenerate, mesh_from_arrays
from ._shapes import BUILTIN_MESHES, builtin

#: Where a mesh file's texture coordinates come from (:func:`load_mesh`).
UVSource = Literal["file", "box", "auto"]

#: File suffixes accepted by :func:`load_mesh`, with trimesh's name of the format.
MESH_SUFFIXES = {".obj": "obj", ".ply": "ply", ".gltf": "gltf", ".glb": "glb"}


def _box_uvs(
    positions: NDArray[np.float64], faces: NDArray[np.int64]
) -> tuple[NDArray[np.int64], NDArray[np.float64], NDArray[np.int64]]:
    """Box-projected UVs: each face projected along the axis nearest its normal.

    Returns (source vertex of each new vertex, uv of each new vertex, new faces); vertices whose
    faces project along different axes are split. With x, y, z scaled into [0, 1] by the
    bounding box's largest extent (from its low corner), (u, v) is (x, 1 - z) on +y faces (as
    :func:`plane`), (1 - z, y) on +x, (z, y) on -x, (x, y) on +z, (1 - x, y) on -z and (x, z)
    on -y: every frame is right-handed (w = +1).
    """
    fn = np.cross(
        positions[faces[:, 1]] - positions[faces[:, 0]],
        positions[faces[:, 2]] - positions[faces[:, 0]],
    )
    axis = np.argmax(np.abs(fn), axis=1)
    sign = np.take_along_axis(fn, axis[:, None], axis=1)[:, 0] >= 0
    side = axis * 2 + (~sign).astype(np.int64)  # 0:+x 1:-x 2:+y 3:-y 4:+z 5:-z
    keys = np.stack([faces.reshape(-1), np.repeat(side, 3)], axis=1)
    uniq, inverse = np.unique(keys, axis=0, return_inverse=True)
    src, sd = uniq[:, 0], uniq[:, 1]
    lo = positions.min(axis=0)
    scale = max(float(np.ptp(positions, axis=0).max()), 1e-30)
    x, y, z = ((positions[src] - lo) / scale).T
    u = np.select([sd == 0, sd == 1, sd == 4, sd == 5], [1.0 - z, z, x, 1.0 - x], x)
    v = np.select([sd == 2, sd == 3], [1.0 - z, z], y)
    return src, np.stack([u, v], axis=1), inverse.reshape(-1, 3)


def _scene_parts(path: Path, fmt: str) -> list[tuple[object, NDArray[np.float64]]]:
    """The triangle meshes of a file with their world transforms."""
    import trimesh

    what = kind_of(path)
    if what is not None and " mesh " not in what:  # some parsers read anything as empty
        raise BtfquiltError(f"cannot read as {fmt.upper()}: {what}, not {fmt.upper()}", path=path)
    try:
        scene = trimesh.load_scene(str(path), file_type=fmt, process=False)
    except BtfquiltError:
        raise
    except Exception as e:  # a parser of untrusted input: any failure is a bad file
        if what is None:
            why = f"damaged, or not {fmt.upper()}"
        else:
            why = f"{what}, not {fmt.upper()}"
        raise BtfquiltError(f"cannot read as {fmt.upper()}: {why}", path=path) from e
    parts: list[tuple[object, NDArray[np.float64]]] = []
    for node in scene.graph.nodes_geometry:
        transform, geom_name = scene.graph[node]
        geom = scene.geometry.get(geom_name)
        if isinstance(geom, trimesh.Trimesh) and len(geom.faces) > 0:
            parts.append((geom, np.asarray(transform, dtype=np.float64)))
    return parts


def _part_name(geom: object) -> str:
    """' (in part NAME)' for a named part of a scene, else ''."""
    meta = getattr(geom, "metadata", None)
    name = meta.get("name") if isinstance(meta, dict) else None
    return f" (in part {name!r})" if name else ""


def load_mesh(path: str | os.PathLike[str], uv: UVSource = "file") -> Mesh:
    """Read a mesh from an OBJ, PLY, glTF or GLB file.

    A scene's meshes are concatenated, each moved by its node's transform; faces are
    triangulated. The file's normals are used when present, else smooth normals are generated
    (:func:`generate_normals`); tangents are always generated from the UVs
    (:func:`generate_tangents`).

    Parameters
    ----------
    path : path-like
    uv : {'file', 'box', 'auto'}
        'file': the file's texture coordinates (an error if it has none); 'box': box-projected
        coordinates instead (the scale set by the largest extent of the mesh); 'auto': the
        file's where every part has them, else box-projected ones, with a warning
        (:class:`~btfquilt.errors.BtfquiltWarning`).

    Raises
    ------
    BtfquiltError
        For a missing or unreadable file, an unknown format, a mesh without triangles, without
        texture coordinates (with ``uv='file'``) or with non-finite values.
    """
    import trimesh

    path = Path(path)
    if uv not in ("file", "box", "auto"):
        raise BtfquiltError(f"got {uv!r}, expected 'file', 'box' or 'auto'", path=path, field="uv")
    if not path.is_file():
        what = kind_of(path) or ("a folder" if path.is_dir() else None)
        found = f"{what}, expected" if what else "no such file, expected"
        raise BtfquiltError(f"{found} a mesh file ({', '.join(MESH_SUFFIXES)})", path=path)
    fmt = MESH_SUFFIXES.get(path.suffix.lower())
    if fmt is None:
        raise BtfquiltError(
            f"unknown mesh format {path.suffix!r}, expected one of {', '.join(MESH_SUFFIXES)}",
            path=path,
        )
    parts = _scene_parts(path, fmt)
    if not parts:
        raise BtfquiltError("no triangles, expected a non-empty triangle mesh", path=path)

    positions, normals, faces = [], [], []
    uvs: list[NDArray[np.float64]] = []
    has_normals = True
    offset = 0
    for geom, m in parts:
        assert isinstance(geom, trimesh.Trimesh)
        v = np.asarray(geom.vertices, dtype=np.float64)
        f = np.asarray(geom.faces, dtype=np.int64)
        lin = m[:3, :3]
        positions.append(v @ lin.T + m[:3, 3])
        if "vertex_normals" in geom._cache:  # given by the file (trimesh computes them lazily)
            normals.append(np.asarray(geom.vertex_normals, dtype=np.float64) @ np.linalg.inv(lin))
        else:
            has_normals = False
        if np.linalg.det(lin) < 0:  # a mirroring transform turns the faces inside out
            f = f[:, ::-1]
        faces.append(f + offset)
        offset += len(v)
        tex = getattr(geom.visual, "uv", None)
        if uv != "box" and (tex is None or len(tex) != len(v)):
            if uv == "file":
                raise BtfquiltError(
                    f"no texture coordinates{_part_name(geom)}; expected UVs in the file, or "
                    "uv='box' for box-projected ones",
                    path=path,
                    field="uv",
                )
            warnings.warn(
                f"{path}: no texture coordinates{_part_name(geom)}; using box-projected ones",
                BtfquiltWarning,
                stacklevel=2,
            )
            uv = "box"
            uvs.clear()
        if uv != "box":
            uvs.append(np.asarray(tex, dtype=np.float64))
    p = np.concatenate(positions)
    f = np.concatenate(faces)
    for field, arr in [("positions", p)] + ([("uv", np.concatenate(uvs))] if uvs else []):
        if not np.isfinite(arr).all():
            raise BtfquiltError(
                "contains NaN or infinite values, expected finite numbers", path=path, field=field
            )
    f = drop_degenerate(p, f)
    if len(f) == 0:
        raise BtfquiltError("all triangles are degenerate, expected a surface", path=path)
    if uv == "box":
        src, tex, f = _box_uvs(p, f)
        p = p[src]
        n = (
            unit(np.concatenate(normals))[src]
            if has_normals
            else generate_normals(p, f).astype(np.float64)
        )
    else:
        tex = np.concatenate(uvs)
        n = (
            unit(np.concatenate(normals))
            if has_normals
            else generate_normals(p, f).astype(np.float64)
        )
    zero = np.linalg.norm(n, axis=1) < 0.5
    if zero.any():  # normals given as zero vectors: fill them in
        n[zero] = generate_normals(p, f)[zero]
    t = generate_tangents(p, n, tex, f)
    return mesh_from_arrays(path.stem, p, n, t, tex, f).validate(path)


def get_mesh(spec: str | os.PathLike[str], uv: UVSource = "auto") -> Mesh:
    """A built-in mesh by name ('plane', 'sphere', 'torus-knot') or a mesh file by path (its
    UVs as ``uv`` says, :func:`load_mesh`: by default the file's, else box-projected)."""
    if isinstance(spec, str) and spec in BUILTIN_MESHES:
        return builtin(spec)
    path = Path(spec)
    if not path.exists() and path.suffix.lower() not in MESH_SUFFIXES:
        raise BtfquiltError(
            f"{str(spec)!r} is neither a built-in mesh ({', '.join(BUILTIN_MESHES)}) nor a file"
            + did_you_mean(str(spec), BUILTIN_MESHES),
            field="mesh",
        )
    return load_mesh(path, uv=uv)
