"""The README is a test: its command line and its Python section run as written, in order, in an
empty folder, and each command writes what it names.

The inputs a user brings (a measured zip, a photograph) are made first, under the README's names.
"""

from __future__ import annotations

import functools
import io
import itertools
import os
import re
import shlex
import signal
import subprocess
import sys
import threading
import urllib.request
import zipfile
from collections.abc import Callable
from concurrent.futures import Future, ThreadPoolExecutor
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


#: Commands that write into their first argument: ``synthesize`` stores its Quilting Map in the
#: bundle (unless ``-o`` names a file for it).
IN_PLACE = ("synthesize",)


def _writes(argv: list[str]) -> set[str]:
    out = {os.path.normpath(p) for p in outputs(argv)}
    if argv[1] in IN_PLACE and not out:
        out.add(os.path.normpath(argv[2]))
    return out


def _overlap(a: set[str], b: set[str]) -> bool:
    """Whether a path of ``a`` is one of ``b`` or in one of its folders, or holds one."""
    return any(p == q or p.startswith(q + "/") or q.startswith(p + "/") for p in a for q in b)


def dependencies(commands: list[list[str]], inputs: list[str]) -> list[set[int]]:
    """For each command, the earlier ones it must wait for: those that write a path it reads or
    writes, or read a path it writes (the paths: the user's inputs and what earlier commands
    write, and what lies in them). The others may run at the same time."""
    known = {os.path.normpath(p) for p in inputs}
    seen: list[tuple[set[str], set[str]]] = []  # (reads, writes) of each command so far
    out = []
    for argv in commands:
        writes = _writes(argv)
        tokens = {os.path.normpath(a) for a in argv[2:]} - writes
        reads = {t for t in tokens if _overlap({t}, known)}
        out.append(
            {
                i
                for i, (r, w) in enumerate(seen)
                if _overlap(w, reads | writes) or _overlap(r, writes)
            }
        )
        seen.append((reads, writes))
        known |= writes
    return out


def _after(waits: list[Future], slots: threading.Semaphore, fn: Callable[[], None]) -> None:
    for f in waits:
        f.result()  # a command that failed fails those that wait for it
    with slots:
        fn()


def test_the_commands_wait_for_what_they_read():
    cmds = [
        ["btfquilt", "sample", "--size", "8", "-o", "a.btf.zarr"],
        ["btfquilt", "info", "a.btf.zarr"],
        ["btfquilt", "compress", "a.btf.zarr", "-o", "a.btfc"],
        ["btfquilt", "quilt-image", "brick.png", "-o", "big.png"],
        ["btfquilt", "synthesize", "a.btfc", "--size", "64"],  # into the bundle
        ["btfquilt", "render", "a.btfc", "-o", "k.png", "--size", "64x64"],
        ["btfquilt", "export", "--html", "site/", "a.btfc"],
        ["btfquilt", "synthesize", "a.btfc", "-o", "b.qmap.npz"],  # into a file of its own
        ["btfquilt", "sample", "--size", "8", "-o", "a.btf.zarr", "--force"],
        ["btfquilt", "render", "a.btfc", "--qmap", "b.qmap.npz", "-o", "site/k.png"],
    ]
    assert dependencies(cmds, ["brick.png"]) == [
        set(), {0}, {0}, set(), {2}, {2, 4}, {2, 4}, {2, 4}, {0, 1, 2}, {2, 4, 6, 7},
    ]  # fmt: skip


def _command(argv: list[str], folder: Path, env: dict[str, str]) -> None:
    runnable = [str(BTFQUILT), *argv[1:]]
    if argv[1] == "view":
        _view(runnable, folder, env)
        return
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


def test_every_command_runs_as_written(tmp_path):
    """Each command as soon as those it depends on have ended (:func:`dependencies`), as many
    at once as there are cores."""
    folder = tmp_path / "user"
    folder.mkdir()
    inputs = ["UBO_CORDUROY256.zip", "brick.png"]
    measured_zip(folder / inputs[0])
    photograph(folder / inputs[1])
    env = {**os.environ, "DISPLAY": "", "WAYLAND_DISPLAY": ""}
    argvs = commands()
    slots = threading.Semaphore(os.cpu_count() or 1)
    with ThreadPoolExecutor(len(argvs)) as pool:
        runs: list[Future] = []
        for argv, deps in zip(argvs, dependencies(argvs, inputs), strict=True):
            job = functools.partial(_command, argv, folder, env)
            runs.append(pool.submit(_after, [runs[i] for i in sorted(deps)], slots, job))
        for f in runs:  # the first failure as written
            f.result()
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
