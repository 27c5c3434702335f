"""Environment lighting through the light coefficients: GL against its CPU mirror, the
coefficient path against the dense BTF lit by the environment (an independent reference) and
against the model lit exactly, and the properties the physics demands (a uniform environment,
light from below the surface, turning the environment, adding point lights)."""

from __future__ import annotations

import numpy as np
import pytest
from tolerances import (
    ENV_LAMBERT,
    ENV_VS_DENSE_REL_RMS,
    ENV_VS_MODEL_REL_RMS,
    GL_VS_CPU_ENV,
)

from btfquilt.btf import BTF
from btfquilt.compress import CompressionConfig, compress, preset
from btfquilt.directions import ubo2003
from btfquilt.errors import BtfquiltError
from btfquilt.render import reference
from btfquilt.render.camera import Camera, PointLight
from btfquilt.render.environment import (
    Environment,
    EnvironmentTable,
    builtin_environment,
    frame_angles,
    frame_matrices,
    load_environment,
    resolve_environment,
)
from btfquilt.render.material import RenderMaterial
from btfquilt.render.mesh import plane, sphere
from btfquilt.render.reference import Taps
from btfquilt.render.renderer import Renderer
from btfquilt.sample import sample_material

CAMERA = Camera.orbit(20.0, 50.0, 2.6)


def _rel(a, b):
    return float(np.sqrt(np.mean((a - b) ** 2) / np.mean(b**2)))


@pytest.fixture(scope="module")
def studio():
    return builtin_environment("studio")


@pytest.fixture(scope="module")
def forms(models, beetle16):
    """Every decode form: the paper's (per view, SH), texel PCA (balanced: HSH, sRGB transfer),
    and per view with HSH."""
    hsh = compress(beetle16, CompressionConfig(basis="hsh", light_order=4), progress=False)
    return {
        "paper": RenderMaterial.build(models["paper"]),
        "balanced": RenderMaterial.build(models["balanced"]),
        "hsh": RenderMaterial.build(hsh),
    }


def gbuffer(r: Renderer, mesh, camera=CAMERA, **kw):
    """The fragment inputs per covered pixel: st, lod, view vector, the frame's angles."""
    st = r.render(mesh, camera, [], output="st", **kw)
    view = r.render(mesh, camera, [], output="view", **kw)
    angles = r.render(mesh, camera, [], output="env", **kw)
    cov = view[..., 3] > 0
    lod = np.log2(np.maximum(st[cov][:, 2], st[cov][:, 3]))
    return cov, st[cov][:, :2], lod, view[cov][:, :3], angles[cov][:, :3]


@pytest.mark.parametrize("form", ["paper", "balanced", "hsh"])
def test_gl_matches_the_cpu_mirror(gl_ctx, forms, studio, form):
    mat = forms[form]
    table = EnvironmentTable.build(studio, mat)
    with Renderer(mat, (64, 64), gl_ctx) as r:
        r.set_environment(table, 30.0)
        cov, st, lod, view, angles = gbuffer(r, sphere())
        gl = r.render(sphere(), CAMERA, [], output="linear")[cov][:, :3]
    none = np.zeros((len(st), 0, 3))
    cpu = reference.radiance(mat, st, lod, view, none, np.zeros((0, 3)), env=(table, angles))
    assert cov.sum() > 1500 and cpu.max() > 0.005
    d = gl - cpu
    assert np.sqrt(np.mean(d**2) / np.mean(cpu**2)) < GL_VS_CPU_ENV["rel_rms"]
    assert np.abs(d).max() < GL_VS_CPU_ENV["rel_max"] * cpu.max()


def _plane_points(r: Renderer, step: int = 3):
    cov, st, _, view, angles = gbuffer(r, plane(), filter="nearest")
    gl = r.render(plane(), CAMERA, [], output="linear", filter="nearest")[cov][:, :3]
    return st[::step], view[::step], angles[::step], gl[::step]


@pytest.mark.slow
@pytest.mark.parametrize("material", ["pebbles", "weave", "leather", "beetle"])
def test_the_coefficient_path_is_near_the_dense_btf_lit_alike(gl_ctx, beetle16, material):
    btf = (
        beetle16
        if material == "beetle"
        else sample_material(material, 16, ubo2003(), progress=False, supersample=1)
    )
    mat = RenderMaterial.build(compress(btf, preset("paper"), progress=False))
    with Renderer(mat, (48, 48), gl_ctx) as r:
        for name, tol in ENV_VS_DENSE_REL_RMS[material].items():
            env = builtin_environment(name)
            r.set_environment(EnvironmentTable.build(env, mat), 30.0)
            st, view, angles, gl = _plane_points(r)
            truth = reference.environment_ground_truth(btf, None, st, view, env, angles)
            assert truth.max() > 0
            assert _rel(gl, truth) < tol, (material, name, _rel(gl, truth))


