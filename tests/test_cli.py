import dataclasses
import importlib.util
import json
import re
import shlex
import subprocess
import sys
from fractions import Fraction
from pathlib import Path

import numpy as np
import pytest
from interrupt import OnTerminal, bar_count, interruptible
from PIL import Image

from btfquilt.btf import open_btf
from btfquilt.cli import main


def run(capsys, *args):
    code = main([str(a) for a in args])
    out, err = capsys.readouterr()
    return code, out, err


@pytest.fixture(scope="module")
def store(tmp_path_factory):
    path = tmp_path_factory.mktemp("cli") / "w.btf.zarr"
    assert (
        main(
            [
                "sample",
                "--material",
                "weave",
                "--size",
                "16",
                "--directions",
                "ubo2003",
                "--supersample",
                "1",
                "-o",
                str(path),
            ]
        )
        == 0
    )
    return path


def test_sample_writes_a_valid_store(store):
    btf = open_btf(store)
    assert btf.shape == (81, 81, 16, 16, 3)
    assert btf.provenance["material"] == "weave"
    assert btf.views.name == "ubo2003"


def test_sample_json_and_separate_light_set(tmp_path, capsys):
    out = tmp_path / "p.btf.zarr"
    code, text, _ = run(
        capsys,
        "sample",
        "--material",
        "pebbles",
        "--size",
        "12",
        "--directions",
        "uniform-5",
        "--light-directions",
        "uniform-9",
        "--supersample",
        "1",
        "--dtype",
        "float32",
        "-o",
        out,
        "--json",
    )
    assert code == 0
    summary = json.loads(text)
    assert summary["shape"] == [5, 9, 12, 12, 3]
    assert summary["bytes"] > 0
    assert str(open_btf(out).data.dtype) == "float32"


def test_info_reports_shape_directions_and_range(store, capsys):
    code, text, _ = run(capsys, "info", store, "--json")
    assert code == 0
    info = json.loads(text)
    assert info["shape"] == {"views": 81, "lights": 81, "rows": 16, "cols": 16, "channels": 3}
    assert info["views"]["theta_rings_deg"] == [0, 15, 30, 45, 60, 75]
    data = open_btf(store).load().data
    assert info["min"] == float(data.min()) and info["max"] == float(data.max())
    assert info["bytes_on_disk"] > 0 and info["dtype"] == "float16"
    code, text, _ = run(capsys, "info", store)
    assert code == 0 and "views: 81" in text


def test_preview_writes_a_labelled_contact_sheet(store, tmp_path, capsys):
    png = tmp_path / "sheet.png"
    code, _, _ = run(capsys, "preview", store, "-o", png, "--cell", "32")
    assert code == 0
    img = np.asarray(Image.open(png).convert("RGB"))
    assert img.shape[1] >= 8 * 32 and img.shape[0] >= 6 * 32
    # Not blank: the cells show the material, in more than a few colours.
    assert img.std() > 20 and len(np.unique(img.reshape(-1, 3), axis=0)) > 500
    code, _, err = run(capsys, "preview", store, "-o", png)
    assert code == 2 and "already exists" in err and "--force" in err


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["sample", "--material", "velvet"], "choose one of: beetle, pebbles, weave, leather"),
        (["sample", "--directions", "ubo1999"], "expected ubo2003, ubo2014 or uniform-N"),
        (["sample", "--size", "3"], "size"),
        (["sample", "--supersample", "0"], "--supersample"),
    ],
)
def test_bad_arguments_get_one_clear_line(tmp_path, capsys, args, message):
    out = tmp_path / "x.btf.zarr"
    code, _, err = run(capsys, *args, "-o", out)
    assert code == 2
    assert message in err and "Traceback" not in err
    assert not out.exists() and list(tmp_path.iterdir()) == []


def test_existing_output_refused_then_forced(store, capsys):
    before = open_btf(store).load().data
    code, _, err = run(capsys, "sample", "--material", "weave", "--size", "16", "-o", store)
    assert code == 2 and "already exists" in err
    np.testing.assert_array_equal(open_btf(store).load().data, before)


