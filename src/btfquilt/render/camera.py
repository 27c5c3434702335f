"""Cameras, point lights and their matrices, in OpenGL's conventions.

Matrices are float64 (4, 4) numpy arrays that act on column vectors (``clip = P @ V @ world``),
in a right-handed world with +y up; the camera looks down its -z axis, and the projection maps
the view frustum onto the cube [-1, 1]^3 of normalized device coordinates (near plane to
z = -1, far plane to z = +1). GLSL reads matrices column by column, so upload the transpose of
the C-ordered array: :func:`gl_bytes` gives those bytes (float32), as does
``np.asfortranarray(m, dtype=np.float32).tobytes(order="F")``.

Angles of the orbit are in degrees: the azimuth turns about +y from +z towards +x, the elevation
rises above the x-z plane.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..errors import BtfquiltError

__all__ = [
    "Camera",
    "PointLight",
    "gl_bytes",
    "look_at",
    "orbit_light",
    "orbit_position",
    "parse_camera",
    "parse_light",
    "perspective",
    "unit_irradiance_intensity",
]

Vec3 = tuple[float, float, float]

#: The largest coordinate or colour value of a camera or a light, and the largest intensity:
#: far inside float32 (the shaders' type), so that distances squared and products stay finite.
MAX_COORDINATE = 1e6
MAX_INTENSITY = 1e12


def _vec3(value: ArrayLike, field: str, what: str) -> Vec3:
    a = np.asarray(value, dtype=np.float64)
    if a.shape != (3,) or not np.isfinite(a).all():
        raise BtfquiltError(f"{what}: got {value!r}, expected 3 finite numbers", field=field)
    if np.abs(a).max() > MAX_COORDINATE:
        raise BtfquiltError(
            f"{what}: got {value!r}, expected numbers within +-{MAX_COORDINATE:g}", field=field
        )
    return (float(a[0]), float(a[1]), float(a[2]))


def gl_bytes(m: ArrayLike) -> bytes:
    """The float32 bytes of a matrix in GLSL's column-major order (for ``uniform.write``)."""
    return np.asarray(m, dtype=np.float32).T.tobytes()


def look_at(eye: ArrayLike, target: ArrayLike, up: ArrayLike = (0.0, 1.0, 0.0)) -> NDArray:
    """The view matrix of a camera at ``eye`` looking at ``target`` (``gluLookAt``).

    It maps ``eye`` to the origin, the direction to ``target`` to -z and ``up`` (projected
    orthogonal to that direction) to +y.

    Raises
    ------
    BtfquiltError
        (field 'camera') when ``eye`` equals ``target`` or ``up`` is along the line of sight.
    """
    e = np.array(_vec3(eye, "camera", "eye"))
    f = np.array(_vec3(target, "camera", "target")) - e
    u = np.array(_vec3(up, "camera", "up"))
    d = float(np.linalg.norm(f))
    if d == 0.0:
        raise BtfquiltError("the eye is at the target, expected distinct points", field="camera")
    f /= d
    s = np.cross(f, u)
    ns = float(np.linalg.norm(s))
    if ns < 1e-9 * max(float(np.linalg.norm(u)), 1e-300):
        raise BtfquiltError(
            f"up {tuple(u.tolist())} is along the line of sight, expected another up vector",
            field="camera",
        )
    s /= ns
    u = np.cross(s, f)
    m = np.eye(4)
    m[0, :3], m[1, :3], m[2, :3] = s, u, -f
    m[:3, 3] = -m[:3, :3] @ e
    return m


def perspective(fov_y_deg: float, aspect: float, near: float, far: float) -> NDArray:
    """The perspective projection (``gluPerspective``): near maps to NDC z = -1, far to +1.

    Parameters
    ----------
    fov_y_deg : float
        Vertical field of view in degrees, in (0, 180).
    aspect : float
        Width over height, > 0.
    near, far : float
        Distances of the clipping planes, 0 < near < far.
    """
    if not (0.0 < fov_y_deg < 180.0):
        raise BtfquiltError(f"fov {fov_y_deg!r}: expected degrees in (0, 180)", field="camera")
    if not (aspect > 0.0 and math.isfinite(aspect)):
        raise BtfquiltError(f"aspect {aspect!r}: expected a positive ratio", field="camera")
    if not (0.0 < near < far and math.isfinite(far)):
        raise BtfquiltError(f"near {near!r}, far {far!r}: expected 0 < near < far", field="camera")
    f = 1.0 / math.tan(math.radians(fov_y_deg) / 2.0)
    m = np.zeros((4, 4))
    m[0, 0] = f / aspect
    m[1, 1] = f
    m[2, 2] = (far + near) / (near - far)
    m[2, 3] = 2.0 * far * near / (near - far)
    m[3, 2] = -1.0
    return m


