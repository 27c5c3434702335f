"""Environment lighting in the viewer, in headless Chromium: the page builds the environment's
table as ``EnvironmentTable.build`` does (both decode forms), lights the default view by the
studio so that nothing on the object is black, follows the picker, the rotation, the
background and dropped .hdr maps, and draws the headless renderer's frame."""

from __future__ import annotations

import base64
import importlib.util
import json
import warnings
from pathlib import Path

import numpy as np
import pytest
from PIL import Image
from tolerances import GOLDEN_MEAN, GOLDEN_P99, assert_close

from btfquilt.compress import save_bundle
from btfquilt.errors import BtfquiltWarning
from btfquilt.render.camera import Camera, PointLight
from btfquilt.render.environment import (
    Environment,
    EnvironmentTable,
    builtin_environment,
    load_environment,
)
from btfquilt.render.material import REALTIME_COMPONENTS, RenderMaterial
from btfquilt.render.mesh import builtin
from btfquilt.render.renderer import Renderer
from btfquilt.viewer.package import env_map
from btfquilt.viewer.site import load_inputs, write_package_of

from .kit import VIEWPORT, drop, open_page, wait_until

SIZE = (VIEWPORT["width"], VIEWPORT["height"])
BACKGROUND = np.array([15, 15, 18])  # the clear colour (0.06, 0.06, 0.07) as bytes
CAMERA = Camera.orbit(-40.0, 20.0, 3.2)
LIGHT = PointLight((0.5, 1.5, 0.8), 3.0)
_spec = importlib.util.spec_from_file_location(
    "iowriters", Path(__file__).parents[1] / "io" / "iowriters.py"
)
assert _spec is not None and _spec.loader is not None
iowriters = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(iowriters)


@pytest.fixture(scope="module")
def page(browser, server):
    """A page of its own, opened fresh: its first view is the package's default."""
    p = open_page(browser, server.url)
    yield p
    p.page.context.close()


def studio16() -> Environment:
    """The studio as the package holds it (half floats): what the page lights by."""
    return Environment("studio", env_map(builtin_environment("studio")).astype(np.float32))


@pytest.fixture(scope="module")
def pca_table(material):
    mat = RenderMaterial.build(material.model, material.qmap, components=REALTIME_COMPONENTS)
    return mat, EnvironmentTable.build(studio16(), mat)


def page_table(p, name: str) -> dict:
    t = p.page.evaluate("n => window.btfquilt.environmentTable(n)", name)
    t["atlas"] = np.frombuffer(base64.b64decode(t["atlas"]), np.uint8).reshape(
        t["depth"], t["height"], t["width"], 4
    )
    return t


def assert_same_table(got: dict, want: EnvironmentTable) -> None:
    """The same 8-bit values within 1 level (a value on a rounding tie), the same dequantization
    within float32 rounding."""
    atlas = want.texture.levels[0]
    assert got["atlas"].shape == atlas.shape
    d = np.abs(got["atlas"].astype(int) - atlas)
    assert d.max() <= 1 and (d > 0).mean() < 1e-3, (d.max(), (d > 0).mean())
    for key, name in (("offset", "u_env_offset"), ("scale", "u_env_scale")):
        u = want.uniforms[name]
        assert_close(np.reshape(got[key], u.shape), u, "float32_sums", scale=np.abs(u).max())


def pixels(p) -> np.ndarray:
    return p.pixels()


def covered(img: np.ndarray) -> np.ndarray:
    return np.abs(img.astype(int) - BACKGROUND).sum(-1) > 3


def test_the_default_view_is_lit_by_the_studio_and_a_light_nothing_black(page):
    s = page.state()
    assert s["env"] == "studio" and len(s["lights"]) == 1 and not s["background"]
    assert page.page.input_value("#env") == "studio"
    for mesh in ("plane", "sphere"):
        page.state(mesh=mesh, panel=False)
        img = pixels(page)
        obj = covered(img)
        assert obj.mean() > 0.05
        assert (img[obj].max(axis=1) == 0).sum() == 0, mesh
    # The light behind the sphere: the environment still shows the side it leaves, no fill.
    eye = np.asarray(page.state()["camera"]["eye"])
    page.state(lights=[{"position": (-3 * eye / np.linalg.norm(eye)).tolist(), "intensity": 10}])
    img = pixels(page)
    obj = covered(img)
    assert (img[obj].max(axis=1) == 0).mean() == 0 and img[obj].mean() > 20
    assert page.page.text_content("#status-notice") == ""  # the environment reaches it
    assert page.errors() == [], page.messages


