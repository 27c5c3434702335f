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
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest
from interrupt import OnTerminal, bar_count

from btfquilt.btf import open_btf
from btfquilt.compress import compress, load_bundle, preset
from btfquilt.compress.run import CONNECT_TIMEOUT
from btfquilt.compress.tiled import LOST_TIMEOUT

from .servers import Cluster, free_port
from .synthetic import synthetic_store
from .test_tiled import _close

pytest.importorskip("distributed")

BTFQUILT = [sys.executable, "-m", "btfquilt"]
#: What the command may take beyond its own timeouts to say so (start-up, a loaded machine).
SLACK = 20.0


def compress_cmd(
    store: Path | str, out: Path, address: str, *extra: str, tile: int = 24
) -> list[str]:
    return [*BTFQUILT, "compress", str(store), "-o", str(out), "--no-holdout", "--tile", str(tile),
            "--scheduler", address, *extra]  # fmt: skip


#: Below the 80 x 80 store's 504 MB as float32 (conftest's ``store80``), above what a worker
#: holds with btfquilt loaded, its kernels compiled (up to 280 MiB on a fresh clone, whose
#: kernel cache is empty) and a task's 24 x 24 tile (45 MB as float32); the nanny restarts a
#: worker at 95 % of it.
MEMORY_LIMIT_MIB = 460
MEMORY_LIMIT = f"{MEMORY_LIMIT_MIB}MiB"


@pytest.fixture(scope="module")
def store40(tmp_path_factory) -> Path:
    """A 40 x 40 texel synthetic store (126 MB dense): for runs that are stopped after their
    first tile, not compared. With ``tile=20`` the run has 4 tiles of fit: its first one done,
    the others (and the texel PCA) are still to run."""
    path = tmp_path_factory.mktemp("cluster") / "s40.btf.zarr"
    synthetic_store(path, 40)
    return path


@pytest.fixture(scope="module")
def cluster(tmp_path_factory):
    with Cluster() as c:
        c.start(tmp_path_factory.mktemp("logs"))
        c.add_workers(2, MEMORY_LIMIT)
        yield c


@pytest.mark.slow
def test_cli_on_a_running_cluster(store80, cluster, tmp_path) -> None:
    """The bundle is the in-memory path's model; no worker went over its limit (the nanny
    would have restarted it under a new address); progress shows as the tasks complete."""
    path, dense = store80
    assert MEMORY_LIMIT_MIB * 2**20 < dense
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
    one-line error within its stated time, nothing written. The three commands run at once
    (each waits on its own timeout), each timed from its own start."""
    path = pebbles16_24
    outs = [tmp_path / f"{name}.btfc" for name in ("closed", "silent", "empty")]
    silent = socket.socket()  # accepts connections, says nothing
    silent.bind(("127.0.0.1", 0))
    silent.listen(8)
    try:
        with Cluster() as empty, ThreadPoolExecutor(3) as pool:
            closed = free_port()
            while closed == empty.port:  # the scheduler's, not listening yet
                closed = free_port()
            addresses = [f"tcp://127.0.0.1:{closed}", f"tcp://127.0.0.1:{silent.getsockname()[1]}"]
            runs = [pool.submit(_run, compress_cmd(path, outs[0], addresses[0]), 60),
                    pool.submit(_run, compress_cmd(path, outs[1], addresses[1]), 90)]  # fmt: skip
            empty.start(tmp_path)
            runs.append(pool.submit(_run, compress_cmd(path, outs[2], empty.address), 90))
            (r_closed, t_closed), (r_silent, t_silent), (r_empty, t_empty) = (
                f.result() for f in runs
            )
    finally:
        silent.close()
    _one_line_error(r_closed, "--scheduler", "cannot reach")
    assert t_closed < CONNECT_TIMEOUT + SLACK
    _one_line_error(r_silent, "--scheduler", "cannot connect")
    assert t_silent < 2 * CONNECT_TIMEOUT + SLACK
    _one_line_error(r_empty, "has no workers")
    assert t_empty < 2 * CONNECT_TIMEOUT + SLACK
    assert not any(out.exists() for out in outs)
    assert not [p for p in tmp_path.iterdir() if ".btfc" in p.name]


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
def test_workers_lost_mid_run(store40, tmp_path) -> None:
    out = tmp_path / "c.btfc"
    with Cluster() as c:
        c.start(tmp_path)
        workers = c.add_workers(2, "1GiB")
        with OnTerminal(compress_cmd(store40, out, c.address, tile=20)) as run:
            run.wait_for(*bar_count("fit lights", 1), timeout=120)
            assert c.tasks(), "the run ended before its workers were stopped"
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
def test_ctrl_c_cancels_the_clusters_tasks(store40, cluster, tmp_path) -> None:
    out = tmp_path / "c.btfc"
    with OnTerminal(compress_cmd(store40, out, cluster.address, tile=20)) as run:
        run.wait_for(*bar_count("fit lights", 1), timeout=120)
        assert cluster.tasks(), "the run's tasks ended before Ctrl-C"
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
