"""Errors that help: a mistyped option, subcommand or name gets the nearest one; the wrong kind of
input is named as what it is, in our words, not a dependency's; every option a message names
exists; an output name whose ending says otherwise than what is written is refused."""

from __future__ import annotations

import re
import shutil
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
from PIL import Image

from btfquilt.cli import main, parser
from btfquilt.errors import BtfquiltWarning

SRC = Path(__file__).resolve().parents[1] / "src" / "btfquilt"

#: Text of an exception that is not ours: a class name of a dependency or an OS error's form.
FOREIGN = re.compile(r"Error\b|Exception|Errno|BadZipFile|Traceback|cannot identify|zarr\.(?!json)")


def cli(capsys, *args) -> tuple[int, str]:
    code = main([str(a) for a in args])
    _, err = capsys.readouterr()
    return code, err


def parse_error(capsys, *args) -> str:
    """The message of a command line refused while it is parsed (exit 2)."""
    with pytest.raises(SystemExit) as e:
        main([str(a) for a in args])
    assert e.value.code == 2
    return capsys.readouterr().err


@pytest.fixture(scope="module")
def inputs(pebbles16_paper, tmp_path_factory):
    """One of each kind of file btfquilt reads, and a few others: a store, a bundle, a Quilting
    Map, a PNG, a text file, an empty folder and an OBJ without UVs."""
    from btfquilt.synth.image import quilt_image

    d = tmp_path_factory.mktemp("kinds")
    shutil.copytree(pebbles16_paper / "S.btf.zarr", d / "S.btf.zarr")
    shutil.copytree(pebbles16_paper / "v.btfc", d / "v.btfc")
    rgb = np.random.default_rng(0).integers(0, 256, (16, 16, 3), dtype=np.uint8)
    Image.fromarray(rgb).save(d / "p.png")
    _, qm = quilt_image(rgb, (32, 32), patch=8)
    qm.save(d / "m.qmap.npz")
    (d / "t.txt").write_text("hello\n")
    (d / "empty").mkdir()
    (d / "nouv.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 0 -1\nv 1 0 -1\nf 1 2 4\nf 1 4 3\n")
    return SimpleNamespace(
        dir=d,
        store=d / "S.btf.zarr",
        bundle=d / "v.btfc",
        png=d / "p.png",
        qmap=d / "m.qmap.npz",
        text=d / "t.txt",
        empty=d / "empty",
        obj=d / "nouv.obj",
    )


# -- the nearest option, subcommand or name ---------------------------------------------------


@pytest.mark.parametrize(
    ("args", "suggested"),
    [
        (["compres", "x.btf.zarr"], "did you mean 'compress'?"),
        (["--verison"], "did you mean --version?"),
        (["info", "--jsn", "x"], "did you mean --json?"),
        (["compress", "x", "-o", "y.btfc", "--forse"], "did you mean --force?"),
        (["compress", "x", "--ouptut", "y.btfc"], "did you mean --output?"),
        (["sample", "--materal", "pebbles", "-o", "y.btf.zarr"], "did you mean --material?"),
        (["render", "b.btfc", "-o", "x.png", "--tonemap", "acse"], "did you mean 'aces'?"),
    ],
)
def test_a_mistyped_option_or_subcommand_gets_the_nearest(capsys, args, suggested):
    err = parse_error(capsys, *args)
    assert suggested in err, err


def test_a_mistyped_option_shows_the_usage_of_its_subcommand(capsys):
    err = parse_error(capsys, "info", "--jsn", "x")
    assert err.startswith("usage: btfquilt info ") and "COMMAND" not in err
    err = parse_error(capsys, "info", "--zzzzzz", "x")
    assert "unrecognized option --zzzzzz; see btfquilt info --help" in err


def test_options_and_their_abbreviations_still_parse(capsys, inputs):
    assert cli(capsys, "info", "--js", inputs.store)[0] == 0  # --json, abbreviated
    assert cli(capsys, "info", inputs.store, "--json")[0] == 0


