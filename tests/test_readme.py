"""The README is a test: its command line and its Python section run as written, in order, in an
empty folder, and each command writes what it names.

The inputs a user brings (a measured zip, a photograph) are made first, under the README's names.
"""

from __future__ import annotations

import io
import itertools
import os
import re
import shlex
import signal
import subprocess
import sys
import urllib.request
import zipfile
from pathlib import Path

import numpy as np
import pytest
from interrupt import default_stop_signals
from PIL import Image

README = Path(__file__).resolve().parents[1] / "README.md"
BTFQUILT = Path(sys.executable).with_name("btfquilt")
#: Options whose value is a path the command writes.
OUTPUTS = ("-o", "--output", "--seams", "--turntable", "--html", "--single-file")
SECONDS = 600

pytestmark = pytest.mark.slow


def blocks(language: str, text: str | None = None) -> list[str]:
    return re.findall(rf"```{language}\n(.*?)```", text or README.read_text(), re.DOTALL)


def commands() -> list[list[str]]:
    """The README's ``btfquilt`` command lines (the set-up block of ``make`` is the CI's), but
    those of "On a cluster", which need a cluster and a bucket: tests/compress/test_cluster.py
    and test_object_storage.py run them against real ones."""
    text = README.read_text()
    start = text.index("## On a cluster")
    text = text[:start] + text[text.index("\n## ", start + 1) :]
    out = []
    for block in blocks("sh", text):
        for line in block.splitlines():
            argv = shlex.split(line, comments=True)
            if argv and argv[0] == "btfquilt":
                out.append(argv)
    return out


def measured_zip(path: Path, edge: int = 160) -> None:
    """A UBO2003 image set as the Bonn zip holds it: 81 x 81 JPEGs named by their angles, one
    per view and light (a few distinct images, reused, keep it quick to make)."""
    from btfquilt.directions import ubo2003

    angles = [(round(t), round(p) % 360) for t, p in zip(*ubo2003().degrees(), strict=True)]
    rng = np.random.default_rng(0)
    images = []
    for _ in range(9):
        b = io.BytesIO()
        Image.fromarray(rng.integers(0, 255, (edge, edge, 3), np.uint8)).save(b, "JPEG")
        images.append(b.getvalue())
    with zipfile.ZipFile(path, "w", zipfile.ZIP_STORED) as z:
        for i, (tv, pv) in enumerate(angles):
            for j, (tl, pl) in enumerate(angles):
                name = f"tl{tl:03d} pl{pl:03d} tv{tv:03d} pv{pv:03d}.jpg"
                z.writestr(name, images[(i + j) % 9])


def photograph(path: Path) -> None:
    """Bricks in mortar with noise: a texture that shows its seams."""
    y, x = np.mgrid[0:128, 0:128]
    row = y // 16
    brick = ((y % 16) > 1) & (((x + 16 * (row % 2)) % 32) > 1)
    rng = np.random.default_rng(1)
    base = np.where(brick[..., None], [150, 70, 50], [200, 200, 190]).astype(np.float64)
    pixels = np.clip(base + rng.normal(0, 18, base.shape), 0, 255).astype(np.uint8)
    Image.fromarray(pixels).save(path)


def outputs(argv: list[str]) -> list[str]:
    return [value for option, value in itertools.pairwise(argv) if option in OUTPUTS]


def test_the_readme_names_the_inputs_the_test_makes():
    text = README.read_text()
    assert "UBO_CORDUROY256.zip" in text and "brick.png" in text
    assert len(commands()) >= 10 and blocks("python")


def _view(argv: list[str], folder: Path, env: dict[str, str]) -> None:
    """``view`` serves until Ctrl-C: it must print its URL, serve the page, and stop with 0."""
    proc = subprocess.Popen(argv, cwd=folder, env=env, text=True, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, preexec_fn=default_stop_signals)  # fmt: skip
    try:
        line = proc.stdout.readline() if proc.stdout else ""
        url = re.search(r"http://127\.0\.0\.1:\d+/", line)
        assert url, (line, proc.stderr.read() if proc.stderr and proc.poll() is not None else "")
        with urllib.request.urlopen(url.group(0), timeout=30) as page:
            assert page.status == 200 and b"<canvas" in page.read()
        with urllib.request.urlopen(url.group(0) + "package/material.json", timeout=60) as doc:
            assert doc.status == 200  # the package is written: Ctrl-C now stops the server
        proc.send_signal(signal.SIGINT)
        _out, err = proc.communicate(timeout=120)
        assert proc.returncode == 0, err
        assert "warning" not in err, err
    finally:
        if proc.poll() is None:
            proc.kill()
        proc.communicate()  # and close the pipes


def test_every_command_runs_as_written(tmp_path):
    folder = tmp_path / "user"
    folder.mkdir()
    measured_zip(folder / "UBO_CORDUROY256.zip")
    photograph(folder / "brick.png")
    env = {**os.environ, "DISPLAY": "", "WAYLAND_DISPLAY": ""}
    for argv in commands():
        runnable = [str(BTFQUILT), *argv[1:]]
        if argv[1] == "view":
            _view(runnable, folder, env)
            continue
        run = subprocess.run(runnable, cwd=folder, env=env, capture_output=True, text=True,
                             timeout=SECONDS, stdin=subprocess.DEVNULL)  # fmt: skip
        assert run.returncode == 0, (argv, run.stderr)
        assert "Traceback" not in run.stderr, (argv, run.stderr)
        if argv[1] in ("render", "export", "view"):
            assert "warning" not in run.stderr, (argv, run.stderr)  # the map is the bundle's
        for out in outputs(argv):
            assert (folder / out).exists(), (argv, out)
        if argv[1] == "synthesize":
            from btfquilt.compress.bundle import open_bundle

            assert open_bundle(folder / argv[2]).holds_quilting_map
    knot = np.asarray(Image.open(folder / "knot.png"))
    assert knot.std() > 5  # a well-exposed object, not a black frame


def test_the_python_section_runs_as_written(tmp_path):
    (code,) = blocks("python")
    run = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True,
                         text=True, timeout=SECONDS, stdin=subprocess.DEVNULL)  # fmt: skip
    assert run.returncode == 0, run.stderr
    from btfquilt.compress.bundle import open_bundle

    assert open_bundle(tmp_path / "weave.btfc").holds_quilting_map
    image = np.asarray(Image.open(tmp_path / "weave-knot.png"))
    lit = image[..., :3].max(-1)
    assert np.percentile(lit[lit > 0], 99) / 255 > 0.5
