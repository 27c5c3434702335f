"""A viewer that cannot be lost, in headless Chromium: drags keep the object in view and lit,
unlit parts are not black, the automatic exposure exposes the frame, the view survives in the
URL, the keys have a help, the panel leaves the object free, and a dropped mesh file replaces
the mesh (drawn as the headless renderer draws the same file)."""

from __future__ import annotations

import json
import struct
from pathlib import Path

import numpy as np
import pytest
from tolerances import GOLDEN_MEAN, GOLDEN_P99, assert_close

from btfquilt.render.camera import Camera, PointLight
from btfquilt.render.exposure import auto_exposure
from btfquilt.render.material import REALTIME_COMPONENTS, RenderMaterial
from btfquilt.render.mesh import builtin, load_mesh
from btfquilt.render.renderer import Renderer

from .kit import VIEWPORT, drop, open_page, wait_until

SIZE = (VIEWPORT["width"], VIEWPORT["height"])
BACKGROUND = np.array([15, 15, 18])  # the clear colour (0.06, 0.06, 0.07) as bytes

#: A cube with positions and faces only: the page generates its normals and box-projected UVs.
CUBE_OBJ = "\n".join(
    ["# a cube without texture coordinates or normals", "o cube"]
    + [f"v {x} {y} {z}" for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)]
    + ["f 1 2 4 3", "f 5 7 8 6", "f 1 5 6 2", "f 3 4 8 7", "f 1 3 7 5", "f 2 6 8 4"]
)


def _glb() -> bytes:
    """A GLB holding one textured square in a node turned 30 degrees about x."""
    pos = np.array([[-1, 0, -1], [1, 0, -1], [1, 0, 1], [-1, 0, 1]], "<f4")
    uv = np.array([[0, 0], [1, 0], [1, 1], [0, 1]], "<f4")
    idx = np.array([0, 2, 1, 0, 3, 2], "<u2")
    blob = pos.tobytes() + uv.tobytes() + idx.tobytes() + b"\0\0"
    q = [float(np.sin(np.radians(15))), 0.0, 0.0, float(np.cos(np.radians(15)))]
    doc = {
        "asset": {"version": "2.0"}, "scene": 0, "scenes": [{"nodes": [0]}],
        "nodes": [{"mesh": 0, "rotation": q}],
        "meshes": [{"primitives": [{"attributes": {"POSITION": 0, "TEXCOORD_0": 1}, "indices": 2,
                                    "material": 0}]}],
        "materials": [{"pbrMetallicRoughness": {}}],  # without one trimesh drops the UVs
        "buffers": [{"byteLength": len(blob)}],
        "bufferViews": [{"buffer": 0, "byteOffset": 0, "byteLength": 48},
                        {"buffer": 0, "byteOffset": 48, "byteLength": 32},
                        {"buffer": 0, "byteOffset": 80, "byteLength": 12}],
        "accessors": [
            {"bufferView": 0, "componentType": 5126, "count": 4, "type": "VEC3",
             "min": [-1, 0, -1], "max": [1, 0, 1]},
            {"bufferView": 1, "componentType": 5126, "count": 4, "type": "VEC2"},
            {"bufferView": 2, "componentType": 5123, "count": 6, "type": "SCALAR"},
        ],
    }  # fmt: skip
    text = json.dumps(doc).encode()
    text += b" " * (-len(text) % 4)
    chunks = struct.pack("<II", len(text), 0x4E4F534A) + text
    chunks += struct.pack("<II", len(blob), 0x004E4942) + blob
    return struct.pack("<III", 0x46546C67, 2, 12 + len(chunks)) + chunks


@pytest.fixture(scope="module")
def ux(browser, server):
    """A page of its own (these tests add meshes and change the URL)."""
    p = open_page(browser, server.url)
    yield p
    p.page.context.close()


@pytest.fixture(scope="module")
def headless(material, gl_ctx):
    r = Renderer(
        RenderMaterial.build(material.model, material.qmap, components=REALTIME_COMPONENTS),
        SIZE,
        gl_ctx,
    )
    yield r
    r.release()


def start(p, **s):
    """A known state with the automatic exposure and the default fill, no environment; the
    camera reset."""
    base = {
        "mesh": "plane", "env": "none",
        "lights": [{"position": [0.9, 1.9, 0.9], "intensity": 10.0}], "exposureAuto": True,
        "fill": 0.25, "tonemap": "aces", "filter": "full",
        "overlay": "none", "uvScale": 1.0, "rawSample": False, "dense": False,
        "orbitLight": False, "continuous": False, "panel": False, "selectedLight": 0,
    }  # fmt: skip
    p.state(**{**base, **s})
    p.page.evaluate("document.activeElement && document.activeElement.blur()")
    p.page.keyboard.press("r")
    p.pixels()  # a frame drawn after the reset, so the state's exposure is its own
    return p.state()


