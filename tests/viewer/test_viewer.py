"""The viewer page in headless Chromium: it loads cleanly, draws what the headless renderer
draws, follows the mouse, and every control changes the image; the exported folder draws the
same from a plain static server."""

from __future__ import annotations

import functools
import http.server
import shutil
import threading
from pathlib import Path

import numpy as np
import pytest
from PIL import Image
from tolerances import GOLDEN_MEAN, GOLDEN_P99, assert_close

from btfquilt.compress.config import compression_ratio, payload_bytes
from btfquilt.errors import BtfquiltError
from btfquilt.render.camera import Camera, PointLight
from btfquilt.render.environment import env_defines
from btfquilt.render.glsl import WEBGL2, shader_source
from btfquilt.render.material import REALTIME_COMPONENTS, RenderMaterial
from btfquilt.render.mesh import builtin
from btfquilt.render.renderer import Renderer

from .kit import PSNR, VIEWPORT, open_page, wait_until

SIZE = (VIEWPORT["width"], VIEWPORT["height"])
CAMERA = Camera.orbit(20.0, 50.0, 2.6)
LIGHT = PointLight((0.5, 1.5, 0.8), 3.0)
TOP = Camera((0.0, 3.0, 0.01), (0.0, 0.0, 0.0), fov_y=45)


def js_camera(c: Camera) -> dict:
    return {"eye": list(c.eye), "target": list(c.target), "fov": c.fov_y}


def js_lights(lights: list[PointLight]) -> list[dict]:
    return [{"position": list(li.position), "intensity": li.intensity, "color": list(li.color)}
            for li in lights]  # fmt: skip


@pytest.fixture(scope="module")
def renderers(material, gl_ctx):
    """Headless renderers of the same material on the map and on the identity map, compressed
    and dense."""
    ctx = gl_ctx
    dense = RenderMaterial.dense(material.btf, material.qmap)
    out = {
        "dense-map": Renderer(dense, SIZE, ctx),
        "dense-raw": Renderer(dense.remapped(None), SIZE, ctx),
        "map": Renderer(
            RenderMaterial.build(material.model, material.qmap, components=REALTIME_COMPONENTS),
            SIZE,
            ctx,
        ),
        "raw": Renderer(
            RenderMaterial.build(material.model, None, components=REALTIME_COMPONENTS), SIZE, ctx
        ),
    }
    yield out
    for r in out.values():
        r.release()


def difference(a: np.ndarray, b: np.ndarray) -> tuple[float, float]:
    d = np.abs(a.astype(np.int16) - b.astype(np.int16))
    return float(d.mean()), float(np.percentile(d, 99))


def reset(viewer, **s):
    """A known state: the plane from above, one light, default settings, no panel, no
    environment and no fill light (the headless renderer has none)."""
    base = {
        "mesh": "plane",
        "env": "none",
        "camera": js_camera(TOP),
        "lights": js_lights([LIGHT]),
        "exposure": 1.0,
        "fill": 0.0,
        "tonemap": "aces",
        "filter": "full",
        "overlay": "none",
        "uvScale": 1.0,
        "rawSample": False,
        "dense": False,
        "orbitLight": False,
        "continuous": False,
        "panel": False,
        "selectedLight": 0,
    }
    return viewer.state(**{**base, **s})


def test_the_page_loads_without_console_errors_on_webgl2(viewer):
    info = viewer.page.evaluate("window.btfquilt.gpuInfo()")
    assert info["version"].startswith("WebGL 2.0"), info
    assert viewer.errors() == [], viewer.messages
    assert viewer.page.evaluate("window.btfquilt.stats.firstFrameMs") > 0


def test_the_canvas_is_not_blank(viewer):
    reset(viewer)
    img = viewer.pixels()
    assert img.shape == (SIZE[1], SIZE[0], 3)
    background = (np.abs(img.astype(int) - [15, 15, 18]).sum(-1) <= 3).mean()
    assert background < 0.7  # the plane covers much of the frame
    assert img.std() > 5 and len(np.unique(img.reshape(-1, 3), axis=0)) > 200


