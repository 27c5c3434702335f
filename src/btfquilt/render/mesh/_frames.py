"""Vertex frames: smooth normals and tangents from a mesh's positions and UVs."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ._mesh import float32_array


def unit(v: NDArray[np.float64]) -> NDArray[np.float64]:
    """``v`` scaled to unit length along its last axis; zero vectors stay zero."""
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    return np.divide(v, n, out=np.zeros_like(v), where=n > 0)


def any_perpendicular(n: NDArray[np.float64]) -> NDArray[np.float64]:
    """A unit vector orthogonal to each unit vector of ``n`` (n, 3)."""
    a = np.where(np.abs(n[:, :1]) < 0.9, [[1.0, 0.0, 0.0]], [[0.0, 1.0, 0.0]])
    return unit(a - n * np.einsum("ij,ij->i", a, n)[:, None])


def generate_normals(positions: ArrayLike, indices: ArrayLike) -> NDArray[np.float32]:
    """Smooth vertex normals: area-weighted face normals summed over coincident positions.

    Vertices split at texture seams (same position, different uv) get the same normal, so seams
    do not show in the shading. Vertices of degenerate triangles only fall back to +y.

    Parameters
    ----------
    positions : (N, 3) array
    indices : (F, 3) int array, counter-clockwise triangles

    Returns
    -------
    (N, 3) float32 unit normals.
    """
    p = np.asarray(positions, dtype=np.float64)
    f = np.asarray(indices, dtype=np.int64)
    face = np.cross(p[f[:, 1]] - p[f[:, 0]], p[f[:, 2]] - p[f[:, 0]])  # length = 2 * area
    _, group = np.unique(p, axis=0, return_inverse=True)
    group = group.reshape(-1)
    acc = np.zeros((int(group.max()) + 1, 3))
    for k in range(3):
        np.add.at(acc, group[f[:, k]], face)
    n = unit(acc[group])
    n[np.linalg.norm(n, axis=1) == 0] = (0.0, 1.0, 0.0)
    return float32_array(n)


def generate_tangents(
    positions: ArrayLike, normals: ArrayLike, uvs: ArrayLike, indices: ArrayLike
) -> NDArray[np.float32]:
    """Per-vertex tangents from the UV derivatives of the triangles (Lengyel's method).

    Each triangle's dP/du and dP/dv are summed at its vertices; the sum of dP/du is made
    orthogonal to the normal (Gram-Schmidt) and normalized, and w = +1 where ``cross(n, t)``
    agrees with the summed dP/dv, else -1. Vertices whose triangles have degenerate UVs get an
    arbitrary tangent orthogonal to the normal.

    Parameters
    ----------
    positions, normals : (N, 3) arrays
    uvs : (N, 2) array
    indices : (F, 3) int array

    Returns
    -------
    (N, 4) float32 tangents: unit xyz orthogonal to the normal, w = +-1.
    """
    p = np.asarray(positions, dtype=np.float64)
    n = unit(np.asarray(normals, dtype=np.float64))
    uv = np.asarray(uvs, dtype=np.float64)
    f = np.asarray(indices, dtype=np.int64)
    e1 = p[f[:, 1]] - p[f[:, 0]]
    e2 = p[f[:, 2]] - p[f[:, 0]]
    d1 = uv[f[:, 1]] - uv[f[:, 0]]
    d2 = uv[f[:, 2]] - uv[f[:, 0]]
    det = d1[:, 0] * d2[:, 1] - d2[:, 0] * d1[:, 1]
    ok = np.abs(det) > 1e-20
    r = np.divide(1.0, det, out=np.zeros_like(det), where=ok)[:, None]
    sdir = (e1 * d2[:, 1:2] - e2 * d1[:, 1:2]) * r  # dP/du
    tdir = (e2 * d1[:, 0:1] - e1 * d2[:, 0:1]) * r  # dP/dv
    s_acc = np.zeros_like(p)
    t_acc = np.zeros_like(p)
    for k in range(3):
        np.add.at(s_acc, f[:, k], sdir)
        np.add.at(t_acc, f[:, k], tdir)
    t = unit(s_acc - n * np.einsum("ij,ij->i", s_acc, n)[:, None])
    # Where dP/du vanished (or is along n), take the tangent from dP/dv, else any perpendicular.
    bad = np.linalg.norm(t, axis=1) < 0.5
    if bad.any():
        alt = unit(np.cross(t_acc[bad], n[bad]))
        none = np.linalg.norm(alt, axis=1) < 0.5
        alt[none] = any_perpendicular(n[bad][none])
        t[bad] = alt
    w = np.where(np.einsum("ij,ij->i", np.cross(n, t), t_acc) < 0.0, -1.0, 1.0)
    return float32_array(np.concatenate([t, w[:, None]], axis=1))