def covered(img: np.ndarray) -> np.ndarray:
    """The pixels that are not the background."""
    return np.abs(img.astype(int) - BACKGROUND).sum(-1) > 3


def drag(page, a, b, button="left", steps=6):
    page.mouse.move(*a)
    page.mouse.down(button=button)
    page.mouse.move(*b, steps=steps)
    page.mouse.up(button=button)


def elevation(offset) -> float:
    o = np.asarray(offset, dtype=float)
    return float(np.degrees(np.arcsin(o[1] / np.linalg.norm(o))))


W, H = SIZE
DRAGS = {
    "up": ((200, 200), (200, 60)),
    "left": ((300, 150), (60, 150)),
    "right": ((60, 150), (340, 150)),
    "long down, off the canvas": ((200, 20), (200, 3 * H)),
    "fast up, off the canvas": ((200, 280), (200, -2 * H)),
}


@pytest.mark.parametrize("mesh", ["plane", "sphere"])
def test_no_drag_loses_the_object_or_its_light(ux, mesh):
    start(ux, mesh=mesh)
    page = ux.page
    for name, (a, b) in DRAGS.items():
        drag(page, a, b, steps=1 if name.startswith("fast") else 4)
        img = ux.pixels()
        obj = covered(img)
        assert obj.mean() > 0.01, f"{mesh}, drag {name}: the frame is empty"
        lit = img[obj].max(axis=1)
        assert np.percentile(lit, 99) > 50 and (lit == 0).mean() < 0.05, f"{mesh} {name}: black"
        cam = ux.state()["camera"]
        if mesh == "plane":  # the camera stays above the surface
            assert elevation(np.subtract(cam["eye"], cam["target"])) >= 5 - 1e-9, name
    # The light dragged far down stays above the plane; pans and zooms keep the object.
    drag(page, (200, 150), (200, 4 * H), button="right")
    light = ux.state()["lights"][0]["position"]
    if mesh == "plane":
        assert light[1] > 0 and elevation(light) >= 2 - 1e-9
    page.keyboard.down("Shift")
    drag(page, (200, 150), (5 * W, 5 * H))
    page.keyboard.up("Shift")
    page.mouse.move(200, 150)
    for dy in [-500] * 8 + [500] * 16:
        page.mouse.wheel(0, dy)
    page.wait_for_timeout(100)
    assert covered(ux.pixels()).mean() > 0.004  # the page's least (0.005 of its probe)
    assert ux.errors() == [], ux.messages


def test_the_sphere_from_inside_is_refused(ux):
    """Zooming into the sphere would show its back faces only (culled): the move is undone."""
    start(ux, mesh="sphere")
    ux.page.mouse.move(200, 150)
    for _ in range(12):
        ux.page.mouse.wheel(0, -500)
    ux.page.wait_for_timeout(100)
    cam = ux.state()["camera"]
    assert np.linalg.norm(cam["eye"]) > 1.0  # outside the unit sphere
    assert covered(ux.pixels()).mean() > 0.2


def test_unlit_parts_are_not_black(ux):
    """A sphere lit from its side: the fill shows the far half; without it that half is
    black."""
    s = start(ux, mesh="sphere")
    eye = np.asarray(s["camera"]["eye"])
    side = np.cross(eye, [0.0, 1.0, 0.0])
    ux.state(lights=[{"position": (2.5 * side / np.linalg.norm(side)).tolist(), "intensity": 10}])
    black = {}
    for fill in (0.0, 0.25):
        ux.state(fill=fill)
        img = ux.pixels()
        obj = covered(img)
        black[fill] = float((img[obj].max(axis=1) == 0).mean())
    assert black[0.0] > 0.25 and black[0.25] < 0.02, black
    wait_until(ux.page, "document.getElementById('status-notice').textContent === ''")
    ux.state(lights=[{"position": (-3 * eye / np.linalg.norm(eye)).tolist(), "intensity": 10}])
    wait_until(ux.page, "document.getElementById('status-notice').textContent.includes('no light')")