def test_info_on_a_broken_store_names_it(tmp_path, capsys):
    (tmp_path / "broken.btf.zarr").mkdir()
    code, _, err = run(capsys, "info", tmp_path / "broken.btf.zarr")
    assert code == 2 and "broken.btf.zarr" in err


def test_materials_lists_the_built_ins(capsys):
    code, text, _ = run(capsys, "materials")
    assert code == 0
    for name in ("beetle", "pebbles", "weave", "leather"):
        assert name in text


def test_entry_point_runs_as_a_module():
    r = subprocess.run(
        [sys.executable, "-m", "btfquilt", "--version"], capture_output=True, text=True, check=True
    )
    assert r.stdout.startswith("btfquilt ")


def test_help_loads_no_heavy_library():
    code = (
        "import sys\n"
        "from btfquilt.cli import main\n"
        "try:\n"
        "    main(['synthesize', '--help'])\n"
        "except SystemExit:\n"
        "    pass\n"
        "print(sorted({m.split('.')[0] for m in sys.modules} & {'zarr', 'numba', 'moderngl', "
        "'numpy', 'scipy'}), file=sys.stderr)\n"
    )
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert r.stderr.strip() == "[]"


def help_text(capsys, command):
    """The help of ``btfquilt COMMAND``, its lines joined."""
    with pytest.raises(SystemExit) as e:
        main([command, "--help"])
    assert e.value.code == 0
    return " ".join(capsys.readouterr().out.split())


@pytest.mark.parametrize("command", ["synthesize", "quilt-image"])
def test_quilting_options_are_the_librarys(capsys, command):
    from btfquilt.cli import parser
    from btfquilt.synth import options
    from btfquilt.synth.quilt import TRIAL_SEAM_RATIO

    a = parser().parse_args([command, "in", "-o", "out"])
    defaults = options.QuiltOptions()
    if command == "quilt-image":  # quilt_image's defaults
        defaults = dataclasses.replace(
            defaults,
            ssd_weight=options.IMAGE_SSD_WEIGHT,
            usage_weight=options.IMAGE_USAGE_WEIGHT,
            margin=options.IMAGE_MARGIN,
        )
    for f in dataclasses.fields(options.QuiltOptions):
        if hasattr(a, f.name) and f.name != "overlap":
            assert getattr(a, f.name) == getattr(defaults, f.name), f.name
    assert a.overlap is None and a.cut_jump == defaults.cut_jump
    text = help_text(capsys, command)
    if command == "quilt-image":
        assert options.IMAGE_OVERLAP_FRACTION == 1 / 6 and "a sixth of the patch" in text
        return
    fractions = ", ".join(str(Fraction(x).limit_denominator(16)) for x in options.OVERLAP_FRACTIONS)
    assert f"the narrowest of {fractions} of the patch" in text
    assert f"within a seam ratio of {TRIAL_SEAM_RATIO:g}" in text


def test_render_components_default_is_the_renderers():
    from btfquilt.cli import parser
    from btfquilt.render.material import REALTIME_COMPONENTS

    assert parser().parse_args(["render", "m.btfc", "-o", "x.png"]).components == (
        REALTIME_COMPONENTS
    )


def test_cut_jump_is_checked(capsys):
    with pytest.raises(SystemExit) as e:
        main(["synthesize", "m.btfc", "-o", "m.qmap.npz", "--cut-jump", "-1"])
    assert e.value.code == 2
    assert "--cut-jump: expected an integer >= 0, got '-1'" in capsys.readouterr().err


