"""Cameras and lights: matrices in OpenGL's conventions, orbits, command-line strings."""

import numpy as np
import pytest
from tolerances import assert_close

from btfquilt.errors import BtfquiltError
from btfquilt.render.camera import (
    Camera,
    PointLight,
    gl_bytes,
    look_at,
    orbit_light,
    parse_camera,
    parse_light,
    perspective,
)


def _apply(m, p):
    h = m @ np.append(np.asarray(p, dtype=np.float64), 1.0)
    return h[:3] / h[3]


def test_look_at_identity():
    assert_close(look_at((0, 0, 0), (0, 0, -1)), np.eye(4), "float64")


def test_look_at_maps_the_target_in_front():
    eye, target = np.array([1.0, 2.0, 3.0]), np.array([-0.5, 0.25, 0.0])
    v = look_at(eye, target, up=(0, 1, 0))
    assert_close(_apply(v, eye), 0.0, "geometry")
    assert_close(_apply(v, target), [0, 0, -np.linalg.norm(target - eye)], "geometry")
    r = v[:3, :3]
    assert_close(r @ r.T, np.eye(3), "geometry")
    assert_close(np.linalg.det(r), 1.0, "float64")  # right-handed, no mirror
    # world up appears up, and world +x of a camera on +z looking at the origin is to the right
    assert (r @ [0, 1, 0])[1] > 0
    v2 = look_at((0, 0, 5), (0, 0, 0))
    assert_close(v2[:3, :3] @ [1, 0, 0], [1, 0, 0], "geometry")


def test_perspective_maps_near_and_far():
    near, far, fov, aspect = 0.1, 50.0, 60.0, 1.5
    p = perspective(fov, aspect, near, far)
    assert_close(_apply(p, (0, 0, -near))[2], -1.0, "float64")
    assert_close(_apply(p, (0, 0, -far))[2], 1.0, "float64")
    y = np.tan(np.radians(fov / 2))  # the top of the frustum at distance 1
    assert_close(_apply(p, (0, y, -1)), [0, 1, _apply(p, (0, 0, -1))[2]], "geometry")
    assert_close(_apply(p, (y * aspect, 0, -1))[0], 1.0, "float64")
    # a point at the near plane behind the camera has w < 0 (clipped)
    assert (p @ [0, 0, 1, 1])[3] < 0


def test_gl_bytes_are_column_major():
    m = np.arange(16, dtype=np.float64).reshape(4, 4)
    cols = np.frombuffer(gl_bytes(m), dtype=np.float32).reshape(4, 4)  # row k = column k
    np.testing.assert_array_equal(cols, m.T)
    np.testing.assert_array_equal(
        np.frombuffer(np.asfortranarray(m, dtype=np.float32).tobytes(order="F"), np.float32),
        cols.reshape(-1),
    )


def test_orbit_geometry():
    c = Camera.orbit(0, 0, 3)
    assert_close(c.eye, [0, 0, 3], "geometry")
    assert_close(c.view_matrix(), look_at((0, 0, 3), (0, 0, 0)), "float64")
    assert_close(Camera.orbit(90, 0, 2).eye, [2, 0, 0], "geometry")
    assert_close(Camera.orbit(-90, 0, 2).eye, [-2, 0, 0], "geometry")
    c = Camera.orbit(30, 45, 4, target=(1, 2, 3), fov_y=25)
    eye, target = np.array(c.eye), np.array(c.target)
    assert_close(np.linalg.norm(eye - target), 4.0, "float64")
    d = (eye - target) / 4
    assert_close(np.degrees(np.arcsin(d[1])), 45.0, "float64")
    assert_close(np.degrees(np.arctan2(d[0], d[2])), 30.0, "float64")
    assert c.fov_y == 25.0
    vp = c.view_projection(16 / 9)
    assert_close(vp, c.projection_matrix(16 / 9) @ c.view_matrix(), "float64")
    ndc = _apply(vp, target)
    assert_close(ndc[:2], 0.0, "geometry")
    assert -1 < ndc[2] < 1
    assert isinstance(hash(c), int) and c == Camera.orbit(30, 45, 4, target=(1, 2, 3), fov_y=25)


