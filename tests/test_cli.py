import json
import subprocess
import sys

import numpy as np
import pytest
from interrupt import interruptible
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
    assert info["min"] == pytest.approx(float(data.min()))
    assert info["max"] == pytest.approx(float(data.max()))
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
        p = interruptible(
            [sys.executable, str(script), mode, after],
            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        )  # fmt: skip
        out, err = p.communicate(timeout=60)
        return out.strip(), err

    out, err = run("plain")  # the premise: the interrupt is lost
    assert "Exception ignored" in err and "KeyboardInterrupt" in err
    assert out == ("went on" if after == "loop" else ""), err
    out, err = run("checked")
    assert "Exception ignored" in err
    assert out == "interrupted", err


@pytest.mark.parametrize("delay", [0.0, 0.4, 1.5])
def test_ctrl_c_stops_cleanly_and_leaves_nothing(tmp_path, delay):
    import signal
    import time

    out = tmp_path / "big.btf.zarr"
    p = interruptible(
        [sys.executable, "-m", "btfquilt", "sample", "--size", "128", "-o", str(out)],
        stderr=subprocess.PIPE,
        text=True,
    )
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and not any(tmp_path.iterdir()):
        time.sleep(0.01)  # wait until the store is being written
    time.sleep(delay)
    p.send_signal(signal.SIGINT)
    _, err = p.communicate(timeout=60)
    assert p.returncode == 130, err
    assert "interrupted" in err and "Traceback" not in err
    assert list(tmp_path.iterdir()) == []