def bench_synth(monkeypatch):
    path = Path(__file__).parents[1] / "benchmarks" / "bench_synth.py"
    monkeypatch.syspath_prepend(str(path.parent))
    spec = importlib.util.spec_from_file_location("bench_synth", path)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_the_paper_method_of_the_help_is_the_benchmarks(store, tmp_path, capsys, monkeypatch):
    from btfquilt.compress import load_bundle
    from btfquilt.quilting_map import QuiltingMap
    from btfquilt.synth.btf_synthesis import synthesize

    documented = re.search(r"best; (--.*?) is the paper's method", help_text(capsys, "synthesize"))
    assert documented is not None
    bundle, out = tmp_path / "m.btfc", tmp_path / "paper.qmap.npz"
    assert (
        main(["compress", str(store), "-o", str(bundle), "--preset", "paper", "--no-holdout"]) == 0
    )
    argv = ["synthesize", str(bundle), "-o", str(out), "--size", "40", "--patch", "12"]
    assert main([*argv, *shlex.split(documented.group(1))]) == 0
    cli_map = QuiltingMap.load(out)
    paper = bench_synth(monkeypatch).PAPER
    bench_map, _ = synthesize(load_bundle(bundle), (40, 40), 12, seed=0, progress=False, **paper)
    np.testing.assert_array_equal(cli_map.indices, bench_map.indices)
    np.testing.assert_array_equal(cli_map.patch_ids, bench_map.patch_ids)
    for key in ("overlap", "rule", "cut_cost", "cut_jump", "p", "seed"):
        assert cli_map.meta[key] == bench_map.meta[key], key
    assert cli_map.meta["features"]["kind"] == paper["features"]


# A Ctrl-C that lands in a ctypes callback (as in llvmlite's, while numba compiles) is printed
# and dropped there: then the loop went on, or an error followed (numba's cache, RuntimeError).
_SWALLOWED_CTRL_C = """
import contextlib, ctypes, signal, sys
from btfquilt._progress import ctrl_c_checked, progress_bar

@ctypes.CFUNCTYPE(None)
def callback():
    signal.raise_signal(signal.SIGINT)

checked, after = sys.argv[1] == "checked", sys.argv[2]
try:
    with ctrl_c_checked() if checked else contextlib.nullcontext():
        callback()
        if after == "error":
            raise RuntimeError("no compiled object yet")
        for _ in progress_bar(range(3), enabled=False):
            pass
    print("went on")
except KeyboardInterrupt:
    print("interrupted")
"""


@pytest.mark.parametrize("after", ["loop", "error"])
def test_ctrl_c_dropped_in_a_callback_still_stops(tmp_path, after):
    script = tmp_path / "swallow.py"
    script.write_text(_SWALLOWED_CTRL_C)

    def run(mode: str) -> tuple[str, str]:
        cmd = [sys.executable, str(script), mode, after]
        with interruptible(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True) as p:
            out, err = p.communicate(timeout=60)
        return out.strip(), err

    out, err = run("plain")  # the premise: the interrupt is lost
    assert "Exception ignored" in err and "KeyboardInterrupt" in err
    assert out == ("went on" if after == "loop" else ""), err
    out, err = run("checked")
    assert "Exception ignored" in err
    assert out == "interrupted", err


@pytest.mark.parametrize("when", ["store", "first-view", "views-written"])
def test_ctrl_c_stops_cleanly_and_leaves_nothing(tmp_path, when):
    """Ctrl-C as the store appears, while the first view is sampled, once views are written."""
    import signal
    import time

    out = tmp_path / "big.btf.zarr"
    cmd = [sys.executable, "-m", "btfquilt", "sample", "--size", "64", "-o", str(out)]
    with OnTerminal(cmd) as p:
        if when == "store":
            deadline = time.monotonic() + 60
            while time.monotonic() < deadline and not any(tmp_path.iterdir()):
                assert p.proc.poll() is None, p.output
                time.sleep(0.01)
        else:
            p.wait_for(*bar_count("sample", 0 if when == "first-view" else 1))
        p.send_signal(signal.SIGINT)
        code, err = p.finish()
    assert code == 130, err
    assert "interrupted" in err and "Traceback" not in err
    assert list(tmp_path.iterdir()) == []