@pytest.mark.parametrize(
    ("args", "suggested"),
    [
        (["sample", "--material", "pebles", "-o", "{d}/x.btf.zarr"], "did you mean 'pebbles'?"),
        (["compress", "{store}", "-o", "{d}/x.btfc", "--preset", "balancd"], "'balanced'?"),
        (["render", "{bundle}", "-o", "{d}/x.png", "--mesh", "torus-knto"], "'torus-knot'?"),
        (["demo", "-o", "{d}/demo", "--material", "levather"], "did you mean 'leather'?"),
    ],
)
def test_a_mistyped_name_gets_the_nearest(capsys, inputs, args, suggested):
    filled = [a.format(d=inputs.dir, store=inputs.store, bundle=inputs.bundle) for a in args]
    code, err = cli(capsys, *filled)
    assert code == 2 and suggested in err, err


# -- the wrong kind of input, named as what it is ---------------------------------------------

STORE_WANTED = "expected a BTF store (.btf.zarr)"
BUNDLE_WANTED = "expected a material bundle (.btfc)"
QMAP_WANTED = "not a Quilting Map file (.qmap.npz)"
IMAGE_WANTED = "expected an image (PNG, JPEG, ...)"

WRONG_KIND = {
    "info-bundle": (["info", "{bundle}"], "a material bundle (.btfc), " + STORE_WANTED),
    "info-qmap": (["info", "{qmap}"], "a Quilting Map (.qmap.npz), " + STORE_WANTED),
    "info-png": (["info", "{png}"], "a PNG image, " + STORE_WANTED),
    "info-empty": (["info", "{empty}"], "a folder without zarr.json, " + STORE_WANTED),
    "preview-bundle": (["preview", "{bundle}", "-o", "{d}/o.png"], STORE_WANTED),
    "compress-bundle": (["compress", "{bundle}", "-o", "{d}/o.btfc"], "a material bundle"),
    "evaluate-png": (["evaluate-compression", "{png}", "-o", "{d}/o.png"], STORE_WANTED),
    "demo-bundle": (["demo", "--btf", "{bundle}", "-o", "{d}/demo"], STORE_WANTED),
    "synthesize-store": (["synthesize", "{store}"], "a BTF store (.btf.zarr), " + BUNDLE_WANTED),
    "render-png": (["render", "{png}", "-o", "{d}/o.png"], "a PNG image, " + BUNDLE_WANTED),
    "render-empty": (["render", "{empty}", "-o", "{d}/o.png"], BUNDLE_WANTED),
    "view-store": (["view", "{store}", "--no-browser"], BUNDLE_WANTED),
    "export-store": (["export", "{store}", "--html", "{d}/site"], BUNDLE_WANTED),
    "render-qmap-png": (["render", "{bundle}", "--qmap", "{png}", "-o", "{d}/o.png"],
                        QMAP_WANTED + ": a PNG image"),
    "render-qmap-text": (["render", "{bundle}", "--qmap", "{text}", "-o", "{d}/o.png"],
                         QMAP_WANTED),
    "render-qmap-store": (["render", "{bundle}", "--qmap", "{store}", "-o", "{d}/o.png"],
                          QMAP_WANTED + ": a BTF store (.btf.zarr)"),
    "render-mesh-store": (["render", "{bundle}", "--mesh", "{store}", "-o", "{d}/o.png"],
                          "a BTF store (.btf.zarr), expected a mesh file"),
    "render-mesh-png": (["render", "{bundle}", "--mesh", "{d}/fake.obj", "-o", "{d}/o.png"],
                        "cannot read as OBJ: a PNG image, not OBJ"),
    "import-bundle": (["import", "{bundle}", "-o", "{d}/i.btf.zarr"],
                      "a material bundle (.btfc), expected a measured BTF"),
    "import-qmap": (["import", "{qmap}", "-o", "{d}/i.btf.zarr"], "a Quilting Map (.qmap.npz)"),
    "import-png": (["import", "{png}", "-o", "{d}/i.btf.zarr"], "a PNG image, expected"),
    "quilt-image-bundle": (["quilt-image", "{bundle}", "-o", "{d}/q.png"],
                           "a material bundle (.btfc), " + IMAGE_WANTED),
    "quilt-image-text": (["quilt-image", "{text}", "-o", "{d}/q.png"],
                         "cannot be read as an image"),
    "quilt-image-empty": (["quilt-image", "{empty}", "-o", "{d}/q.png"],
                          "a folder, " + IMAGE_WANTED),
}  # fmt: skip


