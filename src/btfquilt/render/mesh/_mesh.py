"""The mesh type, its vertex layout and the triangle helpers that shapes and files share."""

from __future__ import annotations

import os
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ...errors import BtfquiltError

#: The vertex buffer of :meth:`Mesh.interleaved` as a moderngl format string (48 bytes a vertex).
VERTEX_FORMAT = "3f 3f 4f 2f"
#: The vertex shader inputs that :data:`VERTEX_FORMAT` feeds, in order.
VERTEX_ATTRIBUTES = ("a_position", "a_normal", "a_tangent", "a_uv")

# Largest deviation from unit length accepted of normals and tangents (float32 data).
_UNIT_TOL = 1e-3


def float32_array(a: ArrayLike) -> NDArray[np.float32]:
    """``a`` as a contiguous float32 array."""
    return np.ascontiguousarray(a, dtype=np.float32)


@dataclass(eq=False)
class Mesh:
    """An indexed triangle mesh with the vertex attributes the BTF shaders need.

    Parameters
    ----------
    name : str
        A label (the built-in's name or the file's stem).
    positions : (N, 3) float32
        Vertex positions.
    normals : (N, 3) float32
        Unit vertex normals.
    tangents : (N, 4) float32
        xyz: unit tangent along increasing u, orthogonal to the normal; w: +1 or -1, so that
        the bitangent (along increasing v) is ``w * cross(n, t)``.
    uvs : (N, 2) float32
        Texture coordinates.
    indices : (F, 3) uint32
        Triangles, counter-clockwise seen from the front.

    Notes
    -----
    Arrays are converted to the dtypes above (contiguous) on construction; call
    :meth:`validate` to check them.
    """

    name: str
    positions: NDArray[np.float32]
    normals: NDArray[np.float32]
    tangents: NDArray[np.float32]
    uvs: NDArray[np.float32]
    indices: NDArray[np.uint32]

    def __post_init__(self) -> None:
        self.positions = float32_array(self.positions)
        self.normals = float32_array(self.normals)
        self.tangents = float32_array(self.tangents)
        self.uvs = float32_array(self.uvs)
        idx = np.asarray(self.indices)
        # Only lossless conversions; anything else is left for validate() to reject.
        if idx.dtype.kind in "iu" and (idx.size == 0 or (idx.min() >= 0 and idx.max() < 2**32)):
            idx = idx.astype(np.uint32)
        self.indices = np.ascontiguousarray(idx)

    @property
    def n_vertices(self) -> int:
        """The number of vertices."""
        return int(self.positions.shape[0])

    @property
    def n_triangles(self) -> int:
        """The number of triangles."""
        return int(self.indices.shape[0])

    def bounds(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """The axis-aligned bounding box: (min (3,), max (3,)), float64."""
        p = self.positions.astype(np.float64)
        return p.min(axis=0), p.max(axis=0)

    def interleaved(self) -> NDArray[np.float32]:
        """The vertex buffer: float32 (N, 12), position | normal | tangent | uv per row.

        The layout is :data:`VERTEX_FORMAT` for the inputs :data:`VERTEX_ATTRIBUTES`.
        """
        return np.ascontiguousarray(
            np.concatenate([self.positions, self.normals, self.tangents, self.uvs], axis=1),
            dtype=np.float32,
        )

    def validate(self, path: str | os.PathLike[str] | None = None) -> Mesh:
        """Check shapes, dtypes, finiteness, unit frames and the index range; return self.

        Parameters
        ----------
        path : path-like, optional
            The file the mesh came from, named in errors (else the mesh's name).

        Raises
        ------
        BtfquiltError
            Naming the field that is wrong and what was expected.
        """
        where = path if path is not None else f"mesh '{self.name}'"
        n = self.positions.shape[0] if self.positions.ndim == 2 else -1
        for field, arr, cols in (
            ("positions", self.positions, 3),
            ("normals", self.normals, 3),
            ("tangents", self.tangents, 4),
            ("uvs", self.uvs, 2),
        ):
            if arr.ndim != 2 or arr.shape[1] != cols or arr.shape[0] != n:
                raise BtfquiltError(
                    f"shape {arr.shape}, expected ({max(n, 0)}, {cols}) (one row a vertex)",
                    path=where,
                    field=field,
                )
            if not np.isfinite(arr).all():
                raise BtfquiltError(
                    "contains NaN or infinite values, expected finite numbers",
                    path=where,
                    field=field,
                )
        if n == 0:
            raise BtfquiltError("no vertices, expected a non-empty mesh", path=where)
        idx = self.indices
        if idx.dtype != np.uint32 or idx.ndim != 2 or idx.shape[1] != 3:
            raise BtfquiltError(
                f"shape {idx.shape} dtype {idx.dtype}, expected (F, 3) uint32 triangles",
                path=where,
                field="indices",
            )
        if idx.shape[0] == 0:
            raise BtfquiltError("no triangles, expected a non-empty mesh", path=where)
        if int(idx.max()) >= n:
            raise BtfquiltError(
                f"index {int(idx.max())} out of range, expected indices below {n} (the vertices)",
                path=where,
                field="indices",
            )
        if np.abs(np.linalg.norm(self.normals, axis=1) - 1.0).max() > _UNIT_TOL:
            raise BtfquiltError("expected unit vectors", path=where, field="normals")
        t = self.tangents[:, :3]
        if np.abs(np.linalg.norm(t, axis=1) - 1.0).max() > _UNIT_TOL:
            raise BtfquiltError("xyz: expected unit vectors", path=where, field="tangents")
        if np.abs(np.einsum("ij,ij->i", t, self.normals)).max() > _UNIT_TOL:
            raise BtfquiltError(
                "xyz: expected vectors orthogonal to the normals", path=where, field="tangents"
            )
        if not np.isin(self.tangents[:, 3], (-1.0, 1.0)).all():
            raise BtfquiltError("w: expected +1 or -1 (handedness)", path=where, field="tangents")
        return self


def drop_degenerate(p: NDArray[np.float64], f: NDArray[np.int64]) -> NDArray[np.int64]:
    """The triangles of ``f`` whose area is not negligible against the extent of ``p``."""
    area2 = np.linalg.norm(np.cross(p[f[:, 1]] - p[f[:, 0]], p[f[:, 2]] - p[f[:, 0]]), axis=1)
    return f[area2 > 1e-12 * max(float(np.ptp(p, axis=0).max()), 1e-30) ** 2]


def mesh_from_arrays(
    name: str, p: ArrayLike, n: ArrayLike, t: ArrayLike, uv: ArrayLike, f: ArrayLike
) -> Mesh:
    """A mesh of positions, normals, tangents, uvs and triangles in any dtype (not validated)."""
    return Mesh(
        name=name,
        positions=float32_array(p),
        normals=float32_array(n),
        tangents=float32_array(t),
        uvs=float32_array(uv),
        indices=np.ascontiguousarray(f, dtype=np.uint32),
    )