def orbit_position(
    azimuth_deg: ArrayLike, elevation_deg: ArrayLike, distance: ArrayLike
) -> NDArray[np.float64]:
    """Points at ``distance`` from the origin: azimuth about +y from +z towards +x, elevation
    above the x-z plane (degrees). Shape (..., 3) for broadcast inputs."""
    az = np.radians(np.asarray(azimuth_deg, dtype=np.float64))
    el = np.radians(np.asarray(elevation_deg, dtype=np.float64))
    r = np.asarray(distance, dtype=np.float64)
    return np.stack(
        np.broadcast_arrays(
            r * np.cos(el) * np.sin(az), r * np.sin(el), r * np.cos(el) * np.cos(az)
        ),
        axis=-1,
    )


@dataclass(frozen=True)
class Camera:
    """A perspective camera.

    Parameters
    ----------
    eye, target, up : 3 floats
        Where the camera is, the point it looks at, and the world direction that appears up.
    fov_y : float
        Vertical field of view in degrees.
    near, far : float
        Clipping distances.
    """

    eye: Vec3
    target: Vec3
    up: Vec3 = (0.0, 1.0, 0.0)
    fov_y: float = 40.0
    near: float = 0.05
    far: float = 100.0

    def __post_init__(self) -> None:
        for name in ("eye", "target", "up"):
            object.__setattr__(self, name, _vec3(getattr(self, name), "camera", name))
        for name in ("fov_y", "near", "far"):
            object.__setattr__(self, name, float(getattr(self, name)))
        perspective(self.fov_y, 1.0, self.near, self.far)  # checks the numbers
        look_at(self.eye, self.target, self.up)  # checks the geometry

    @classmethod
    def orbit(
        cls,
        azimuth_deg: float,
        elevation_deg: float,
        distance: float,
        target: ArrayLike = (0.0, 0.0, 0.0),
        fov_y: float = 40.0,
        near: float = 0.05,
        far: float = 100.0,
    ) -> Camera:
        """A camera at ``distance`` from ``target``, looking at it, up = +y.

        The azimuth turns about +y from +z towards +x, the elevation (in (-90, 90)) rises above
        the x-z plane; degrees.
        """
        if not (-90.0 < elevation_deg < 90.0):
            raise BtfquiltError(
                f"elevation {elevation_deg!r}: expected degrees in (-90, 90)", field="camera"
            )
        if not (distance > 0.0 and math.isfinite(distance)):
            raise BtfquiltError(f"distance {distance!r}: expected > 0", field="camera")
        t = np.array(_vec3(target, "camera", "target"))
        eye = t + orbit_position(azimuth_deg, elevation_deg, distance)
        return cls(
            eye=_vec3(eye, "camera", "eye"),
            target=_vec3(t, "camera", "target"),
            fov_y=fov_y,
            near=near,
            far=far,
        )

    def view_matrix(self) -> NDArray:
        """World to camera (float64 (4, 4), column vectors)."""
        return look_at(self.eye, self.target, self.up)

    def projection_matrix(self, aspect: float) -> NDArray:
        """Camera to clip space for an image of width / height ``aspect``."""
        return perspective(self.fov_y, aspect, self.near, self.far)

    def view_projection(self, aspect: float) -> NDArray:
        """``projection_matrix(aspect) @ view_matrix()``."""
        return self.projection_matrix(aspect) @ self.view_matrix()


_CAMERA_FORMS = "'orbit:AZ,EL,DIST' or 'eye=X,Y,Z[;target=X,Y,Z][;up=X,Y,Z][;fov=DEG]'"


def _numbers(text: str, count: int, field: str, spec: str, what: str) -> list[float]:
    parts = text.split(",")
    try:
        values = [float(p) for p in parts]
    except ValueError:
        values = []
    if len(values) != count or not all(math.isfinite(v) for v in values):
        raise BtfquiltError(
            f"{spec!r}: {what} {text!r} is not {count} comma-separated number"
            + ("s" if count > 1 else ""),
            field=field,
        )
    return values


def parse_camera(spec: str) -> Camera:
    """A camera from a command-line string.

    Forms: ``orbit:AZ,EL,DIST`` (:meth:`Camera.orbit`, degrees) or
    ``eye=X,Y,Z[;target=X,Y,Z][;up=X,Y,Z][;fov=DEG]``. Either form may add ``;target=X,Y,Z``,
    ``;fov=DEG``, ``;near=D`` and ``;far=D`` (and the second ``;up=``).

    Raises
    ------
    BtfquiltError
        (field 'camera') naming what is wrong and the expected forms.
    """
    items = [s.strip() for s in spec.strip().split(";")]
    head, rest = items[0], items[1:]
    keys: dict[str, str] = {}
    for item in rest:
        key, sep, value = item.partition("=")
        key = key.strip()
        if not sep or key not in ("target", "up", "fov", "near", "far") or key in keys:
            raise BtfquiltError(
                f"{spec!r}: unexpected {item!r}, expected {_CAMERA_FORMS}", field="camera"
            )
        keys[key] = value.strip()

    def number(key: str, default: float) -> float:
        return _numbers(keys[key], 1, "camera", spec, key)[0] if key in keys else default

    def vector(key: str, default: Vec3) -> Vec3:
        if key not in keys:
            return default
        return _vec3(_numbers(keys[key], 3, "camera", spec, key), "camera", key)

    target = vector("target", (0.0, 0.0, 0.0))
    fov, near, far = number("fov", 40.0), number("near", 0.05), number("far", 100.0)
    if head.startswith("orbit:"):
        if "up" in keys:
            raise BtfquiltError(f"{spec!r}: an orbit keeps up = +y", field="camera")
        az, el, dist = _numbers(head[len("orbit:") :], 3, "camera", spec, "orbit")
        return Camera.orbit(az, el, dist, target=target, fov_y=fov, near=near, far=far)
    key, sep, value = head.partition("=")
    if key.strip() != "eye" or not sep:
        raise BtfquiltError(f"{spec!r}: expected {_CAMERA_FORMS}", field="camera")
    eye = _vec3(_numbers(value.strip(), 3, "camera", spec, "eye"), "camera", "eye")
    up = vector("up", (0.0, 1.0, 0.0))
    return Camera(eye=eye, target=target, up=up, fov_y=fov, near=near, far=far)