def test_parse_camera():
    assert parse_camera("orbit:30,20,4") == Camera.orbit(30, 20, 4)
    c = parse_camera(" orbit:0, 10, 2.5 ; fov=30; target=0,1,0 ")
    assert c == Camera.orbit(0, 10, 2.5, target=(0, 1, 0), fov_y=30)
    c = parse_camera("eye=1,2,3;target=0,1,0;up=0,0,1;fov=55;near=0.5;far=20")
    assert c == Camera((1, 2, 3), (0, 1, 0), (0, 0, 1), fov_y=55, near=0.5, far=20)
    assert parse_camera("eye=0,0,5").target == (0.0, 0.0, 0.0)


@pytest.mark.parametrize(
    "spec",
    [
        "",
        "orbit",
        "orbit:1,2",
        "orbit:a,b,c",
        "orbit:0,90,3",
        "orbit:0,0,-1",
        "orbit:0,0,3;up=0,0,1",
        "orbit:0,0,3;fov=200",
        "orbit:0,0,3;fov=nan",
        "eye=1,2",
        "eye=0,0,0",
        "eye=0,3,0",
        "eye=1,2,3;bogus=1",
        "eye=1,2,3;target=1,2",
        "eye=1,2,3;fov=30;fov=40",
        "eye=1,2,3;near=2;far=1",
        "look=1,2,3",
    ],
)
def test_parse_camera_errors(spec):
    with pytest.raises(BtfquiltError, match=r"^camera: ") as e:
        parse_camera(spec)
    assert e.value.field == "camera"


def test_point_light():
    light = PointLight((1, 2, 3))
    assert light.intensity == 1.0 and light.color == (1.0, 1.0, 1.0)
    assert_close(PointLight((0, 0, 0), 2.0, (1, 0.5, 0)).radiant, [2, 1, 0], "float64")
    with pytest.raises(BtfquiltError, match=r"^light: intensity"):
        PointLight((0, 0, 0), -1.0)
    with pytest.raises(BtfquiltError, match=r"^light: color"):
        PointLight((0, 0, 0), 1.0, (1, -1, 0))
    with pytest.raises(BtfquiltError, match=r"^light: position"):
        PointLight((0, np.inf, 0))


def test_parse_light():
    assert parse_light("1,2,3") == PointLight((1, 2, 3), 14.0)  # irradiance 1 at the origin
    assert parse_light("1,2,3:5") == PointLight((1, 2, 3), 5.0)
    assert parse_light("1,2,3:5:1,0.5,0.2") == PointLight((1, 2, 3), 5.0, (1, 0.5, 0.2))
    assert parse_light("1,2,3:1,0,0") == PointLight((1, 2, 3), 14.0, (1, 0, 0))


@pytest.mark.parametrize(
    "spec", ["", "1,2", "1,2,3:-1", "1,2,3:x", "1,2,3:1:1,2", "1:2:3:4", "1,2,3:1:-1,0,0", "a,b,c"]
)
def test_parse_light_errors(spec):
    with pytest.raises(BtfquiltError, match=r"^light: ") as e:
        parse_light(spec)
    assert e.value.field == "light"


def test_orbit_light():
    assert_close(orbit_light(0.0, 2.0, 1.5), [0, 1.5, 2], "geometry")
    assert_close(orbit_light(0.25, 2.0, 1.5), [2, 1.5, 0], "geometry")
    path = orbit_light(np.linspace(0, 1, 9), 3.0, -1.0)
    assert path.shape == (9, 3)
    assert_close(np.hypot(path[:, 0], path[:, 2]), 3.0, "float64")
    assert_close(path[:, 1], -1.0, "float64")
    assert_close(path[0], path[-1], "geometry")