def test_the_table_lights_as_the_model_lit_exactly(gl_ctx, forms, studio):
    """The texel PCA fitted in the sRGB transfer domain (its light coefficients in linear
    radiance fitted per view sample over the sample's texels): the table against the model's
    own decode at every pixel of the map above the surface."""
    mat = forms["balanced"]
    with Renderer(mat, (40, 40), gl_ctx) as r:
        r.set_environment(EnvironmentTable.build(studio, mat), 30.0)
        st, view, angles, gl = _plane_points(r, 12)
    data = Taps.at(mat, st, np.full(len(st), -5.0), "nearest").data(mat)
    exact = reference.evaluate_env_exactly(mat, data, view, studio, angles)
    assert _rel(gl, exact) < ENV_VS_MODEL_REL_RMS


def _lambertian(rho: float = 0.5) -> BTF:
    d = ubo2003()
    cos = np.maximum(d.vectors[:, 2], 0.0)
    data = np.broadcast_to((rho * cos / np.pi)[None, :, None, None, None], (81, 81, 4, 4, 3))
    return BTF(np.ascontiguousarray(data, dtype=np.float32), d, d, "lambert")


def test_a_uniform_environment_gives_the_solid_angle_weighted_sum(gl_ctx):
    white = builtin_environment("white")  # radiance 1 / pi: irradiance 1 facing up
    radiance = float(white.radiance.mean())
    angles = np.array([[0.0, 0.0, 0.0], [0.8, 1.0, 2.0]])
    st, view = np.zeros((2, 2)), np.array([[0.0, 0.0, 1.0], [0.3, 0.2, 0.9]])
    d = ubo2003()
    ones = BTF(np.ones((81, 81, 4, 4, 3), np.float32), d, d, "ones")
    got = reference.environment_ground_truth(ones, None, st, view, white, angles)
    # The weights' sum: the hemisphere's solid angle, less what the cosine carried on below the
    # lowest ring takes away there.
    lowest = np.cos(d.theta.max())
    solid = 2 * np.pi * (1 - lowest) + np.pi * lowest  # above the ring; cos / cos_ring below
    np.testing.assert_allclose(got, solid * radiance, rtol=1e-3)
    lambert = _lambertian(0.5)
    truth = reference.environment_ground_truth(lambert, None, st, view, white, angles)
    np.testing.assert_allclose(truth, 0.5 * radiance, rtol=ENV_LAMBERT)  # rho/pi times pi L
    mat = RenderMaterial.build(compress(lambert, preset("paper"), progress=False))
    with Renderer(mat, (32, 32), gl_ctx) as r:
        r.set_environment(EnvironmentTable.build(white, mat))
        _, _, _, gl = _plane_points(r, 1)
    np.testing.assert_allclose(gl, 0.5 * radiance, rtol=ENV_LAMBERT)


def _half_lit(upper: bool) -> Environment:
    """Radiance 1 over the upper (rows 0 to 31: row 0 looks up) or the lower half of the map."""
    rad = np.zeros((64, 128, 3), np.float32)
    rad[slice(0, 32) if upper else slice(32, 64)] = 1.0
    return Environment("half", rad)


@pytest.mark.parametrize("form", ["paper", "balanced"])
def test_light_from_below_the_surface_gives_black(gl_ctx, forms, beetle16, form):
    mat = forms[form]
    with Renderer(mat, (32, 32), gl_ctx) as r:
        r.set_environment(EnvironmentTable.build(_half_lit(upper=True), mat))
        lit = _plane_points(r, 1)[3]
        r.set_environment(EnvironmentTable.build(_half_lit(upper=False), mat))
        st, view, angles, below = _plane_points(r, 1)
    assert lit.max() > 0.01  # the same light from above does light it
    assert np.abs(below).max() < 1e-6 * lit.max()
    if form == "paper":
        dense = reference.environment_ground_truth(
            beetle16, None, st, view, _half_lit(False), angles
        )
        assert np.all(dense == 0)