def test_the_shader_sources_are_the_renderers(viewer, material):
    reset(viewer, dense=True)  # the dense form's program is built on first use
    src = viewer.page.evaluate("window.btfquilt.shaderSources()")
    mat = RenderMaterial.build(material.model, material.qmap, components=REALTIME_COMPONENTS)
    defines = {**mat.defines, **env_defines(mat.defines)}  # as the renderer builds them
    assert src["vertex"] == shader_source("btf.vert", defines, WEBGL2)
    assert src["fragment"] == shader_source("btf.frag", defines, WEBGL2)
    d = RenderMaterial.dense(material.btf, material.qmap)
    dense = {**d.defines, **env_defines(d.defines)}
    assert src["dense"]["fragment"] == shader_source("btf.frag", dense, WEBGL2)


CASES = {
    "plane-full": dict(mesh="plane", camera=CAMERA, lights=[LIGHT], filter="full", uv=2.5),
    "torus-knot-bilinear": dict(
        mesh="torus-knot", camera=Camera.orbit(30, 25, 4.0), lights=[LIGHT], filter="bilinear",
        uv=(8.0, 1.0), exposure=2.0, tonemap="reinhard",
    ),
    "sphere-two-lights-seams": dict(
        mesh="sphere", camera=Camera.orbit(-40, 20, 3.2), filter="nearest", uv=2.0,
        lights=[LIGHT, PointLight((-1.5, 0.5, 1.0), 2.0, (1.0, 0.6, 0.3))], overlay="seams",
        tonemap="clip",
    ),
    "plane-raw-sample": dict(mesh="plane", camera=CAMERA, lights=[LIGHT], filter="full", uv=1.5,
                             raw=True),
    "plane-dense": dict(mesh="plane", camera=CAMERA, lights=[LIGHT], filter="full", uv=2.5,
                        dense=True),
    "sphere-dense-raw-sample-two-lights": dict(
        mesh="sphere", camera=Camera.orbit(-40, 20, 3.2), filter="bilinear", uv=1.5, raw=True,
        lights=[LIGHT, PointLight((-1.5, 0.5, 1.0), 2.0, (1.0, 0.6, 0.3))], dense=True,
    ),
}  # fmt: skip


@pytest.mark.parametrize("case", CASES)
def test_a_frame_matches_the_headless_renderer(viewer, renderers, case, tmp_path):
    """Same camera, lights and settings: the browser's frame is the renderer's (ANGLE on the
    same GL gives the identical image here; the golden-image tolerance leaves room for another
    GL's rounding and rasterization)."""
    c = CASES[case]
    uv = np.broadcast_to(np.asarray(c["uv"], dtype=float), (2,))
    reset(
        viewer,
        mesh=c["mesh"],
        camera=js_camera(c["camera"]),
        lights=js_lights(c["lights"]),
        filter=c["filter"],
        uvScale=uv.tolist(),
        exposure=c.get("exposure", 1.0),
        tonemap=c.get("tonemap", "aces"),
        overlay=c.get("overlay", "none"),
        rawSample=c.get("raw", False),
        dense=c.get("dense", False),
    )
    got = viewer.pixels()
    r = renderers[("dense-" if c.get("dense") else "") + ("raw" if c.get("raw") else "map")]
    # The raw sample is tiled at the map's texel size: the UV scale times map / sample size.
    scale = uv * (2.0 if c.get("raw") else 1.0)
    kw = dict(filter=c["filter"], exposure=c.get("exposure", 1.0), overlay=c.get("overlay", "none"),
              tonemap=c.get("tonemap", "aces"), uv_scale=tuple(scale))  # fmt: skip
    want = r.render(builtin(c["mesh"]), c["camera"], c["lights"], **kw)
    mean, p99 = difference(got, want)
    if mean > GOLDEN_MEAN or p99 > GOLDEN_P99:
        Image.fromarray(np.concatenate([got, want], axis=1)).save(tmp_path / "browser-desktop.png")
    assert mean <= GOLDEN_MEAN and p99 <= GOLDEN_P99, (mean, p99, tmp_path)
    if case == "plane-dense":  # and the compressed frame from the dense one
        compressed = renderers["map"].render(builtin(c["mesh"]), c["camera"], c["lights"], **kw)
        mean, p99 = difference(got, compressed)
        assert mean > GOLDEN_MEAN or p99 > GOLDEN_P99
    if case == "plane-full":  # the tolerance tells a light moved by 0.6 apart
        moved = PointLight((1.1, 1.5, 0.8), 3.0)
        other = r.render(builtin(c["mesh"]), c["camera"], [moved], **kw)
        mean, p99 = difference(got, other)
        assert mean > GOLDEN_MEAN or p99 > GOLDEN_P99


