"""``btfquilt compress --scheduler tcp://...`` against a running Dask cluster: a scheduler and
workers started as ``dask scheduler`` and ``dask worker`` processes on loopback (servers.py), the
command run as a user runs it, in a process of its own."""

from __future__ import annotations

import json
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from interrupt import OnTerminal, bar_count

from btfquilt.btf import BTFWriter, open_btf
from btfquilt.compress import compress, load_bundle, preset
from btfquilt.compress.run import CONNECT_TIMEOUT
from btfquilt.compress.tiled import LOST_TIMEOUT
from btfquilt.directions import ubo2003

from .servers import Cluster, free_port
from .test_tiled import _close

pytest.importorskip("distributed")

BTFQUILT = [sys.executable, "-m", "btfquilt"]
#: What the command may take beyond its own timeouts to say so (start-up, a loaded machine).
SLACK = 20.0


def synthetic_store(path: Path, size: int) -> int:
    """A size x size texel BTF at the 81 x 81 UBO2003 directions (a cosine lobe per texel,
    view-dependent tint); returns its dense size in bytes as float32."""
    rng = np.random.default_rng(7)
    dirs = ubo2003()
    normal = rng.normal(0, 0.3, (size, size, 2))
    n = np.concatenate([normal, np.ones((size, size, 1))], axis=-1)
    n /= np.linalg.norm(n, axis=-1, keepdims=True)
    albedo = rng.uniform(0.1, 0.8, (size, size, 3))
    cos = np.clip(np.einsum("lc,hwc->lhw", dirs.vectors, n), 0, None)
    with BTFWriter(path, dirs, dirs, (size, size)) as w:
        for v, d in enumerate(dirs.vectors):
            tint = np.array([1.0, 0.8 + 0.2 * d[2], 0.6 + 0.4 * d[2]])
            w.write_view(v, (cos[..., None] * albedo * tint).astype(np.float32))
    return 81 * 81 * size * size * 3 * 4


def compress_cmd(store: Path | str, out: Path, address: str, *extra: str) -> list[str]:
    return [*BTFQUILT, "compress", str(store), "-o", str(out), "--no-holdout", "--tile", "40",
            "--scheduler", address, *extra]  # fmt: skip


@pytest.fixture(scope="module")
def store(tmp_path_factory) -> tuple[Path, int]:
    path = tmp_path_factory.mktemp("cluster") / "s80.btf.zarr"
    return path, synthetic_store(path, 80)


#: Below the 80 x 80 store's 504 MB as float32, above what a worker holds with btfquilt loaded
#: and a task's tile.
MEMORY_LIMIT = "400MiB"


@pytest.fixture(scope="module")
def cluster(tmp_path_factory):
    with Cluster() as c:
        c.start(tmp_path_factory.mktemp("logs"))
        c.add_workers(2, MEMORY_LIMIT)
        yield c


@pytest.mark.slow
def test_cli_on_a_running_cluster(store, cluster, tmp_path) -> None:
    """The bundle is the in-memory path's model; no worker went over its limit (the nanny
    would have restarted it under a new address); progress shows as the tasks complete."""
    path, dense = store
    assert 400 * 2**20 < dense
    before = cluster.workers()
    out = tmp_path / "c.btfc"
    with OnTerminal(compress_cmd(path, out, cluster.address)) as run:
        run.wait_for(*bar_count("fit lights", 1), timeout=120)
        code, text = run.finish(timeout=300)
    assert code == 0, text
    assert cluster.workers() == before
    _close(load_bundle(out), compress(open_btf(path), preset("balanced")))


def _run(cmd: list[str], timeout: float) -> tuple[subprocess.CompletedProcess, float]:
    t = time.monotonic()
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout)
    return r, time.monotonic() - t


def _one_line_error(r: subprocess.CompletedProcess, *words: str) -> None:
    assert r.returncode == 2, r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("btfquilt compress: error: "), r.stderr
    for w in words:
        assert w in lines[0], lines[0]


