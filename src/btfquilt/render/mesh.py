"""Triangle meshes for the renderer: built-in shapes and OBJ / PLY / glTF / GLB files.

Conventions
-----------
World space is right-handed with +y up (as glTF). Every vertex carries a unit normal, a tangent
frame and texture coordinates (u, v), matching the BTF's tangent frame (``docs/architecture.md``):
the tangent ``t`` (``tangents[:, :3]``) points along increasing u (the texture's x, its columns),
the bitangent ``b = w * cross(n, t)`` (``w = tangents[:, 3]``, +1 or -1) along increasing v (the
texture's y, *up* the image), and the normal ``n`` is the texture's z. With ``w = +1`` the frame
(t, b, n) is right-handed. Since row 0 of a BTF image is its top row, v = 1 is the top of the
image: a host that uploads rows top first samples at (u, 1 - v).

Triangles wind counter-clockwise seen from the side the normals point to (OpenGL's default front
face). Texture coordinates may run past [0, 1] (the torus knot repeats its texture along its
length): sample them with a repeating wrap.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..errors import BtfquiltError

__all__ = [
    "BUILTIN_MESHES",
    "MESH_SUFFIXES",
    "VERTEX_ATTRIBUTES",
    "VERTEX_FORMAT",
    "Mesh",
    "builtin",
    "generate_normals",
    "generate_tangents",
    "get_mesh",
    "load_mesh",
    "plane",
    "sphere",
    "torus_knot",
]

#: The vertex buffer of :meth:`Mesh.interleaved` as a moderngl format string (48 bytes a vertex).
VERTEX_FORMAT = "3f 3f 4f 2f"
#: The vertex shader inputs that :data:`VERTEX_FORMAT` feeds, in order.
VERTEX_ATTRIBUTES = ("a_position", "a_normal", "a_tangent", "a_uv")
#: Names accepted by :func:`builtin`.
BUILTIN_MESHES = ("plane", "sphere", "torus-knot")
#: File suffixes accepted by :func:`load_mesh`, with trimesh's name of the format.
MESH_SUFFIXES = {".obj": "obj", ".ply": "ply", ".gltf": "gltf", ".glb": "glb"}

# Largest deviation from unit length accepted of normals and tangents (float32 data).
_UNIT_TOL = 1e-3


def _f32(a: ArrayLike) -> NDArray[np.float32]:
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
        self.positions = _f32(self.positions)
        self.normals = _f32(self.normals)
        self.tangents = _f32(self.tangents)
        self.uvs = _f32(self.uvs)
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


# --------------------------------------------------------------------------------------------
# Frames


def _unit(v: NDArray[np.float64]) -> NDArray[np.float64]:
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    return np.divide(v, n, out=np.zeros_like(v), where=n > 0)


def _any_perpendicular(n: NDArray[np.float64]) -> NDArray[np.float64]:
    """A unit vector orthogonal to each unit vector of ``n`` (n, 3)."""
    a = np.where(np.abs(n[:, :1]) < 0.9, [[1.0, 0.0, 0.0]], [[0.0, 1.0, 0.0]])
    return _unit(a - n * np.einsum("ij,ij->i", a, n)[:, None])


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
    n = _unit(acc[group])
    n[np.linalg.norm(n, axis=1) == 0] = (0.0, 1.0, 0.0)
    return _f32(n)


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
    n = _unit(np.asarray(normals, dtype=np.float64))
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
    t = _unit(s_acc - n * np.einsum("ij,ij->i", s_acc, n)[:, None])
    # Where dP/du vanished (or is along n), take the tangent from dP/dv, else any perpendicular.
    bad = np.linalg.norm(t, axis=1) < 0.5
    if bad.any():
        alt = _unit(np.cross(t_acc[bad], n[bad]))
        none = np.linalg.norm(alt, axis=1) < 0.5
        alt[none] = _any_perpendicular(n[bad][none])
        t[bad] = alt
    w = np.where(np.einsum("ij,ij->i", np.cross(n, t), t_acc) < 0.0, -1.0, 1.0)
    return _f32(np.concatenate([t, w[:, None]], axis=1))


# --------------------------------------------------------------------------------------------
# Built-in shapes


def _grid_indices(rows: int, cols: int) -> NDArray[np.int64]:
    """Two triangles a quad of a (rows + 1) x (cols + 1) vertex grid, row-major vertices.

    Counter-clockwise when the column index runs along t and the row index along b with
    ``cross(t, b)`` on the front side.
    """
    r, c = np.meshgrid(np.arange(rows), np.arange(cols), indexing="ij")
    a = (r * (cols + 1) + c).reshape(-1)
    b = a + 1
    d = a + cols + 1
    e = d + 1
    return np.concatenate(
        [np.stack([a, b, e], axis=1), np.stack([a, e, d], axis=1)], axis=0
    ).reshape(-1, 3)


def _drop_degenerate(p: NDArray[np.float64], f: NDArray[np.int64]) -> NDArray[np.int64]:
    area2 = np.linalg.norm(np.cross(p[f[:, 1]] - p[f[:, 0]], p[f[:, 2]] - p[f[:, 0]]), axis=1)
    return f[area2 > 1e-12 * max(float(np.ptp(p, axis=0).max()), 1e-30) ** 2]


def _make(
    name: str,
    p: NDArray[np.float64],
    n: NDArray[np.float64],
    t: NDArray[np.float64],
    uv: NDArray[np.float64],
    f: NDArray[np.int64],
) -> Mesh:
    used = np.unique(f)
    if len(used) < len(p):  # drop vertices that no triangle uses
        remap = np.zeros(len(p), dtype=np.int64)
        remap[used] = np.arange(len(used))
        p, n, t, uv, f = p[used], n[used], t[used], uv[used], remap[f]
    return _mesh(name, p, n, t, uv, f).validate()


def _mesh(name: str, p: ArrayLike, n: ArrayLike, t: ArrayLike, uv: ArrayLike, f: ArrayLike) -> Mesh:
    return Mesh(
        name=name,
        positions=_f32(p),
        normals=_f32(n),
        tangents=_f32(t),
        uvs=_f32(uv),
        indices=np.ascontiguousarray(f, dtype=np.uint32),
    )


def _check_count(value: int, least: int, field: str) -> int:
    if int(value) != value or value < least:
        raise BtfquiltError(f"got {value!r}, expected an integer >= {least}", field=field)
    return int(value)


def _check_length(value: float, field: str) -> float:
    if not (np.isfinite(value) and value > 0):
        raise BtfquiltError(f"got {value!r}, expected a positive length", field=field)
    return float(value)


def plane(size: float = 2.0, segments: int = 1) -> Mesh:
    """A square in the x-z plane, centred on the origin, facing +y.

    u runs along +x and v along -z (away from a viewer on the +z side, so the texture reads
    upright from there): u = x / size + 1/2, v = 1/2 - z / size. Hence t = +x, the bitangent
    -z = cross(+y, +x), and w = +1.

    Parameters
    ----------
    size : float
        The side length; the texture covers the square once (u, v in [0, 1]).
    segments : int
        Quads along each side.
    """
    size = _check_length(size, "size")
    segments = _check_count(segments, 1, "segments")
    s = np.linspace(0.0, 1.0, segments + 1)
    v, u = np.meshgrid(s, s, indexing="ij")  # rows run along v, columns along u
    uv = np.stack([u.reshape(-1), v.reshape(-1)], axis=1)
    p = np.stack([(uv[:, 0] - 0.5) * size, np.zeros(len(uv)), (0.5 - uv[:, 1]) * size], axis=1)
    n = np.tile([0.0, 1.0, 0.0], (len(uv), 1))
    t = np.tile([1.0, 0.0, 0.0, 1.0], (len(uv), 1))
    return _make("plane", p, n, t, uv, _grid_indices(segments, segments))


def sphere(radius: float = 1.0, rows: int = 64, cols: int = 128) -> Mesh:
    """A UV sphere centred on the origin, poles on the y axis.

    u is the longitude, v the latitude: u = 0 .. 1 once around (increasing from +z towards +x,
    so u = 1/2 faces +z and the seam, its vertices duplicated, lies at -z); v = 0 at the south
    pole (-y) to 1 at the north pole (+y). The tangent points east, the bitangent north (w = +1).
    Frames are analytic. At a pole each band of longitude has its own vertex (at the middle of
    the band's u, with the tangent of that longitude).

    Parameters
    ----------
    radius : float
    rows : int
        Bands of latitude.
    cols : int
        Bands of longitude.
    """
    radius = _check_length(radius, "radius")
    rows = _check_count(rows, 2, "rows")
    cols = _check_count(cols, 3, "cols")
    v, u = np.meshgrid(np.linspace(0, 1, rows + 1), np.linspace(0, 1, cols + 1), indexing="ij")
    # A pole's vertex serves one triangle: put it at the middle of that triangle's longitudes.
    u[0] += 0.5 / cols
    u[-1] -= 0.5 / cols
    lon = (2.0 * u - 1.0) * np.pi
    lat = (v - 0.5) * np.pi
    cl, sl = np.cos(lat), np.sin(lat)
    cl[0], cl[-1], sl[0], sl[-1] = 0.0, 0.0, -1.0, 1.0  # exact poles
    so, co = np.sin(lon), np.cos(lon)
    so[1:-1, -1], co[1:-1, -1] = so[1:-1, 0], co[1:-1, 0]  # the seam's columns coincide exactly
    n = np.stack([cl * so, sl, cl * co], axis=-1).reshape(-1, 3)
    t = np.stack([co, np.zeros_like(co), -so, np.ones_like(co)], axis=-1).reshape(-1, 4)
    p = n * radius
    uv = np.stack([u, v], axis=-1).reshape(-1, 2)
    f = _drop_degenerate(p, _grid_indices(rows, cols))
    return _make("sphere", p, n, t, uv, f)


def _closed_rotation_minimizing_frame(
    c: NDArray[np.float64], tan: NDArray[np.float64]
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Normals r and binormals b = t x r along a closed polyline (first point = last point).

    The frame is carried by the double reflection method (Wang, Juettler, Zheng and Liu 2008,
    "Computation of rotation minimizing frames"), so that the tube's grid lines along and
    around it cross at right angles; the angle by which it fails to close is then taken out
    evenly along the curve, so that the last ring matches the first.
    """
    k = len(c)
    r = np.empty_like(c)
    t0 = tan[0]
    seed = c[0] - t0 * float(c[0] @ t0)
    if np.linalg.norm(seed) < 1e-9:
        seed = _any_perpendicular(t0[None])[0]
    r[0] = seed / np.linalg.norm(seed)
    for i in range(k - 1):
        v1 = c[i + 1] - c[i]
        c1 = float(v1 @ v1)
        if c1 == 0.0:
            r[i + 1] = r[i]
            continue
        r_l = r[i] - (2.0 / c1) * float(v1 @ r[i]) * v1
        t_l = tan[i] - (2.0 / c1) * float(v1 @ tan[i]) * v1
        v2 = tan[i + 1] - t_l
        c2 = float(v2 @ v2)
        r[i + 1] = r_l if c2 == 0.0 else r_l - (2.0 / c2) * float(v2 @ r_l) * v2
    r = _unit(r - tan * np.einsum("ij,ij->i", r, tan)[:, None])
    b = np.cross(tan, r)
    # The frame at the end is the first one turned by `gap` about the (common) tangent.
    gap = np.arctan2(float(np.cross(r[0], r[-1]) @ tan[0]), float(r[0] @ r[-1]))
    steps = np.linalg.norm(np.diff(c, axis=0), axis=1)
    turn = -gap * np.concatenate([[0.0], np.cumsum(steps)]) / max(float(steps.sum()), 1e-300)
    cr, sr = np.cos(turn)[:, None], np.sin(turn)[:, None]
    r, b = cr * r + sr * b, cr * b - sr * r
    r[-1], b[-1] = r[0], b[0]
    return r, b


def torus_knot(
    p: int = 2,
    q: int = 3,
    radius: float = 1.0,
    tube: float = 0.3,
    segments: int = 192,
    sides: int = 24,
) -> Mesh:
    """A tube around a (p, q) torus knot, as three.js's ``TorusKnotGeometry``.

    The default 9216 triangles are smooth-shaded at 1080p and keep triangles of several pixels
    at 512x512: a software rasterizer pays per triangle and per partly covered 2x2 quad.

    The knot's centre line, for s in [0, 2 pi p], is
    ``radius * ((2 + cos(q s / p)) cos(s) / 2, (2 + cos(q s / p)) sin(s) / 2, sin(q s / p) / 2)``
    (it winds about the z axis). u runs along the knot in proportion to arc length and repeats
    a whole number of times, chosen so that texels are about square (one repeat per tube
    circumference); v goes once around the tube. Unlike three.js, the rings are placed by a
    rotation-minimizing frame, so lines of constant u and of constant v cross at right angles
    (the texture is not sheared). The seams, at u = 0 and at v = 0, have their vertices
    duplicated. Tangents come from the grid's central differences along u.

    Parameters
    ----------
    p, q : int
        Turns about the axis of rotational symmetry and through the torus's hole; coprime.
    radius : float
        Scale of the centre line (it spans radii 0.5 to 1.5 times ``radius`` about the z axis).
    tube : float
        The tube's radius.
    segments : int
        Rings along the knot.
    sides : int
        Vertices around each ring.
    """
    p = _check_count(p, 1, "p")
    q = _check_count(q, 1, "q")
    if np.gcd(p, q) != 1:
        raise BtfquiltError(f"p={p}, q={q}: expected coprime integers (a knot)", field="q")
    radius = _check_length(radius, "radius")
    tube = _check_length(tube, "tube")
    segments = _check_count(segments, 8, "segments")
    sides = _check_count(sides, 3, "sides")

    def curve(s: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """The centre line and its derivative d/ds."""
        a = q / p * s
        cs, ss = np.cos(a), np.sin(a)
        r = 0.5 * radius * (2.0 + cs)
        dr = -0.5 * radius * ss * q / p
        pos = np.stack([r * np.cos(s), r * np.sin(s), 0.5 * radius * ss], axis=-1)
        d = np.stack(
            [
                dr * np.cos(s) - r * np.sin(s),
                dr * np.sin(s) + r * np.cos(s),
                0.5 * radius * cs * q / p,
            ],
            axis=-1,
        )
        return pos, d

    # Arc length on a fine sampling, then ring positions evenly spaced in it.
    fine = np.linspace(0.0, 2.0 * np.pi * p, 64 * segments + 1)
    speed = np.linalg.norm(curve(fine)[1], axis=1)
    arc = np.concatenate([[0.0], np.cumsum(0.5 * (speed[1:] + speed[:-1]) * np.diff(fine))])
    length = arc[-1]
    s = np.interp(np.linspace(0.0, length, segments + 1), arc, fine)
    s[-1] = s[0] + 2.0 * np.pi * p
    c, dc = curve(s)
    c[-1] = c[0]
    tan = _unit(dc)
    nr, bi = _closed_rotation_minimizing_frame(c, tan)
    ang = np.linspace(0.0, 2.0 * np.pi, sides + 1)
    ca, sa = np.cos(ang), np.sin(ang)
    ca[-1], sa[-1] = ca[0], sa[0]
    normal = -ca[None, :, None] * nr[:, None, :] + sa[None, :, None] * bi[:, None, :]
    pos = c[:, None, :] + tube * normal  # (segments + 1, sides + 1, 3)
    repeats = max(1, round(length / (2.0 * np.pi * tube)))
    u = np.linspace(0.0, float(repeats), segments + 1)
    v = np.linspace(0.0, 1.0, sides + 1)
    # dP/du by central differences along the closed knot (ring 0 and ring `segments` coincide);
    # dP/dv analytically, around the tube in the sense of increasing angle.
    ring = pos[:-1]
    dpdu = np.roll(ring, -1, axis=0) - np.roll(ring, 1, axis=0)
    dpdu = np.concatenate([dpdu, dpdu[:1]], axis=0)
    dpdv = sa[None, :, None] * nr[:, None, :] + ca[None, :, None] * bi[:, None, :]
    tt = _unit(dpdu - normal * np.einsum("ijk,ijk->ij", dpdu, normal)[..., None])
    w = np.where(np.einsum("ijk,ijk->ij", np.cross(normal, tt), dpdv) < 0.0, -1.0, 1.0)
    # Vertices: rows along u (rings), columns along v; transposed so rows run along v.
    P = pos.transpose(1, 0, 2).reshape(-1, 3)
    N = normal.transpose(1, 0, 2).reshape(-1, 3)
    T = np.concatenate([tt, w[..., None]], axis=-1).transpose(1, 0, 2).reshape(-1, 4)
    vv, uu = np.meshgrid(v, u, indexing="ij")
    uv = np.stack([uu, vv], axis=-1).reshape(-1, 2)
    f = _grid_indices(sides, segments)
    if (w < 0).mean() > 0.5:  # v runs clockwise about t: flip the winding to face outwards
        f = f[:, ::-1]
    return _make("torus-knot", P, N, T, uv, f)


def builtin(name: str) -> Mesh:
    """The built-in mesh ``name`` ('plane', 'sphere' or 'torus-knot') with default settings."""
    if name == "plane":
        return plane()
    if name == "sphere":
        return sphere()
    if name == "torus-knot":
        return torus_knot()
    raise BtfquiltError(
        f"unknown built-in mesh {name!r}, expected one of {', '.join(BUILTIN_MESHES)}",
        field="mesh",
    )


# --------------------------------------------------------------------------------------------
# Files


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

    try:
        scene = trimesh.load_scene(str(path), file_type=fmt, process=False)
    except BtfquiltError:
        raise
    except Exception as e:  # a parser of untrusted input: any failure is a bad file
        raise BtfquiltError(f"cannot read as {fmt.upper()}: {e}", path=path) from e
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


def load_mesh(path: str | os.PathLike[str], uv: Literal["file", "box"] = "file") -> Mesh:
    """Read a mesh from an OBJ, PLY, glTF or GLB file.

    A scene's meshes are concatenated, each moved by its node's transform; faces are
    triangulated. The file's normals are used when present, else smooth normals are generated
    (:func:`generate_normals`); tangents are always generated from the UVs
    (:func:`generate_tangents`).

    Parameters
    ----------
    path : path-like
    uv : {'file', 'box'}
        'file': the file's texture coordinates (an error if it has none); 'box': box-projected
        coordinates instead (the scale set by the largest extent of the mesh).

    Raises
    ------
    BtfquiltError
        For a missing or unreadable file, an unknown format, a mesh without triangles, without
        texture coordinates (with ``uv='file'``) or with non-finite values.
    """
    import trimesh

    path = Path(path)
    if uv not in ("file", "box"):
        raise BtfquiltError(f"got {uv!r}, expected 'file' or 'box'", path=path, field="uv")
    if not path.is_file():
        raise BtfquiltError("no such file, expected a mesh file", path=path)
    fmt = MESH_SUFFIXES.get(path.suffix.lower())
    if fmt is None:
        raise BtfquiltError(
            f"unknown mesh format {path.suffix!r}, expected one of {', '.join(MESH_SUFFIXES)}",
            path=path,
        )
    parts = _scene_parts(path, fmt)
    if not parts:
        raise BtfquiltError("no triangles, expected a non-empty triangle mesh", path=path)

    positions, normals, uvs, faces = [], [], [], []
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
        if uv == "file":
            if tex is None or len(tex) != len(v):
                raise BtfquiltError(
                    f"no texture coordinates{_part_name(geom)}; expected UVs in the file, or "
                    "uv='box' (--uv box) for box-projected ones",
                    path=path,
                    field="uv",
                )
            uvs.append(np.asarray(tex, dtype=np.float64))
    p = np.concatenate(positions)
    f = np.concatenate(faces)
    for field, arr in [("positions", p)] + ([("uv", np.concatenate(uvs))] if uvs else []):
        if not np.isfinite(arr).all():
            raise BtfquiltError(
                "contains NaN or infinite values, expected finite numbers", path=path, field=field
            )
    f = _drop_degenerate(p, f)
    if len(f) == 0:
        raise BtfquiltError("all triangles are degenerate, expected a surface", path=path)
    if uv == "box":
        src, tex, f = _box_uvs(p, f)
        p = p[src]
        n = (
            _unit(np.concatenate(normals))[src]
            if has_normals
            else generate_normals(p, f).astype(np.float64)
        )
    else:
        tex = np.concatenate(uvs)
        n = (
            _unit(np.concatenate(normals))
            if has_normals
            else generate_normals(p, f).astype(np.float64)
        )
    zero = np.linalg.norm(n, axis=1) < 0.5
    if zero.any():  # normals given as zero vectors: fill them in
        n[zero] = generate_normals(p, f)[zero]
    t = generate_tangents(p, n, tex, f)
    return _mesh(path.stem, p, n, t, tex, f).validate(path)


def get_mesh(spec: str | os.PathLike[str], uv: Literal["file", "box"] = "file") -> Mesh:
    """A built-in mesh by name ('plane', 'sphere', 'torus-knot') or a mesh file by path."""
    if isinstance(spec, str) and spec in BUILTIN_MESHES:
        return builtin(spec)
    path = Path(spec)
    if not path.exists() and path.suffix.lower() not in MESH_SUFFIXES:
        raise BtfquiltError(
            f"{str(spec)!r} is neither a built-in mesh ({', '.join(BUILTIN_MESHES)}) nor a file",
            field="mesh",
        )
    return load_mesh(path, uv=uv)
