"""Well exposed without tuning: lights without an intensity deliver irradiance 1 at the object's
centre, ``--exposure auto`` (the default) sets the exposure from the frame, and a frame that
shows nothing gets a warning."""

from __future__ import annotations

import json

import numpy as np
import pytest
from PIL import Image

from btfquilt.cli import main, parser
from btfquilt.errors import BtfquiltError
from btfquilt.render.camera import PointLight, parse_light
from btfquilt.render.exposure import AUTO_EXPOSURE_LEVEL, auto_exposure, frame_exposure
from btfquilt.render.mesh import BUILTIN_MESHES, get_mesh
from btfquilt.render.renderer import Renderer
from btfquilt.render.scene import (
    default_camera,
    default_lights,
    load_material,
    scene_lights,
    turntable_frames,
)
from btfquilt.sample import MATERIALS

#: The lights a user writes first: none (the default), straight above, above in front, near.
LIGHTS = {"default": None, "0,3,0": ["0,3,0"], "2,3,3": ["2,3,3"], "1,1,1": ["1,1,1"]}
#: Width x height of the test frames.
SIZE = (96, 72)
#: Where the lit pixels' 99th percentile display value must lie: bright, not washed out.
WELL_EXPOSED = (0.5, 1.0)


@pytest.fixture(scope="module")
def bundles(tmp_path_factory, qmap):
    """Every built-in material, 16x16 texels at 24 equal-area directions, compressed with the
    paper's preset, with the patchwork map stored in the bundle (as `synthesize` leaves it)."""
    from btfquilt.compress import compress, preset
    from btfquilt.compress.bundle import attach_quilting_map, save_bundle
    from btfquilt.directions import uniform_hemisphere
    from btfquilt.quilting_map import QuiltingMap, sample_hash
    from btfquilt.sample import sample_material

    folder = tmp_path_factory.mktemp("materials")
    out = {}
    for name in MATERIALS:
        btf = sample_material(name, 16, uniform_hemisphere(24), progress=False, supersample=1)
        model = compress(btf, preset("paper"), progress=False)
        path = save_bundle(model, folder / f"{name}.btfc")
        meta = {**qmap.meta, "sample_hash": sample_hash(np.asarray(model.coefficients))}
        attach_quilting_map(path, QuiltingMap(qmap.indices, qmap.patch_ids, meta), model=model)
        out[name] = path
    return out


def _render_defaults():
    """The options of `btfquilt render` left at their defaults, as the command passes them."""
    a = parser().parse_args(["render", "m.btfc", "-o", "x.png"])
    kw = {"tonemap": a.tonemap, "filter": a.filter, "overlay": a.overlay, "uv_scale": a.uv_scale}
    return a, kw


def _p99(image, lit):
    """The 99th percentile of the lit pixels' display values (mean of R, G, B, over 255)."""
    return float(np.percentile(image[lit].mean(axis=-1) / 255.0, 99))


def _lit(renderer, mesh, camera, lights, kw):
    data = renderer.render(mesh, camera, lights, output="linear", filter=kw["filter"])
    return data[..., :3].mean(axis=-1) > 0


def _frame(renderer, mesh_name, specs):
    """What `btfquilt render --mesh MESH [--light SPEC]` draws with every other option at its
    default: the image, the lit pixels and the exposure."""
    a, kw = _render_defaults()
    mesh = get_mesh(mesh_name)
    camera, lights = default_camera(mesh), scene_lights(mesh, specs)
    exposure = frame_exposure(renderer, mesh, camera, lights, a.exposure, **kw)
    image = renderer.render(mesh, camera, lights, exposure=exposure, **kw)
    return image, _lit(renderer, mesh, camera, lights, kw), exposure