@pytest.mark.parametrize(("args", "said"), WRONG_KIND.values(), ids=WRONG_KIND.keys())
def test_the_wrong_kind_of_input_is_named_in_our_words(capsys, inputs, args, said):
    shutil.copy(inputs.png, inputs.dir / "fake.obj")
    names = vars(inputs) | {"d": inputs.dir}
    code, err = cli(capsys, *(a.format(**names) for a in args))
    assert code == 2, err
    line = err.strip().splitlines()[-1]
    assert said in line and ": error: " in line, err
    assert not FOREIGN.search(line), line
    assert not [p for p in inputs.dir.iterdir() if p.name.startswith(("o.", "i.", "q.", "site"))]


# -- hints name options that exist ------------------------------------------------------------


def test_every_option_a_message_names_exists():
    sub = next(a for a in parser()._actions if isinstance(a.choices, dict))
    known = {"--help", "--version"}
    for p in sub.choices.values():
        known |= set(p._option_string_actions)
    named = {}
    for f in SRC.rglob("*.py"):
        for m in re.finditer(r"(?<![\w-])(--[a-z][a-z0-9-]+)", f.read_text()):
            named.setdefault(m[1], f.name)
    assert {o: f for o, f in named.items() if o not in known} == {}


def test_a_mesh_without_uvs_gets_box_projected_ones_with_a_warning(capsys, inputs):
    from btfquilt.render.mesh import get_mesh

    with pytest.warns(BtfquiltWarning, match="no texture coordinates; using box-projected"):
        mesh = get_mesh(inputs.obj)
    assert mesh.n_triangles == 2 and np.isfinite(mesh.uvs).all()
    out = inputs.dir / "box-uv.png"
    args = ["render", inputs.bundle, "--mesh", inputs.obj, "-o", out, "--size", "32x32"]
    code, err = cli(capsys, *args)
    assert code == 0, err
    assert "warning: " in err and "box-projected" in err and "--uv" not in err
    assert out.read_bytes().startswith(b"\x89PNG")


# -- output names that say what is written ----------------------------------------------------

WRONG_NAME = {
    "render-jpg": (["render", "{bundle}", "-o", "{d}/k.jpg"], "-o", ".png"),
    "render-turntable": (["render", "{bundle}", "-o", "{d}/k.png", "--turntable", "{d}/t.gif"],
                         "--turntable", ".mp4"),
    "preview-jpeg": (["preview", "{store}", "-o", "{d}/s.jpeg"], "-o", ".png"),
    "evaluate": (["evaluate-compression", "{store}", "-o", "{d}/rd.svg"], "-o", ".png"),
    "quilt-map": (["quilt-image", "{png}", "-o", "{d}/q.png", "--map", "{d}/m.png"], "--map",
                  ".qmap.npz"),
    "quilt-seams": (["quilt-image", "{png}", "-o", "{d}/q.png", "--seams", "{d}/s.tif"],
                    "--seams", ".png"),
    "synthesize": (["synthesize", "{bundle}", "-o", "{d}/m.npy"], "-o", ".qmap.npz"),
    "synthesize-preview": (["synthesize", "{bundle}", "--preview", "{d}/p.jpg"], "--preview",
                           ".png"),
    "sample": (["sample", "--size", "8", "-o", "{d}/s.btf"], "-o", ".btf.zarr"),
    "import": (["import", "{store}", "-o", "{d}/copy"], "-o", ".btf.zarr"),
    "compress": (["compress", "{store}", "-o", "{d}/c.zip"], "-o", ".btfc"),
    "export": (["export", "{bundle}", "--single-file", "{d}/page.txt"], "--single-file",
               ".html"),
}  # fmt: skip


@pytest.mark.parametrize(("args", "option", "ending"), WRONG_NAME.values(), ids=WRONG_NAME.keys())
def test_an_output_name_with_another_ending_is_refused(capsys, inputs, args, option, ending):
    before = sorted(p.name for p in inputs.dir.iterdir())
    names = vars(inputs) | {"d": inputs.dir}
    code, err = cli(capsys, *(a.format(**names) for a in args))
    assert code == 2, err
    assert f": {option}: " in err and f"expected a name ending in {ending}" in err, err
    assert sorted(p.name for p in inputs.dir.iterdir()) == before