def test_unreachable_refusing_and_empty_schedulers(pebbles16_24, tmp_path) -> None:
    """A closed port, a server that is not Dask, and a scheduler without workers: each a
    one-line error within its stated time, nothing written."""
    path = pebbles16_24
    out = tmp_path / "x.btfc"
    closed = free_port()
    r, took = _run(compress_cmd(path, out, f"tcp://127.0.0.1:{closed}"), 60)
    _one_line_error(r, "--scheduler", "cannot reach")
    assert took < CONNECT_TIMEOUT + SLACK

    silent = socket.socket()  # accepts connections, says nothing
    silent.bind(("127.0.0.1", 0))
    silent.listen(8)
    try:
        r, took = _run(compress_cmd(path, out, f"tcp://127.0.0.1:{silent.getsockname()[1]}"), 90)
    finally:
        silent.close()
    _one_line_error(r, "--scheduler", "cannot connect")
    assert took < 2 * CONNECT_TIMEOUT + SLACK

    with Cluster() as empty:
        empty.start(tmp_path)
        r, took = _run(compress_cmd(path, out, empty.address), 90)
    _one_line_error(r, "has no workers")
    assert took < 2 * CONNECT_TIMEOUT + SLACK
    assert not out.exists() and not [p for p in tmp_path.iterdir() if ".btfc" in p.name]


@pytest.mark.slow
def test_workers_of_another_version_are_refused(pebbles16_24, tmp_path) -> None:
    """A worker whose btfquilt is another version (its package metadata first on its path)."""
    path = pebbles16_24
    fake = tmp_path / "site" / "btfquilt-9.9.9.dist-info"
    fake.mkdir(parents=True)
    (fake / "METADATA").write_text("Metadata-Version: 2.1\nName: btfquilt\nVersion: 9.9.9\n")
    with Cluster() as c:
        c.start(tmp_path)
        c.add_workers(1, "1GiB", env={"PYTHONPATH": str(fake.parent)})
        r, _ = _run(compress_cmd(path, tmp_path / "x.btfc", c.address), 120)
    _one_line_error(r, "another btfquilt", "9.9.9", "0.1.0")
    assert not (tmp_path / "x.btfc").exists()


@pytest.mark.slow
def test_workers_lost_mid_run(store, tmp_path) -> None:
    path, _ = store
    out = tmp_path / "c.btfc"
    with Cluster() as c:
        c.start(tmp_path)
        workers = c.add_workers(2, "1GiB")
        with OnTerminal(compress_cmd(path, out, c.address)) as run:
            run.wait_for(*bar_count("fit lights", 1), timeout=120)
            c.stop_workers(workers)
            t = time.monotonic()
            code, text = run.finish(timeout=120)
            took = time.monotonic() - t
    assert code == 2, text
    last = text.strip().splitlines()[-1]
    assert "btfquilt compress: error: --scheduler: the Dask scheduler has no workers" in last
    assert "Traceback" not in text
    assert took < LOST_TIMEOUT + SLACK
    assert not out.exists()


@pytest.mark.slow
def test_ctrl_c_cancels_the_clusters_tasks(store, cluster, tmp_path) -> None:
    path, _ = store
    out = tmp_path / "c.btfc"
    with OnTerminal(compress_cmd(path, out, cluster.address)) as run:
        run.wait_for(*bar_count("fit lights", 1), timeout=120)
        run.send_signal(signal.SIGINT)
        code, text = run.finish(timeout=60)
    assert code == 130, text
    assert "interrupted" in text and "Traceback" not in text
    deadline = time.monotonic() + 20
    while cluster.tasks() and time.monotonic() < deadline:
        time.sleep(0.5)
    assert cluster.tasks() == 0
    assert not out.exists()


def test_several_materials_in_one_call(pebbles16_24, tmp_path, capsys) -> None:
    """One line per material; one that fails does not stop the others; the exit status and the
    last line say which failed."""
    from btfquilt.cli import main

    bad = tmp_path / "bad.btf.zarr"
    bad.mkdir()
    out = tmp_path / "out"
    out.mkdir()
    args = ["compress", str(bad), str(pebbles16_24), "-o", str(out), "--no-holdout",
            "--light-order", "3", "--view-components", "8", "--scheduler", "threads"]  # fmt: skip
    assert main(args) == 2
    got = capsys.readouterr()
    lines = got.out.strip().splitlines()
    assert len(lines) == 2 and lines[0].startswith(f"{bad}: failed: ")
    assert lines[1].startswith(f"{pebbles16_24}: ") and "PSNR" in lines[1]
    assert got.err.strip().splitlines()[-1] == (
        f"btfquilt compress: error: 1 of 2 materials failed: {bad}"
    )
    assert (out / "pebbles16-24.btfc").is_dir() and not (out / "bad.btfc").exists()
    assert main([*args, "--force", "--json"]) == 2
    first, second = (json.loads(x) for x in capsys.readouterr().out.strip().splitlines())
    assert first["input"] == str(bad) and "error" in first
    assert second["output"] == str(out / "pebbles16-24.btfc")