@pytest.mark.parametrize("mesh", ["plane", "sphere"])
def test_the_automatic_exposure_exposes_the_frame(ux, mesh):
    """Dim or bright lights: the lit pixels' 99th percentile (display, mean of R, G, B) lies in
    [0.5, 1]; the exposure follows the light's intensity; the slider takes over."""
    exposures = []
    for intensity in (0.05, 500.0):
        start(ux, mesh=mesh, lights=[{"position": [0.9, 1.9, 0.9], "intensity": intensity}])
        img = ux.pixels()
        shown = img[covered(img)].mean(axis=1) / 255
        assert 0.5 <= np.percentile(shown, 99) <= 1.0, (mesh, intensity)
        exposures.append(ux.state()["exposure"])
    assert_close(exposures[0] / exposures[1], 500.0 / 0.05, "probe_exposure")
    ux.page.evaluate("window.btfquilt.setState({panel: true})")
    ux.page.locator("#exposure").fill("0")
    s = ux.state()
    assert not s["exposureAuto"] and s["exposure"] == 1.0
    assert not ux.page.is_checked("#exposure-auto")
    ux.page.keyboard.press("e")
    assert ux.state()["exposureAuto"] and ux.page.is_checked("#exposure-auto")


def test_the_automatic_exposure_is_the_headless_renderers(ux, headless):
    """On the plane (no fill: the light is above every point) as `render --exposure auto`."""
    s = start(ux)
    c = s["camera"]
    camera = Camera(tuple(c["eye"]), tuple(c["target"]), fov_y=c["fov"])
    light = PointLight(tuple(s["lights"][0]["position"]), s["lights"][0]["intensity"])
    want = auto_exposure(headless, builtin("plane"), camera, [light])
    assert_close(s["exposure"], want, "probe_exposure")


def test_the_view_round_trips_through_the_url(ux, browser, server):
    view = {
        "mesh": "sphere",
        "camera": {"eye": [1.2345678, 2.5, -3.125], "target": [0.1, 0.0, -0.2], "fov": 35.0},
        "lights": [
            {"position": [1.5, 1.0, 0.5], "intensity": 3.25, "color": [1.0, 0.5, 0.25]},
            {"position": [-2.0, 0.5, 1.0], "intensity": 1.5},
        ],
        "exposure": 3.5, "tonemap": "reinhard", "overlay": "seams", "uvScale": [2.0, 3.0],
        "fill": 0.3, "rawSample": True, "filter": "bilinear", "panel": False,
        "selectedLight": 1,
    }  # fmt: skip
    want = ux.state(**view)
    wait_until(
        ux.page, "location.hash.includes(encodeURIComponent('\"uvScale\":[2,3]'))", timeout=5
    )
    hash_ = ux.page.evaluate("location.hash")
    other = open_page(browser, server.url + hash_)
    try:
        got = other.state()
        for k in ("mesh", "tonemap", "overlay", "rawSample", "filter", "panel", "selectedLight",
                  "exposureAuto"):  # fmt: skip
            assert got[k] == want[k], k
        for k in ("exposure", "fill", "uvScale"):
            assert_close(got[k], want[k], "url_state")
        for k in ("eye", "target", "up", "fov", "near", "far"):
            assert_close(got["camera"][k], want["camera"][k], "url_state")
        for a, b in zip(got["lights"], want["lights"], strict=True):
            for k in ("position", "intensity", "color"):
                assert_close(a[k], b[k], "url_state")
        assert other.page.is_hidden("#error") and other.errors() == [], other.messages
    finally:
        other.page.context.close()


BAD_VIEWS = {
    "#view={not json": "not JSON",
    "#view=" + json.dumps({"meshy": 1}): "unknown key meshy",
    "#view=" + json.dumps({"mesh": "sphere", "lights": []}): "lights: expected 1 to 4",
    "#view=" + json.dumps({"camera": {"eye": [0, 0, 0], "target": [0, 0, 0]}}): "eye is at",
    "#zoom=3": "expected #view=",
}


def test_a_bad_view_in_the_url_is_ignored_with_a_message(ux):
    """A fragment pasted into the address bar (as one that opens the page: applyHash), that is
    not a view or not a valid one: the page says so and keeps its view."""
    before = start(ux)
    page = ux.page
    for hash_, says in BAD_VIEWS.items():
        page.evaluate("h => { location.hash = h; }", hash_)
        page.wait_for_selector("#error", state="visible")
        text = page.text_content("#error")
        assert "ignored" in text and says in text, text
        now = ux.state()
        assert now["mesh"] == "plane" and now["camera"] == before["camera"], hash_
        page.keyboard.press("Escape")
        assert page.is_hidden("#error")
    assert covered(ux.pixels()).mean() > 0.05 and ux.errors() == [], ux.messages