@pytest.mark.parametrize("material", sorted(MATERIALS))
def test_every_material_mesh_and_light_is_well_exposed(gl_ctx, bundles, material):
    """Each built-in material on each built-in mesh under the lights a user writes first: the
    lit pixels' 99th percentile display value lies within WELL_EXPOSED, and no warning (the
    suite turns warnings into errors)."""
    a, _ = _render_defaults()
    mat = load_material(bundles[material], components=a.components or None)
    got = {}
    with Renderer(mat, SIZE, ctx=gl_ctx) as r:
        for mesh_name in BUILTIN_MESHES:
            for label, specs in LIGHTS.items():
                image, lit, _ = _frame(r, mesh_name, specs)
                assert lit.sum() > 50, (mesh_name, label)
                got[mesh_name, label] = _p99(image, lit)
    lo, hi = WELL_EXPOSED
    bad = {k: round(v, 3) for k, v in got.items() if not lo <= v <= hi}
    assert not bad, f"{material}: p99 outside {WELL_EXPOSED}: {bad}"


@pytest.mark.parametrize(
    ("material", "mesh_name", "label"),
    [
        ("beetle", "torus-knot", "default"),
        ("weave", "plane", "0,3,0"),
        ("leather", "sphere", "2,3,3"),
    ],
)
def test_the_command_draws_what_the_library_does(
    gl_ctx, bundles, tmp_path, capsys, material, mesh_name, label
):
    """`btfquilt render` with its defaults: the same frame and exposure as the library path
    above, well exposed, and --json reports the lights, camera and exposure used."""
    png = tmp_path / "out.png"
    argv = ["render", str(bundles[material]), "-o", str(png), "--mesh", mesh_name]
    argv += ["--size", f"{SIZE[0]}x{SIZE[1]}", "--json"]
    for spec in LIGHTS[label] or []:
        argv += ["--light", spec]
    assert main(argv) == 0
    out, err = capsys.readouterr()
    assert "warning" not in err
    report = json.loads(out)
    a, _ = _render_defaults()
    with Renderer(load_material(bundles[material], components=a.components), SIZE, ctx=gl_ctx) as r:
        image, lit, exposure = _frame(r, mesh_name, LIGHTS[label])
    assert report["exposure"] == pytest.approx(exposure, rel=1e-5)
    written = np.asarray(Image.open(png).convert("RGB"))
    assert np.abs(written.astype(int) - image).max() <= 1
    assert WELL_EXPOSED[0] <= _p99(written, lit) <= WELL_EXPOSED[1]
    mesh = get_mesh(mesh_name)
    camera, lights = default_camera(mesh), scene_lights(mesh, LIGHTS[label])
    assert report["camera"] == {
        "eye": pytest.approx(camera.eye, rel=1e-5),
        "target": pytest.approx(camera.target, rel=1e-5, abs=1e-9),
        "fov": 40.0,
    }
    assert len(report["lights"]) == len(lights)
    for row, light in zip(report["lights"], lights, strict=True):
        assert row["position"] == pytest.approx(light.position, rel=1e-5, abs=1e-9)
        assert row["intensity"] == pytest.approx(light.intensity, rel=1e-5)
        assert row["color"] == list(light.color)


def _irradiance_at(light, point):
    return light.intensity / float(np.sum((np.array(light.position) - point) ** 2))


def test_a_light_without_intensity_delivers_irradiance_one_at_the_centre():
    for mesh_name in BUILTIN_MESHES:
        mesh = get_mesh(mesh_name)
        lo, hi = mesh.bounds()
        centre = (lo + hi) / 2
        for specs in (["0,3,0"], ["2,3,3:1,0.5,0.2"], ["-5,0.5,40"], None):
            for light in scene_lights(mesh, specs):
                assert _irradiance_at(light, centre) == pytest.approx(1.0, rel=1e-12)
        assert _irradiance_at(default_lights(mesh)[0], centre) == pytest.approx(1.0, rel=1e-12)
    assert parse_light("2,3,3:1,0.5,0.2").color == (1.0, 0.5, 0.2)
    assert parse_light("0,3,4", centre=(0, 3, 0)).intensity == 16.0