def test_the_table_is_pythons_for_the_texel_pca_form(page, pca_table):
    _, want = pca_table
    got = page_table(page, "studio")
    assert got["tiles"] == want.info["tiles"]
    assert_same_table(got, want)


def test_the_table_is_pythons_for_the_per_view_form(page, models, tmp_path):
    """The paper's form, built by the page's module from that package's files."""
    save_bundle(models["paper"], tmp_path / "paper.btfc")
    with warnings.catch_warnings():  # no Quilting Map: the raw sample
        warnings.simplefilter("ignore", BtfquiltWarning)
        inputs = load_inputs(tmp_path / "paper.btfc")
    (tmp_path / "package").mkdir()
    doc = write_package_of(tmp_path / "package", inputs)
    sky = np.fromfile(tmp_path / "package" / "env-sky.bin", "<f2").astype(np.float32)
    got = page.page.evaluate(
        """async ([spec, defines, sky]) => {
          const m = await import("./app/environment.js");
          const t = m.buildTable(Float32Array.from(sky), spec, defines, null);
          let s = "";
          for (let i = 0; i < t.atlas.length; i += 0x8000) {
            s += String.fromCharCode.apply(null, t.atlas.subarray(i, i + 0x8000));
          }
          const flat = (a) => Array.from(a);
          return {atlas: btoa(s), width: t.width, height: t.height, depth: t.depth,
                  offset: flat(t.offset), scale: flat(t.scale)};
        }""",
        [doc["environment"], doc["defines"], sky.tolist()],
    )
    got["atlas"] = np.frombuffer(base64.b64decode(got["atlas"]), np.uint8).reshape(
        got["depth"], got["height"], got["width"], 4
    )
    mat = RenderMaterial.build(models["paper"], None, components=REALTIME_COMPONENTS)
    want = EnvironmentTable.build(Environment("sky", sky.reshape(64, 128, 3)), mat)
    assert_same_table(got, want)


def test_the_environment_frame_is_the_headless_renderers(page, pca_table, material, gl_ctx,
                                                         tmp_path):  # fmt: skip
    mat, table = pca_table
    frames = {}
    with Renderer(mat, SIZE, gl_ctx) as r:
        for rotation in (0.0, 130.0):
            page.state(
                mesh="sphere", env="studio", envRotation=rotation, envIntensity=1.0,
                background=False, exposure=1.0, tonemap="aces", filter="full", overlay="none",
                uvScale=2.0, rawSample=False, dense=False, panel=False,
                camera={"eye": list(CAMERA.eye), "target": list(CAMERA.target),
                        "fov": CAMERA.fov_y},
                lights=[{"position": list(LIGHT.position), "intensity": LIGHT.intensity}],
            )  # fmt: skip
            got = frames[rotation] = pixels(page)
            r.set_environment(table, rotation)
            want = r.render(builtin("sphere"), CAMERA, [LIGHT], uv_scale=2.0)
            d = np.abs(got.astype(int) - want)
            if d.mean() > GOLDEN_MEAN or np.percentile(d, 99) > GOLDEN_P99:
                Image.fromarray(np.concatenate([got, want], axis=1)).save(tmp_path / "env.png")
            assert d.mean() <= GOLDEN_MEAN and np.percentile(d, 99) <= GOLDEN_P99, (
                rotation, d.mean(), np.percentile(d, 99), tmp_path)  # fmt: skip
    assert np.abs(frames[0.0].astype(int) - frames[130.0]).mean() > 0.5  # it turned
    # Twice the light at half the exposure: the same frame (the table scales linearly).
    page.state(
        envIntensity=2.0,
        exposure=0.5,
        envRotation=0.0,
        lights=[{"position": list(LIGHT.position), "intensity": 2 * LIGHT.intensity}],
    )
    d = np.abs(pixels(page).astype(int) - frames[0.0])
    assert d.mean() <= GOLDEN_MEAN and np.percentile(d, 99) <= GOLDEN_P99


