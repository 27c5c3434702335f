"""The built-in shapes: plane, UV sphere and torus knot, with analytic frames."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from ...errors import BtfquiltError
from ._frames import any_perpendicular, unit
from ._mesh import Mesh, drop_degenerate, mesh_from_arrays

#: Names accepted by :func:`builtin`.
BUILTIN_MESHES = ("plane", "sphere", "torus-knot")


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
    return mesh_from_arrays(name, p, n, t, uv, f).validate()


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
    f = drop_degenerate(p, _grid_indices(rows, cols))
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
        seed = any_perpendicular(t0[None])[0]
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
    r = unit(r - tan * np.einsum("ij,ij->i", r, tan)[:, None])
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
    tan = unit(dc)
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
    tt = unit(dpdu - normal * np.einsum("ijk,ijk->ij", dpdu, normal)[..., None])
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