def test_an_intensity_written_is_kept():
    mesh = get_mesh("torus-knot")
    assert scene_lights(mesh, ["2,3,3:30"]) == [PointLight((2, 3, 3), 30.0)]
    assert scene_lights(mesh, ["2,3,3:0:1,0,0"]) == [PointLight((2, 3, 3), 0.0, (1, 0, 0))]
    with pytest.raises(BtfquiltError, match=r"^light: position .* too far .* give an intensity"):
        parse_light("1e6,1e6,1e6")


def test_render_reports_an_explicit_intensity_and_exposure(bundles, tmp_path, capsys):
    png = tmp_path / "k.png"
    argv = ["render", str(bundles["pebbles"]), "-o", str(png), "--size", "32x24", "--json"]
    argv += ["--mesh", "plane", "--light", "2,3,3:30", "--light=-2,1,2:1,0.5,0.2"]
    argv += ["--exposure", "1.5"]
    assert main(argv) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["exposure"] == 1.5
    assert [row["intensity"] for row in report["lights"]] == [30.0, 9.0]  # 9: 1 at the origin
    assert report["lights"][1]["color"] == [1.0, 0.5, 0.2]


@pytest.mark.parametrize(
    ("extra", "expected", "absent"),
    [
        (["--mesh", "plane", "--light", "0,-3,0"], ["light 1 at 0,-3,0 is below the horizon",
                                                    "the frame is black"], []),
        (["--mesh", "plane", "--light", "0,3,0", "--light", "0,-3,0"],
         ["light 2 at 0,-3,0 is below the horizon"], ["light 1", "black"]),
        (["--mesh", "plane", "--light", "0,3,0", "--exposure", "1e-6"], ["the frame is black"],
         ["horizon"]),
        (["--mesh", "plane", "--camera", "eye=0,-3,1"], ["sees no front face"], []),
        (["--mesh", "sphere", "--light", "0,0,0"], ["light 1 at 0,0,0 is below the horizon"], []),
    ],
)  # fmt: skip
def test_a_frame_that_shows_nothing_is_warned_of(
    bundles, tmp_path, capsys, extra, expected, absent
):
    png = tmp_path / "w.png"
    argv = ["render", str(bundles["pebbles"]), "-o", str(png), "--size", "32x24", *extra]
    assert main(argv) == 0
    err = capsys.readouterr().err
    lines = err.splitlines()
    assert lines and all(line.startswith("btfquilt render: warning: ") for line in lines), err
    for text in expected:
        assert text in err
    for text in absent:
        assert text not in err
    assert png.exists()


def test_the_default_frame_is_not_warned_of(bundles, tmp_path, capsys):
    argv = ["render", str(bundles["pebbles"]), "-o", str(tmp_path / "d.png"), "--size", "32x24"]
    assert main(argv) == 0
    assert "warning" not in capsys.readouterr().err


def test_auto_exposure_maps_the_lit_p99_to_the_level(gl_ctx, bundles):
    mat = load_material(bundles["weave"])
    mesh = get_mesh("sphere")
    camera, lights = default_camera(mesh), default_lights(mesh)
    with Renderer(mat, SIZE, ctx=gl_ctx) as r:
        exposure = auto_exposure(r, mesh, camera, lights)
        data = r.render(mesh, camera, lights, output="linear")
    lum = data[..., :3].mean(axis=-1)
    assert exposure * np.percentile(lum[lum > 0], 99) == pytest.approx(AUTO_EXPOSURE_LEVEL, 1e-6)


def test_the_turntable_starts_at_the_still(gl_ctx, bundles):
    """So one exposure, the still's, is the first frame's."""
    _, kw = _render_defaults()
    mat = load_material(bundles["beetle"])
    mesh = get_mesh("torus-knot")
    camera, lights = default_camera(mesh), scene_lights(mesh, ["2,3,3"])
    with Renderer(mat, SIZE, ctx=gl_ctx) as r:
        kw["exposure"] = frame_exposure(r, mesh, camera, lights, **kw)
        still = r.render(mesh, camera, lights, **kw)
        for orbit in ("light", "camera"):
            first = next(turntable_frames(r, mesh, camera, lights, 8, orbit, **kw))
            assert np.abs(first.astype(int) - still).max() <= 1, orbit
