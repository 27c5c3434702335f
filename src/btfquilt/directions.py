"""Direction sets on the upper hemisphere of the tangent frame, and lookups into them.

Conventions (see ``docs/architecture.md``): z is the surface normal, x runs along the texture's
u (columns, left to right), y along v (rows, bottom to top). theta is measured from +z, phi from
+x towards +y. Code uses unit vectors, float64 of shape (n, 3), or radians; interchange files use
degrees.

References
----------
.. [1] Sattler, Sarlette, Klein, "Efficient and realistic visualization of cloth", EGSR 2003
   (the UBO2003 sampling of 81 directions).
.. [2] Weinmann, Gall, Klein, "Material classification based on training data synthesized using
   a BTF database", ECCV 2014 (the UBO2014 sampling of 151 directions).
.. [3] Shirley, Chiu, "A low distortion map between disk and square", JGT 1997.
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .errors import BtfquiltError

__all__ = [
    "MAX_DIRECTIONS",
    "DirectionSet",
    "direction_set",
    "from_theta_phi",
    "hemisphere_to_square",
    "square_to_hemisphere",
    "to_theta_phi",
    "ubo2003",
    "ubo2014",
    "uniform_hemisphere",
]

F64 = NDArray[np.float64]

#: The most directions of a named set (``uniform-N``) or a table read from a file: far above
#: any measured set (UBO2014 has 151), far below what exhausts memory; the stores' and the
#: UBO2014 reader's limit too.
MAX_DIRECTIONS = 1 << 16

#: The rings of the measured direction sets: (theta in degrees, number of azimuths).
UBO2003_RINGS = ((0, 1), (15, 6), (30, 12), (45, 18), (60, 20), (75, 24))
UBO2014_RINGS = (
    (0, 1),
    (11, 6),
    (23.5, 12),
    (30, 12),
    (37.5, 12),
    (45, 18),
    (52.5, 18),
    (60, 24),
    (67.5, 24),
    (75, 24),
)


def from_theta_phi(theta: ArrayLike, phi: ArrayLike) -> F64:
    """Unit vectors of shape (n, 3) from polar angle ``theta`` and azimuth ``phi`` in radians."""
    theta = np.asarray(theta, dtype=np.float64)
    phi = np.asarray(phi, dtype=np.float64)
    s = np.sin(theta)
    return np.stack([s * np.cos(phi), s * np.sin(phi), np.cos(theta)], axis=-1)


def to_theta_phi(dirs: ArrayLike) -> tuple[F64, F64]:
    """(theta, phi) in radians of direction vectors of shape (..., 3); phi in [0, 2 pi)."""
    d = _unit(dirs)
    theta = np.arccos(np.clip(d[..., 2], -1.0, 1.0))
    phi = np.mod(np.arctan2(d[..., 1], d[..., 0]), 2 * np.pi)
    phi = np.where(np.hypot(d[..., 0], d[..., 1]) < 1e-12, 0.0, phi)
    return theta, phi


def _unit(dirs: ArrayLike) -> F64:
    d = np.asarray(dirs, dtype=np.float64)
    if d.shape[-1:] != (3,):
        raise BtfquiltError(f"expected direction vectors of shape (..., 3), got {d.shape}")
    n = np.linalg.norm(d, axis=-1, keepdims=True)
    if not np.all(np.isfinite(d)) or np.any(n == 0):
        raise BtfquiltError("direction vectors must be finite and non-zero")
    return d / n


def hemisphere_to_square(dirs: ArrayLike) -> F64:
    """Map upper-hemisphere directions of shape (..., 3) to points of [0, 1]^2 of shape (..., 2).

    Equal area (Lambert's projection onto the unit disk, then the concentric map of the disk onto
    the square [3]_): a square lookup texture indexed this way spends its texels evenly over the
    hemisphere. Directions below the horizon map to the edge.
    """
    d = _unit(dirs)
    r = np.sqrt(np.clip(1.0 - d[..., 2], 0.0, 1.0))  # Lambert: disk area = hemisphere area / 2 pi
    rho = np.hypot(d[..., 0], d[..., 1])
    safe = np.where(rho > 0, rho, 1.0)
    x, y = d[..., 0] / safe * r, d[..., 1] / safe * r
    sx = np.where(x < 0, -1.0, 1.0)
    sy = np.where(y < 0, -1.0, 1.0)
    wide = np.abs(x) >= np.abs(y)
    # |a| >= |b| wedges: a = +-r, b from the angle off the x axis; else the same about y.
    a = np.where(wide, sx * r, (np.pi / 2 - np.arctan2(np.abs(y), sy * x)) * 4 * sy * r / np.pi)
    b = np.where(wide, np.arctan2(sx * y, np.abs(x)) * 4 * sx * r / np.pi, sy * r)
    return np.stack([(a + 1) / 2, (b + 1) / 2], axis=-1)


def square_to_hemisphere(uv: ArrayLike) -> F64:
    """Inverse of :func:`hemisphere_to_square`: points (..., 2) of [0, 1]^2 to directions."""
    uv = np.asarray(uv, dtype=np.float64)
    a, b = 2 * uv[..., 0] - 1, 2 * uv[..., 1] - 1
    wide = np.abs(a) > np.abs(b)
    with np.errstate(divide="ignore", invalid="ignore"):
        r = np.where(wide, a, b)
        ang = np.where(wide, (np.pi / 4) * b / a, np.pi / 2 - (np.pi / 4) * a / b)
    ang = np.where(r == 0, 0.0, ang)
    x, y = r * np.cos(ang), r * np.sin(ang)
    r2 = np.clip(x * x + y * y, 0.0, 1.0)
    s = np.sqrt(2.0 - r2)
    return np.stack([x * s, y * s, 1.0 - r2], axis=-1)


#: Two directions closer than this (Euclidean, on the unit sphere) are the same direction.
_SAME = 1e-5


def _close_pair(v: F64, r: float) -> tuple[int, int] | None:
    """A pair (i, j), i < j, of rows of ``v`` (n, 3) at most ``r`` apart, or None; the first
    such pair unless many points crowd one spot.

    Points are binned in cubes of edge ``r``: a close pair lies in one cube or in two adjacent
    ones. A cube holding more than 8 points holds a close pair (of its 8 half-edge sub-cubes one
    holds two), so past that check every cube holds at most 8 and the candidates are O(n).
    NumPy only, so that reading a store's direction tables does not load SciPy.
    """
    n = len(v)
    cell = np.floor(v / r).astype(np.int64)
    cell -= cell.min(axis=0) - 1
    m = int(cell.max()) + 2
    key = (cell[:, 0] * m + cell[:, 1]) * m + cell[:, 2]
    order = np.argsort(key, kind="stable")
    sorted_key = key[order]
    _, start, count = np.unique(sorted_key, return_index=True, return_counts=True)
    for s in start[count > 8][:1]:
        members = order[s : s + 9]
        d = np.linalg.norm(v[members][:, None] - v[members][None], axis=-1)
        a, b = np.nonzero(np.triu(d <= r, 1))
        return int(members[a[0]]), int(members[b[0]])
    pairs: list[tuple[int, int]] = []
    position = np.arange(n)
    # Half the neighbouring cubes (and the cube itself): the other half sees the same pairs.
    for dx, dy, dz in [(x, y, z) for x in (-1, 0, 1) for y in (-1, 0, 1) for z in (-1, 0, 1)][13:]:
        near = sorted_key + (dx * m + dy) * m + dz  # sorted: a fast search
        lo = np.searchsorted(sorted_key, near, "left")
        hits = np.searchsorted(sorted_key, near, "right") - lo
        p = np.repeat(position, hits)
        q = np.repeat(lo, hits) + np.arange(len(p)) - np.repeat(np.cumsum(hits) - hits, hits)
        close = (p != q) & (np.linalg.norm(v[order[p]] - v[order[q]], axis=1) <= r)
        i, j = order[p[close]], order[q[close]]
        pairs.extend(zip(np.minimum(i, j).tolist(), np.maximum(i, j).tolist(), strict=True))
    return min(pairs) if pairs else None


@dataclass(frozen=True, eq=False)
class DirectionSet:
    """An ordered set of unit directions on the upper hemisphere.

    Parameters
    ----------
    name : str
        ``ubo2003``, ``ubo2014``, ``uniform-N`` or any name for a measured table.
    vectors : ndarray of shape (n, 3)
        Unit vectors, z >= 0.
    """

    name: str
    vectors: F64 = field(repr=False)

    def __post_init__(self) -> None:
        v = np.asarray(self.vectors, dtype=np.float64)
        if v.ndim != 2 or v.shape[1] != 3 or len(v) == 0:
            raise BtfquiltError(f"expected an (n, 3) array, got shape {v.shape}", field=self.name)
        if not np.all(np.isfinite(v)):
            raise BtfquiltError("directions must be finite", field=self.name)
        if np.any(np.abs(np.linalg.norm(v, axis=1) - 1) > 1e-6):
            raise BtfquiltError("directions must be unit vectors", field=self.name)
        if np.any(v[:, 2] < -1e-9):
            raise BtfquiltError(
                "directions must lie on the upper hemisphere (z >= 0)", field=self.name
            )
        close = _close_pair(v, _SAME)
        if close is not None:
            i, j = close
            raise BtfquiltError(f"directions {i} and {j} are the same", field=self.name)
        v = v.copy()
        v.flags.writeable = False
        object.__setattr__(self, "vectors", v)

    def __len__(self) -> int:
        return len(self.vectors)

    def __eq__(self, other: object) -> bool:
        return (
            isinstance(other, DirectionSet)
            and len(self) == len(other)
            and bool(np.allclose(self.vectors, other.vectors, atol=1e-6))
        )

    __hash__ = None  # type: ignore[assignment]

    @classmethod
    def from_degrees(cls, name: str, theta_deg: ArrayLike, phi_deg: ArrayLike) -> DirectionSet:
        """Build a set from tables of theta and phi in degrees."""
        for table in (theta_deg, phi_deg):
            if isinstance(table, Sequence) and len(table) > MAX_DIRECTIONS:
                raise BtfquiltError(
                    f"{len(table)} directions; at most {MAX_DIRECTIONS} are read", field=name
                )
        t = np.asarray(theta_deg, dtype=np.float64)
        p = np.asarray(phi_deg, dtype=np.float64)
        if t.size > MAX_DIRECTIONS:
            raise BtfquiltError(
                f"{t.size} directions; at most {MAX_DIRECTIONS} are read", field=name
            )
        if t.shape != p.shape or t.ndim != 1:
            raise BtfquiltError(
                f"theta and phi tables must be 1-D and of one length, got {t.shape} and {p.shape}",
                field=name,
            )
        if not (np.all(np.isfinite(t)) and np.all(np.isfinite(p))):
            raise BtfquiltError("theta and phi must be finite", field=name)
        if np.any((t < 0) | (t > 90)):
            raise BtfquiltError("theta must lie in [0, 90] degrees", field=name)
        return cls(name, from_theta_phi(np.radians(t), np.radians(p)))

    @cached_property
    def theta(self) -> F64:
        """Polar angles in radians, shape (n,)."""
        return to_theta_phi(self.vectors)[0]

    @cached_property
    def phi(self) -> F64:
        """Azimuths in radians in [0, 2 pi), shape (n,)."""
        return to_theta_phi(self.vectors)[1]

    def degrees(self) -> tuple[list[float], list[float]]:
        """(theta, phi) tables in degrees, rounded to 1e-6, for interchange files."""
        return (
            [round(float(x), 6) for x in np.degrees(self.theta)],
            [round(float(x), 6) % 360.0 for x in np.degrees(self.phi)],
        )

    def nearest(self, dirs: ArrayLike) -> NDArray[np.intp]:
        """Index of the nearest set direction (largest dot product) for each of (m, 3) ``dirs``."""
        d = _unit(dirs).reshape(-1, 3)
        return np.argmax(d @ self.vectors.T, axis=1)

    @cached_property
    def _triangles(self) -> tuple[NDArray[np.intp], F64]:
        """Spherical triangulation and, per face, the inverse of its vertex matrix.

        The convex hull of unit vectors is their spherical Delaunay triangulation. A ghost vertex
        at the south pole closes the hull under the lowest ring, so that a direction below it
        falls in a face with the ghost, whose weight is then dropped: it clamps to the ring.
        """
        from scipy.spatial import ConvexHull

        pts = np.vstack([self.vectors, [[0.0, 0.0, -1.0]]])
        if len(self) < 3:
            raise BtfquiltError("need at least 3 directions to interpolate", field=self.name)
        faces = ConvexHull(pts).simplices.astype(np.intp)
        mats = pts[faces].transpose(0, 2, 1)  # columns are the face's vertices
        keep = np.abs(np.linalg.det(mats)) > 1e-12
        faces, mats = faces[keep], mats[keep]
        return faces, np.linalg.inv(mats)

    def enclosing(self, dirs: ArrayLike) -> tuple[NDArray[np.intp], F64]:
        """The 3 set directions enclosing each direction, with barycentric weights.

        Parameters
        ----------
        dirs : array_like of shape (m, 3)

        Returns
        -------
        index : ndarray of int, shape (m, 3)
        weight : ndarray of float64, shape (m, 3)
            Non-negative, summing to 1; ``sum(weight * vectors[index])`` points along the query
            (barycentric in the gnomonic projection of the face), exact at the set directions and
            continuous across faces. Below the lowest ring the weights lie on the ring's edge.
        """
        d = _unit(dirs).reshape(-1, 3)
        faces, inv = self._triangles
        index = np.empty((len(d), 3), dtype=np.intp)
        weight = np.empty((len(d), 3))
        for s in range(0, len(d), 2048):
            coef = np.einsum("fij,mj->mfi", inv, d[s : s + 2048])  # (m, faces, 3)
            best = np.argmax(coef.min(axis=2), axis=1)
            c = np.clip(coef[np.arange(len(best)), best], 0.0, None)
            idx = faces[best]
            ghost = idx == len(self)
            c[ghost] = 0.0
            # The ghost's slot gets a real index (of weight 0) so every index can be fetched.
            idx = np.where(ghost, idx[np.arange(len(idx)), np.argmin(ghost, axis=1)][:, None], idx)
            index[s : s + 2048] = idx
            weight[s : s + 2048] = c / c.sum(axis=1, keepdims=True)
        return index, weight

    def enclosing_table(self, resolution: int = 64) -> tuple[NDArray[np.intp], F64]:
        """:meth:`enclosing` sampled on a ``resolution`` x ``resolution`` grid of texel centres of
        the square parameterization (:func:`hemisphere_to_square`), as a lookup texture.

        Returns index and weight of shape (resolution, resolution, 3); row is the square's v.
        """
        c = (np.arange(resolution) + 0.5) / resolution
        u, v = np.meshgrid(c, c)
        dirs = square_to_hemisphere(np.stack([u, v], axis=-1)).reshape(-1, 3)
        dirs[:, 2] = np.maximum(dirs[:, 2], 0.0)
        idx, w = self.enclosing(dirs)
        return idx.reshape(resolution, resolution, 3), w.reshape(resolution, resolution, 3)


def _rings(name: str, rings: Sequence[tuple[float, int]]) -> DirectionSet:
    theta, phi = [], []
    for t, n in rings:
        theta += [t] * n
        phi += list(np.arange(n) * 360.0 / n)
    return DirectionSet.from_degrees(name, theta, phi)


def ubo2003() -> DirectionSet:
    """The 81 directions of the Bonn UBO2003 / ATRIUM / UTIA measurements [1]_.

    Rings at theta = 0, 15, 30, 45, 60, 75 degrees holding 1, 6, 12, 18, 20, 24 azimuths evenly
    spaced from phi = 0, ring by ring from the pole.
    """
    return _rings("ubo2003", UBO2003_RINGS)


def ubo2014() -> DirectionSet:
    """The 151 directions of the Bonn UBO2014 measurements [2]_ (rings as in ``UBO2014_RINGS``)."""
    return _rings("ubo2014", UBO2014_RINGS)


def uniform_hemisphere(n: int) -> DirectionSet:
    """``n`` near-uniform directions on the upper hemisphere (a Fibonacci spiral, equal area)."""
    if n < 1:
        raise BtfquiltError(f"expected at least 1 direction, got {n}", field="n")
    i = np.arange(n)
    z = 1.0 - (i + 0.5) / n
    phi = np.mod(i * np.pi * (3.0 - np.sqrt(5.0)), 2 * np.pi)
    r = np.sqrt(1.0 - z * z)
    return DirectionSet(f"uniform-{n}", np.stack([r * np.cos(phi), r * np.sin(phi), z], axis=1))


def direction_set(name: str) -> DirectionSet:
    """A named set: ``ubo2003``, ``ubo2014`` or ``uniform-N`` (N from 1 to
    :data:`MAX_DIRECTIONS`).

    Examples
    --------
    >>> [len(direction_set(name)) for name in ("ubo2003", "ubo2014", "uniform-7")]
    [81, 151, 7]
    """
    if name == "ubo2003":
        return ubo2003()
    if name == "ubo2014":
        return ubo2014()
    m = re.fullmatch(r"uniform-([0-9]+)", name)
    if m is not None:
        digits = m[1].lstrip("0") or "0"
        n = int(digits) if len(digits) <= len(str(MAX_DIRECTIONS)) else MAX_DIRECTIONS + 1
        if not 1 <= n <= MAX_DIRECTIONS:
            raise BtfquiltError(
                f"{name!r}: expected uniform-N with N from 1 to {MAX_DIRECTIONS}",
                field="directions",
            )
        return uniform_hemisphere(n)
    raise BtfquiltError(
        f"unknown direction set {name!r}; expected ubo2003, ubo2014 or uniform-N",
        field="directions",
    )