def test_turning_the_environment_is_turning_the_sample(gl_ctx, forms, studio):
    """The plane, its texture and the camera turned by a about +y under the environment, or
    the environment turned by -a: the same frame (to the table's interpolation)."""
    mat = forms["paper"]
    a = 50.0
    rad = np.radians(a)
    turn = np.eye(4)
    turn[:3, :3] = [[np.cos(rad), 0, np.sin(rad)], [0, 1, 0], [-np.sin(rad), 0, np.cos(rad)]]
    with Renderer(mat, (64, 64), gl_ctx) as r:
        table = EnvironmentTable.build(studio, mat)
        r.set_environment(table, 0.0)
        turned = r.render(plane(), Camera.orbit(20.0 + a, 50.0, 2.6), [], output="linear",
                          model=turn)  # fmt: skip
        r.set_environment(table, -a)
        still = r.render(plane(), CAMERA, [], output="linear")
    cov = (turned[..., 3] > 0) & (still[..., 3] > 0)
    assert cov.sum() > 1000
    assert _rel(turned[cov][:, :3], still[cov][:, :3]) < GL_VS_CPU_ENV["rel_rms"]


def test_point_lights_and_the_environment_add(gl_ctx, forms, studio):
    mat = forms["balanced"]
    light = PointLight((0.5, 1.5, 0.8), 3.0)
    with Renderer(mat, (48, 48), gl_ctx) as r:
        alone = r.render(sphere(), CAMERA, [light], output="linear")
        r.set_environment(EnvironmentTable.build(studio, mat), 10.0)
        env = r.render(sphere(), CAMERA, [], output="linear")
        both = r.render(sphere(), CAMERA, [light], output="linear")
    assert env[..., :3].max() > 0 and alone[..., :3].max() > 0
    np.testing.assert_allclose(both[..., :3], env[..., :3] + alone[..., :3], rtol=1e-5, atol=1e-7)


def test_the_built_in_environments_give_irradiance_1_facing_up():
    for name in ("studio", "sky", "white"):
        e = builtin_environment(name).irradiance()
        np.testing.assert_allclose(e.mean(), 1.0, rtol=1e-6)
        assert builtin_environment(name).irradiance((0.0, -1.0, 0.0)).mean() < 0.05 or (
            name == "white"
        )


def test_bad_environments_are_refused_with_the_file_named(tmp_path):
    with pytest.raises(BtfquiltError, match=r"did you mean 'studio'\?"):
        resolve_environment("studi")
    bad = tmp_path / "bad.hdr"
    bad.write_bytes(b"not an hdr at all")
    with pytest.raises(BtfquiltError, match=r"bad\.hdr"):
        load_environment(bad)
    with pytest.raises(BtfquiltError, match="expected an equirectangular"):
        load_environment(tmp_path / "sky.png")
    square = tmp_path / "square.hdr"
    square.write_bytes(b"#?RADIANCE\nFORMAT=32-bit_rle_rgbe\n\n-Y 4 +X 4\n" + bytes(64))
    with pytest.raises(BtfquiltError, match="width twice the height"):
        load_environment(square)
    with pytest.raises(BtfquiltError, match="non-negative"):
        Environment("x", np.full((2, 4, 3), -1.0, np.float32))


def test_a_radiance_hdr_map_lights_as_its_pixels_say(tmp_path):
    """A flat RGBE map of a constant: read back as that radiance."""
    rows, cols = 8, 16
    pixel = bytes([128, 128, 128, 129])  # (128 + 0.5) * 2^(129 - 136) = 1.00390625
    head = f"#?RADIANCE\nFORMAT=32-bit_rle_rgbe\n\n-Y {rows} +X {cols}\n".encode()
    path = tmp_path / "grey.hdr"
    path.write_bytes(head + pixel * rows * cols)
    env = load_environment(path)
    assert env.radiance.shape == (rows, cols, 3)
    np.testing.assert_allclose(env.radiance, 1.00390625)
    np.testing.assert_allclose(env.irradiance().mean(), np.pi * 1.00390625, rtol=1e-3)


def test_frame_angles_and_matrices_are_inverse():
    """The shader's env_angles (frame_angles, its numpy twin) and the rotation of the table's
    frames (frame_matrices) describe the same frame: columns t, n x t, n."""
    rng = np.random.default_rng(5)
    n = rng.normal(size=(50, 3))
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    t = np.cross(n, rng.normal(size=(50, 3)))
    t /= np.linalg.norm(t, axis=1, keepdims=True)
    rot = frame_matrices(frame_angles(n, t))
    np.testing.assert_allclose(rot[:, :, 2], n, atol=1e-12)
    np.testing.assert_allclose(rot[:, :, 0], t, atol=1e-12)
    np.testing.assert_allclose(rot[:, :, 1], np.cross(n, t), atol=1e-12)
