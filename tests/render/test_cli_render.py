"""`btfquilt render`: stills, turntables, and clear errors for bad arguments."""

from __future__ import annotations

import json

import imageio_ffmpeg
import numpy as np
import pytest
from PIL import Image

from btfquilt.btf import BTF
from btfquilt.cli import main
from btfquilt.compress.bundle import save_bundle
from btfquilt.directions import uniform_hemisphere


@pytest.fixture(scope="module")
def bundle(models, tmp_path_factory):
    return save_bundle(models["balanced"], tmp_path_factory.mktemp("b") / "beetle.btfc")


@pytest.fixture(scope="module")
def qmap_file(qmap, bundle, tmp_path_factory):
    """The patchwork map, named as made from the bundle's material (its sample hash), which
    `render --qmap` checks."""
    from btfquilt.compress import load_bundle
    from btfquilt.quilting_map import QuiltingMap, sample_hash

    mine = {**qmap.meta, "sample_hash": sample_hash(np.asarray(load_bundle(bundle).coefficients))}
    made = QuiltingMap(qmap.indices, qmap.patch_ids, mine)
    return made.save(tmp_path_factory.mktemp("q") / "beetle.qmap.npz")


def test_render_writes_the_image_and_a_turntable(bundle, qmap_file, tmp_path, capsys):
    png, mp4 = tmp_path / "knot.png", tmp_path / "knot.mp4"
    args = ["render", str(bundle), "-o", str(png), "--qmap", str(qmap_file), "--size", "96x64"]
    args += ["--light", "2,3,3:30", "--light=-2,1,2:5:1,0.5,0.2", "--camera", "orbit:30,25,4"]
    assert main([*args, "--turntable", str(mp4), "--frames", "3", "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    img = np.asarray(Image.open(png))
    assert img.shape == (64, 96, 3) and img.std() > 5  # the knot on the background
    assert report["material"]["output"] == [32, 32]
    frames, _ = imageio_ffmpeg.count_frames_and_secs(str(mp4))
    assert frames == 3


def test_render_dense_draws_the_sample_itself(bundle, dense_store, qmap_file, tmp_path, capsys):
    png = tmp_path / "dense.png"
    args = ["render", str(bundle), "-o", str(png), "--qmap", str(qmap_file), "--size", "48x32"]
    assert main([*args, "--dense", str(dense_store), "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["material"]["form"] == "dense" and report["material"]["output"] == [32, 32]
    assert np.asarray(Image.open(png)).std() > 5


def test_render_dense_refuses_a_store_that_is_not_the_bundles_sample(bundle, tmp_path, capsys):
    d = uniform_hemisphere(7)
    other = BTF(np.zeros((7, 7, 16, 16, 3), np.float32), d, d).save(tmp_path / "other.btf.zarr")
    out = tmp_path / "x.png"
    assert main(["render", str(bundle), "-o", str(out), "--dense", str(other)]) == 2
    err = capsys.readouterr().err
    assert f"{other}: views: 7 directions, the bundle has 81" in err and not out.exists()


def test_render_refuses_to_overwrite_without_force(bundle, tmp_path, capsys):
    png = tmp_path / "a.png"
    png.write_bytes(b"keep")
    assert main(["render", str(bundle), "-o", str(png), "--size", "32x32"]) == 2
    assert "exists" in capsys.readouterr().err and png.read_bytes() == b"keep"
    assert main(["render", str(bundle), "-o", str(png), "--size", "32x32", "--force"]) == 0


@pytest.mark.parametrize(
    ("extra", "field"),
    [
        (["--light", "1,2"], "light"),
        (["--light", "1,2,3:-1"], "light"),
        (["--camera", "orbit:0,95,3"], "camera"),
        (["--mesh", "no-such-mesh.obj"], "no-such-mesh.obj"),
        (["--light", "0,2,0"] * 5, "point lights"),
    ],
)
def test_bad_arguments_get_one_clear_line(bundle, tmp_path, capsys, extra, field):
    out = tmp_path / "x.png"
    assert main(["render", str(bundle), "-o", str(out), "--size", "32x32", *extra]) == 2
    err = capsys.readouterr().err
    assert field in err and "Traceback" not in err and not out.exists()


def test_a_missing_bundle_is_named(tmp_path, capsys):
    assert main(["render", str(tmp_path / "none.btfc"), "-o", str(tmp_path / "x.png")]) == 2
    assert "none.btfc" in capsys.readouterr().err


def test_render_by_an_environment_with_its_background_and_turning(
    bundle, qmap_file, tmp_path, capsys
):
    png, mp4 = tmp_path / "env.png", tmp_path / "env.mp4"
    args = ["render", str(bundle), "-o", str(png), "--qmap", str(qmap_file), "--size", "64x48"]
    args += ["--env", "sky", "--env-rotation", "40", "--background", "--json"]
    args += ["--camera", "eye=0,0.3,4;target=0,1.5,0"]  # looking up: sky behind the knot
    assert main([*args, "--turntable", str(mp4), "--frames", "3", "--orbit", "env"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["lights"] == [] and report["environment"]["name"] == "sky"
    assert report["environment"]["rotation_deg"] == 40.0
    img = np.asarray(Image.open(png)).astype(int)
    assert img[0, :, 2].mean() > img[0, :, 0].mean() + 20  # the blue sky, top row
    frames, _ = imageio_ffmpeg.count_frames_and_secs(str(mp4))
    assert frames == 3


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (["--background"], "--background: has no effect without an environment (--env)"),
        (["--env-intensity", "2"], "--env-intensity: has no effect without an environment"),
        (["--env", "studi"], "did you mean 'studio'?"),
        (["--env", "studio", "--env-intensity", "nan"], "--env-intensity"),
        (["--env", "studio", "--orbit", "light", "--turntable", "t.mp4"], "--orbit: the light"),
        (["--env", "missing.hdr"], "missing.hdr: --env: no such file"),
    ],
)
def test_environment_options_are_checked(bundle, tmp_path, capsys, extra, message):
    out = tmp_path / "x.png"
    extra = [str(tmp_path / e) if e.endswith((".hdr", ".mp4")) else e for e in extra]
    try:
        code = main(["render", str(bundle), "-o", str(out), "--size", "32x24", *extra])
    except SystemExit as e:  # a parse error
        code = e.code
    assert code == 2
    assert message in capsys.readouterr().err
    assert not out.exists()