def test_question_mark_shows_the_keys_and_the_keys_work(ux):
    start(ux)
    page = ux.page
    assert page.is_hidden("#help")
    page.keyboard.press("?")
    assert page.is_visible("#help")
    text = page.text_content("#help")
    for what in ("orbit the camera", "frame the object", "seam map", "exposure: automatic"):
        assert what in text
    page.keyboard.press("Escape")
    assert page.is_hidden("#help")
    before = ux.state()
    for key, check in [
        ("s", lambda s: s["overlay"] == "seams"), ("t", lambda s: s["rawSample"]),
        ("e", lambda s: not s["exposureAuto"]), ("p", lambda s: s["panel"]),
        ("l", lambda s: len(s["lights"]) == 2 and s["selectedLight"] == 1),
        ("L", lambda s: len(s["lights"]) == 1),
        ("ArrowLeft", lambda s: s["camera"]["eye"] != before["camera"]["eye"]),
    ]:  # fmt: skip
        page.keyboard.press(key)
        assert check(ux.state()), key
    # Keys typed into a field are the field's: a select keeps its letters.
    page.focus("#tonemap")
    page.keyboard.press("s")
    assert ux.state()["overlay"] == "seams"
    assert ux.errors() == [], ux.messages


def test_the_panel_leaves_the_object_free_and_the_frame_time_shows(ux):
    start(ux, panel=True)
    page = ux.page
    left = page.locator("#panel").bounding_box()["x"]
    img = ux.pixels()
    obj = covered(img)
    cols = np.nonzero(obj)[1]
    assert obj.mean() > 0.05 and (cols >= left).mean() < 0.02  # beside the panel, not under it
    page.click("#panel-toggle")
    assert page.is_hidden("#panel")
    img = ux.pixels()
    cols = np.nonzero(covered(img))[1]
    assert abs(cols.mean() - W / 2) < 0.1 * W  # centred again, the camera unchanged
    wait_until(
        page, "/^frame [0-9.]+ ms/.test(document.getElementById('status-frame').textContent)"
    )
    assert page.is_visible("#status-frame")


def same_as_headless(ux, headless, mesh, camera: Camera, light: PointLight) -> None:
    ux.state(
        camera={"eye": list(camera.eye), "target": list(camera.target), "fov": camera.fov_y},
        lights=[{"position": list(light.position), "intensity": light.intensity}],
        exposure=4.0, fill=0.0, panel=False,
    )  # fmt: skip
    got = ux.pixels()
    want = headless.render(mesh, camera, [light], exposure=4.0)
    d = np.abs(got.astype(np.int16) - want.astype(np.int16))
    assert d.mean() <= GOLDEN_MEAN and np.percentile(d, 99) <= GOLDEN_P99, (d.mean(), mesh.name)
    assert covered(got).mean() > 0.05


def test_a_dropped_mesh_file_replaces_the_mesh(ux, headless, tmp_path: Path):
    start(ux)
    page = ux.page
    files = {"cube.obj": CUBE_OBJ.encode(), "square.glb": _glb()}
    light = PointLight((1.5, 2.5, 2.0), 12.0)
    for k, (name, data) in enumerate(files.items(), start=1):
        drop(page, name, data)
        wait_until(page, f"window.btfquilt.getState().mesh === 'file-{k}'")
        assert page.locator("#mesh option:checked").text_content() == f"{name} (file)"
        if name == "cube.obj":
            notice = page.text_content("#status-notice")
            assert "box-projected" in notice and "normals" in notice, notice
        (tmp_path / name).write_bytes(data)
        mesh = load_mesh(tmp_path / name, uv="box" if name.endswith(".obj") else "file")
        same_as_headless(ux, headless, mesh, Camera.orbit(25, 35, 5.5), light)
    for name, data, says in [
        ("bad.obj", b"v 0 0 0\nv 1 0 0\nf 1 2 9\n", "line 3: vertex index 9"),
        ("flat.obj", b"v 0 0 0\nv 1 2\n", 'line 2: expected 3 numbers after "v"'),
        ("scene.stl", b"solid x", 'unknown mesh format ".stl"'),
        ("linked.gltf", json.dumps({"asset": {"version": "2.0"},
                                    "buffers": [{"uri": "a.bin", "byteLength": 4}]}).encode(),
         "separate file"),
        ("short.glb", b"glTF\x02\0\0\0", "not a GLB file"),
    ]:  # fmt: skip
        drop(page, name, data)
        page.wait_for_selector("#error", state="visible")
        text = page.text_content("#error-message")
        assert text.startswith(f"{name}: ") and says in text, text
        assert ux.state()["mesh"] == "file-2"  # the view stays as it was
        page.click("#error-close")
        assert page.is_hidden("#error")
    assert ux.errors() == [], ux.messages