@dataclass(frozen=True)
class PointLight:
    """A point light: radiant intensity ``intensity * color`` in every direction.

    Parameters
    ----------
    position : 3 floats
        World position.
    intensity : float
        Scale, >= 0 (irradiance at distance d, facing the light, is intensity / d^2 per unit
        colour).
    color : 3 floats
        Linear RGB, each >= 0.
    """

    position: Vec3
    intensity: float = 1.0
    color: Vec3 = (1.0, 1.0, 1.0)

    def __post_init__(self) -> None:
        object.__setattr__(self, "position", _vec3(self.position, "light", "position"))
        color = _vec3(self.color, "light", "color")
        if min(color) < 0.0:
            raise BtfquiltError(f"color {color}: expected values >= 0", field="light")
        object.__setattr__(self, "color", color)
        intensity = float(self.intensity)
        if not (0.0 <= intensity <= MAX_INTENSITY):  # NaN fails too
            raise BtfquiltError(
                f"intensity {intensity!r}: expected 0 to {MAX_INTENSITY:g}", field="light"
            )
        object.__setattr__(self, "intensity", intensity)

    @property
    def radiant(self) -> NDArray[np.float64]:
        """``intensity * color`` (3,), what a shader multiplies by."""
        return self.intensity * np.asarray(self.color, dtype=np.float64)


def unit_irradiance_intensity(position: ArrayLike, centre: ArrayLike) -> float:
    """The intensity of a light at ``position`` that delivers irradiance 1 at ``centre``
    (facing it): the squared distance. Irradiance 1 is the BTF's measured scale (a texel's value
    is its radiance under unit irradiance), so such a light shows the material at that scale.

    Raises
    ------
    BtfquiltError
        (field 'light') when the light is too far for that intensity (over ``MAX_INTENSITY``).
    """
    p, c = _vec3(position, "light", "position"), _vec3(centre, "light", "centre")
    d2 = float(np.sum((np.array(p) - np.array(c)) ** 2))
    if d2 > MAX_INTENSITY:
        raise BtfquiltError(
            f"position {p}: too far from {c} for irradiance 1 there; "
            "give an intensity (X,Y,Z:INTENSITY)",
            field="light",
        )
    return d2


def parse_light(spec: str, centre: ArrayLike = (0.0, 0.0, 0.0)) -> PointLight:
    """A point light from ``X,Y,Z[:INTENSITY][:R,G,B]``, world coordinates (y is up).

    Without an intensity, the light delivers irradiance 1 at ``centre`` (the object's centre)
    wherever it is placed (:func:`unit_irradiance_intensity`); an intensity given is kept.

    Raises
    ------
    BtfquiltError
        (field 'light') naming what is wrong and the expected form.
    """
    form = "expected 'X,Y,Z[:INTENSITY][:R,G,B]'"
    parts = spec.strip().split(":")
    if not 1 <= len(parts) <= 3:
        raise BtfquiltError(f"{spec!r}: {form}", field="light")
    position = _vec3(_numbers(parts[0], 3, "light", spec, "position"), "light", "position")
    intensity: float | None = None
    color = [1.0, 1.0, 1.0]
    if len(parts) == 3:
        intensity = _numbers(parts[1], 1, "light", spec, "intensity")[0]
        color = _numbers(parts[2], 3, "light", spec, "color")
    elif len(parts) == 2:
        if parts[1].count(",") == 2:
            color = _numbers(parts[1], 3, "light", spec, "color")
        else:
            intensity = _numbers(parts[1], 1, "light", spec, "intensity")[0]
    if intensity is None:
        intensity = unit_irradiance_intensity(position, centre)
    return PointLight(position=position, intensity=intensity, color=_vec3(color, "light", "color"))


def orbit_light(t: ArrayLike, radius: float, height: float) -> NDArray[np.float64]:
    """Positions of a light circling the y axis: ``t`` in turns (0 at +z, 1/4 at +x).

    Returns ``(radius sin 2 pi t, height, radius cos 2 pi t)``, shape (3,) for a scalar ``t``,
    (..., 3) for an array.
    """
    a = 2.0 * np.pi * np.asarray(t, dtype=np.float64)
    return np.stack(
        np.broadcast_arrays(radius * np.sin(a), np.full_like(a, height), radius * np.cos(a)),
        axis=-1,
    )