def test_the_picker_rotation_and_background_change_the_frame(page):
    page.state(mesh="sphere", env="studio", envRotation=0.0, background=False, panel=True,
               exposure=1.0)  # fmt: skip
    before = pixels(page)
    page.page.select_option("#env", "sky")
    sky = pixels(page)
    assert page.state()["env"] == "sky"
    assert np.abs(sky.astype(int) - before).mean() > 0.5
    page.page.locator("#env-rotation").fill("90")
    turned = pixels(page)
    assert page.state()["envRotation"] == 90
    assert np.abs(turned.astype(int) - sky).mean() > 0.5
    page.page.check("#env-background")
    behind = pixels(page)
    corner = behind[:40, :40].reshape(-1, 3)  # outside the sphere
    assert np.abs(corner.astype(int) - BACKGROUND).sum(-1).min() > 3
    assert behind[: SIZE[1] // 3].std() > 1  # the map, not one colour
    page.page.uncheck("#env-background")
    page.page.select_option("#env", "none")
    assert page.page.is_disabled("#env-rotation")
    page.state(dense=True, env="studio")
    assert page.page.is_visible("#env-note")  # the dense sample is not lit by it
    page.state(dense=False)
    assert page.page.is_hidden("#env-note") and page.errors() == [], page.messages


def test_a_dropped_hdr_lights_the_material_and_a_bad_one_is_refused(page, tmp_path):
    rng = np.random.default_rng(5)
    pixels_ = rng.uniform(0, 4, (128, 256, 3)) * np.linspace(2, 0.1, 128)[:, None, None]
    for rle, orientation in ((True, "-Y +X"), (False, "+Y -X")):
        data = iowriters.hdr_bytes(pixels_, rle=rle, orientation=orientation, exposure=2.0)
        path = tmp_path / "room.hdr"
        path.write_bytes(data)
        got = page.page.evaluate(
            """async (data) => {
              const m = await import("./app/environment.js");
              const full = m.decodeHdr(Uint8Array.from(atob(data), (c) => c.charCodeAt(0)));
              return Array.from(m.downsample(full, 128, 64));
            }""",
            base64.b64encode(data).decode(),
        )
        want = load_environment(path).downsampled()
        assert_close(np.reshape(got, want.shape), want, "float32")
    page.state(mesh="sphere", env="studio", background=False, panel=False)
    before = pixels(page)
    drop(page.page, "room.hdr", data)
    wait_until(page.page, "window.btfquilt.getState().env === 'file-1'")
    assert np.abs(pixels(page).astype(int) - before).mean() > 0.5
    assert "room.hdr (file)" in page.page.text_content("#env")
    for name, bad, says in (
        ("wide.hdr", iowriters.hdr_bytes(np.ones((20, 30, 3))), "width twice the height"),
        ("cut.hdr", data[: len(data) // 2], "truncated"),
        ("map.exr", b"v/1\x01", "btfquilt view or export --env"),
    ):
        drop(page.page, name, bad)
        wait_until(page.page, "!document.getElementById('error').hidden")
        text = page.page.text_content("#error")
        assert name in text and says in text, text
        page.page.click("#error-close")
    assert page.state()["env"] == "file-1" and page.errors() == [], page.messages


def test_the_environment_round_trips_through_the_url(page, browser, server):
    page.state(env="sky", envRotation=33.5, envIntensity=2.5, background=True)
    wait_until(page.page, "location.hash.includes('33.5')", timeout=5)
    hash_ = page.page.evaluate("location.hash")
    other = open_page(browser, server.url + hash_)
    try:
        got = other.state()
        assert (got["env"], got["envRotation"], got["envIntensity"], got["background"]) == (
            "sky", 33.5, 2.5, True)  # fmt: skip
        bad = json.dumps({"env": "file-3"})
        other.page.evaluate(f"location.hash = {json.dumps('#view=' + bad)}")
        wait_until(other.page, "!document.getElementById('error').hidden")
        assert "env file-3" in other.page.text_content("#error")
    finally:
        other.page.context.close()