def brightness_angle(img: np.ndarray) -> float:
    """Direction (degrees, counter-clockwise from screen right) of the brightness centroid."""
    v = img.astype(float).sum(-1)
    v = np.maximum(v - np.percentile(v, 50), 0)
    rows, cols = np.indices(v.shape)
    cx = (v * (cols - v.shape[1] / 2)).sum() / v.sum()
    cy = (v * (rows - v.shape[0] / 2)).sum() / v.sum()
    return float(np.degrees(np.arctan2(-cy, cx)))


def test_dragging_the_light_with_the_mouse_moves_the_highlight(viewer):
    """Seen from above (+x to the right, -z up on the screen), a low light at +x lights the
    right side; a right-button drag of 180 pixels to the right turns it 90 degrees about the
    object (towards -z) and the light moves to the top of the frame."""
    page = viewer.page
    start = [1.5, 0.6, 0.0]
    reset(viewer, lights=[{"position": start, "intensity": 3.0}], camera=js_camera(TOP))
    before = viewer.pixels()
    assert abs(brightness_angle(before)) < 25
    y = SIZE[1] // 2
    page.mouse.move(60, y)
    page.mouse.down(button="right")
    page.mouse.move(150, y, steps=5)
    page.mouse.move(240, y, steps=5)
    page.mouse.up(button="right")
    light = viewer.state()["lights"][0]["position"]
    assert_close(light, [0.0, 0.6, -1.5], "dragged_light")
    after = viewer.pixels()
    assert abs(brightness_angle(after) - 90) < 25
    # Where the light went the image brightened, where it left it darkened.
    h, w = after.shape[:2]
    top, right = (slice(0, h // 3), slice(None)), (slice(None), slice(2 * w // 3, None))
    assert after[top].mean() > before[top].mean() + 3
    assert after[right].mean() < before[right].mean() - 3
    assert viewer.errors() == [], viewer.messages


def test_dragging_a_light_handle_and_orbiting_the_camera(viewer):
    page = viewer.page
    start = np.array([0.8, 0.6, 0.3])
    reset(viewer, lights=[{"position": start.tolist(), "intensity": 3.0}])
    box = page.locator(".handle").first.bounding_box()
    x, y = box["x"] + box["width"] / 2, box["y"] + box["height"] / 2
    page.mouse.move(x, y)
    page.mouse.down()
    page.mouse.move(x, y - 40, steps=4)  # up: the light rises by 20 degrees
    page.mouse.up()
    pos = np.array(viewer.state()["lights"][0]["position"])
    elevation = np.degrees(np.arcsin(pos[1] / np.linalg.norm(pos)))
    rise = elevation - np.degrees(np.arcsin(0.6 / np.linalg.norm(start)))
    assert_close(rise, 20, "dragged_degrees")
    # A left drag on the canvas orbits the camera (the distance to the target is kept).
    eye0 = np.array(viewer.state(camera=js_camera(CAMERA))["camera"]["eye"])
    page.mouse.move(80, 150)
    page.mouse.down()
    page.mouse.move(130, 150, steps=4)
    page.mouse.up()
    eye1 = np.array(viewer.state()["camera"]["eye"])
    assert np.linalg.norm(eye1 - eye0) > 0.1
    assert_close(np.linalg.norm(eye1), np.linalg.norm(eye0), "float64")
    page.mouse.move(80, 150)
    page.mouse.wheel(0, 300)  # zoom out
    far = np.linalg.norm(eye1) * 1.2
    wait_until(page, f"Math.hypot(...window.btfquilt.getState().camera.eye) > {far}")


def set_input(page, selector: str, value: str) -> None:
    """Set a range or colour input as the user does (the page listens to 'input')."""
    page.locator(selector).fill(value)


CONTROLS = {
    "quilting-map overlay": lambda p: p.check("#overlay-qmap"),
    "seam map": lambda p: p.check("#overlay-seams"),
    "raw sample": lambda p: p.check("#raw-sample"),
    "dense sample": lambda p: (
        p.check("#dense-sample"),
        wait_until(p, "window.btfquilt.getState().dense"),
    ),
    "filter": lambda p: p.select_option("#filter", "nearest"),
    "tone map": lambda p: p.select_option("#tonemap", "clip"),
    "exposure": lambda p: set_input(p, "#exposure", "1.5"),
    "uv scale": lambda p: set_input(p, "#uv-scale", "3"),
    "mesh": lambda p: p.select_option("#mesh", "sphere"),
    "add a light": lambda p: p.click("#light-add"),
    "light intensity": lambda p: set_input(p, "#light-intensity", "0.5"),
    "light colour": lambda p: set_input(p, "#light-color", "#ff4020"),
    "orbit light": lambda p: (p.check("#orbit-light"), p.wait_for_timeout(400)),
    "reset view": lambda p: p.click("#reset-view"),
}


@pytest.mark.parametrize("control", CONTROLS)
def test_every_control_changes_the_image(viewer, control):
    least = 0.5
    if control == "filter":  # magnified texels: nearest shows the blocks bilinear smooths
        reset(viewer, panel=True, uvScale=1.0, camera=js_camera(Camera.orbit(10, 60, 0.6)),
              exposure=4.0)  # fmt: skip
        least = 0.2  # a difference at the texel edges only
    else:
        reset(viewer, panel=True, uvScale=4.0, camera=js_camera(Camera.orbit(10, 40, 3.0)))
    before = viewer.pixels()
    CONTROLS[control](viewer.page)
    viewer.page.evaluate("window.btfquilt.setState({orbitLight: false})")
    after = viewer.pixels()
    mean, _ = difference(before, after)
    assert mean > least, f"{control} changed the image by {mean} levels only"
    assert viewer.errors() == [], viewer.messages


def test_removing_a_light_restores_the_image(viewer):
    reset(viewer, panel=True)
    one = viewer.pixels()
    viewer.page.click("#light-add")
    two = viewer.pixels()
    viewer.page.click("#light-remove")
    assert viewer.state()["lights"] == js_lights([LIGHT])
    assert difference(one, two)[0] > 0.5 and np.array_equal(viewer.pixels(), one)


def test_the_overlays_look_like_a_map_and_its_seams(viewer, material):
    reset(viewer, overlay="quilting-map")
    qm = viewer.pixels()
    covered = qm[..., 2] == 128  # false colour: (col, row) / sample size, blue 1/2
    assert covered.mean() > 0.4
    assert len(np.unique(qm[covered][:, :2], axis=0)) > 100  # many sample texels
    red = {}
    for raw in (False, True):
        reset(viewer, overlay="seams", rawSample=raw)
        img = viewer.pixels()
        red[raw] = ((img[..., 0] > 150) & (img[..., 1] < 100)).mean()
    # The map's patches meet along seams; the raw sample tiled has them only at its edges.
    assert 0.02 < red[False] < 0.6 and red[True] < 0.5 * red[False]


def test_the_screenshot_button_downloads_the_frame(viewer, tmp_path):
    reset(viewer, panel=True)
    want = viewer.pixels()
    with viewer.page.expect_download() as d:
        viewer.page.click("#screenshot")
    path = tmp_path / "shot.png"
    d.value.save_as(path)
    assert d.value.suggested_filename == "beetle-plane.png"
    got = np.asarray(Image.open(path).convert("RGB"))
    assert got.shape == want.shape and difference(got, want)[0] < 0.5


def test_the_information_panel(viewer, material):
    reset(viewer, panel=True)
    text = {k: viewer.page.text_content(f"#info-{k}") for k in
            ("name", "shown", "directions", "ratio", "psnr", "qmap", "gpu", "size")}  # fmt: skip
    m = material.model.components.shape[0]
    assert (
        text["shown"] == f"compressed (texel-pca, {min(m, REALTIME_COMPONENTS)} of {m} components)"
    )
    assert "beetle.btf.zarr" in viewer.page.get_attribute("#dense-label", "title")
    viewer.state(dense=True)
    assert viewer.page.text_content("#info-shown") == "dense sample (uncompressed)"
    viewer.state(dense=False)
    assert "beetle" in text["name"] and "16×16" in text["name"]
    assert text["directions"] == "81 views × 81 lights"
    assert f"{PSNR:.2f} dB" in text["psnr"]
    cfg, shape = material.model.config, material.btf.shape
    assert text["ratio"].startswith(f"{compression_ratio(shape, payload_bytes(cfg, shape))}:1 ")
    assert "payload" in viewer.page.get_attribute("#info-ratio", "title")
    assert text["qmap"].startswith("32×32") and "file" in text["qmap"]
    assert "MiB" in text["gpu"] and text["size"] == f"{SIZE[0]}×{SIZE[1]}"
    viewer.page.check("#continuous")
    wait_until(viewer.page, "!isNaN(parseFloat(document.getElementById('info-fps').textContent))")
    viewer.page.uncheck("#continuous")


class _Quiet(http.server.SimpleHTTPRequestHandler):
    def log_message(self, *args):
        pass


@pytest.fixture(scope="module")
def exported(material, tmp_path_factory):
    from btfquilt.viewer.export import export_html

    out = tmp_path_factory.mktemp("export") / "site"
    summary = export_html(out, material.bundle, qmap=material.qmap_path, mesh="torus-knot")
    assert summary["files"] > 10 and (out / "index.html").is_file()
    return out


def static_server(folder: Path):
    """A plain static web server (the standard library's) on a free loopback port."""
    handler = functools.partial(_Quiet, directory=str(folder))
    httpd = http.server.ThreadingHTTPServer(("127.0.0.1", 0), handler)
    threading.Thread(target=httpd.serve_forever, daemon=True).start()
    return httpd


def test_the_exported_folder_renders_the_same_from_a_static_server(browser, viewer, exported):
    httpd = static_server(exported)
    try:
        page = open_page(browser, f"http://127.0.0.1:{httpd.server_address[1]}/")
        try:
            assert page.state()["mesh"] == "torus-knot"  # --mesh chose the first mesh
            # Exported without a dense sample (the bundle records none): the toggle is off.
            assert page.page.is_disabled("#dense-sample")
            assert "--dense" in page.page.get_attribute("#dense-label", "title")
            with pytest.raises(Exception, match="no dense sample"):
                page.state(dense=True)
            reset(viewer, mesh="sphere", overlay="seams", uvScale=2.0)
            reset(page, mesh="sphere", overlay="seams", uvScale=2.0)
            assert np.array_equal(page.pixels(), viewer.pixels())
            assert page.errors() == [], page.messages
        finally:
            page.page.context.close()
    finally:
        httpd.shutdown()
        httpd.server_close()


def test_export_refuses_to_overwrite_without_force(material, exported):
    from btfquilt.viewer.export import export_html

    with pytest.raises(BtfquiltError, match="already exists"):
        export_html(exported, material.bundle)
    (exported / "stale.txt").write_text("from before")
    export_html(exported, material.bundle, qmap=material.qmap_path, force=True)
    assert not (exported / "stale.txt").exists() and (exported / "package/material.json").is_file()


def test_the_page_says_what_is_wrong_when_the_package_is_broken(browser, exported, tmp_path):
    broken = tmp_path / "broken"
    shutil.copytree(exported, broken)
    (broken / "package" / "material.json").unlink()
    httpd = static_server(broken)
    try:
        page = open_page(browser, f"http://127.0.0.1:{httpd.server_address[1]}/", wait=False)
        try:
            page.page.wait_for_selector("#error", state="visible")
            text = page.page.text_content("#error")
            assert "cannot show the material" in text and "material.json" in text
            assert "404" in text
        finally:
            page.page.context.close()
    finally:
        httpd.shutdown()
        httpd.server_close()


def test_the_resolution_setting_scales_the_drawing_buffer(viewer):
    """Fixed or automatic (fewer pixels while the view moves); frames read for tests,
    screenshots and timings are always at full resolution."""
    reset(viewer, resolution=0.5)
    wait_until(viewer.page, f"window.btfquilt.getState().size[0] === {SIZE[0] // 2}")
    assert viewer.state()["size"] == [SIZE[0] // 2, SIZE[1] // 2]
    assert viewer.pixels().shape == (SIZE[1], SIZE[0], 3)
    reset(viewer, resolution="auto")
    wait_until(viewer.page, f"window.btfquilt.getState().size[0] === {SIZE[0]}")
    with pytest.raises(Exception, match="resolution"):
        viewer.state(resolution=0.3)
