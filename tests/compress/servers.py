"""Real servers on loopback for the cluster and object-storage tests: a Dask scheduler and its
workers (``dask scheduler``, ``dask worker``) and an S3-compatible server (moto's server mode),
each a process of its own, stopped when the block ends. No mocks: the command under test talks
to them over TCP as it would to a cluster and a bucket elsewhere."""

from __future__ import annotations

import contextlib
import os
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

BIN = Path(sys.executable).parent
#: Seconds a server may take to start on a busy machine.
START_TIMEOUT = 60.0


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _wait_port(port: int, proc: subprocess.Popen, what: str) -> None:
    deadline = time.monotonic() + START_TIMEOUT
    while time.monotonic() < deadline:
        if proc.poll() is not None:
            raise AssertionError(f"{what} exited with {proc.returncode}")
        with contextlib.suppress(OSError):
            socket.create_connection(("127.0.0.1", port), timeout=1).close()
            return
        time.sleep(0.2)
    raise AssertionError(f"{what} did not listen on port {port} in {START_TIMEOUT} s")


def _stop(proc: subprocess.Popen) -> None:
    """End ``proc`` and what it started (its own process group)."""
    if proc.poll() is None:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(proc.pid, signal.SIGTERM)
        try:
            proc.wait(15)
        except subprocess.TimeoutExpired:
            with contextlib.suppress(ProcessLookupError):
                os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()


class Cluster:
    """A scheduler on a free loopback port; workers added with :meth:`add_workers`."""

    def __init__(self, env: dict[str, str] | None = None) -> None:
        self.env = {**os.environ, **(env or {})}
        self.port = free_port()
        self.address = f"tcp://127.0.0.1:{self.port}"
        self.procs: list[subprocess.Popen] = []
        self.logs: list[Path] = []

    def _start(self, args: list[str], log: Path, env: dict[str, str]) -> subprocess.Popen:
        f = open(log, "wb")
        proc = subprocess.Popen(
            [str(BIN / "dask"), *args], stdout=f, stderr=subprocess.STDOUT, env=env,
            start_new_session=True,
        )  # fmt: skip
        f.close()
        self.procs.append(proc)
        self.logs.append(log)
        return proc

    def start(self, logs: Path) -> Cluster:
        self.logdir = logs
        proc = self._start(
            ["scheduler", "--host", "127.0.0.1", "--port", str(self.port), "--no-dashboard",
             "--no-show"],
            logs / "scheduler.log", self.env,
        )  # fmt: skip
        _wait_port(self.port, proc, "dask scheduler")
        return self

    def add_workers(
        self, n: int, memory_limit: str, env: dict[str, str] | None = None
    ) -> subprocess.Popen:
        """``n`` worker processes (one thread each) under one nanny command; waits until every
        worker of the cluster has registered."""
        expected = len(self.workers()) + n
        proc = self._start(
            ["worker", self.address, "--nworkers", str(n), "--nthreads", "1", "--memory-limit",
             memory_limit, "--no-dashboard", "--host", "127.0.0.1"],
            self.logdir / f"workers-{len(self.procs)}.log", {**self.env, **(env or {})},
        )  # fmt: skip
        deadline = time.monotonic() + START_TIMEOUT
        while len(self.workers()) < expected:
            if proc.poll() is not None or time.monotonic() > deadline:
                raise AssertionError(f"workers did not start: {self.logs[-1].read_text()[-2000:]}")
            time.sleep(0.3)
        return proc

    def stop_workers(self, proc: subprocess.Popen) -> None:
        _stop(proc)

    @contextlib.contextmanager
    def client(self) -> Iterator:
        from distributed import Client

        with Client(self.address, timeout=30, set_as_default=False) as c:
            yield c

    def workers(self) -> set[str]:
        """The addresses of the workers the scheduler knows."""
        with self.client() as c:
            return set(c.scheduler_info(n_workers=-1)["workers"])

    def tasks(self) -> int:
        """How many tasks the scheduler holds."""
        with self.client() as c:
            # A lambda: pickled by value, the scheduler cannot import this module.
            return int(c.run_on_scheduler(lambda dask_scheduler: len(dask_scheduler.tasks)))

    def __enter__(self) -> Cluster:
        return self

    def __exit__(self, *exc: object) -> None:
        for proc in reversed(self.procs):
            _stop(proc)


@contextlib.contextmanager
def s3_server(logs: Path, secret: str) -> Iterator[dict[str, str]]:
    """moto's S3-compatible server on a free loopback port; yields the environment that points
    the AWS clients at it, with ``secret`` as the secret key, and a bucket ``btf`` made."""
    pytest.importorskip("moto.server")
    boto3 = pytest.importorskip("boto3")
    port = free_port()
    with open(logs / "moto.log", "wb") as f:
        proc = subprocess.Popen(
            [sys.executable, "-m", "moto.server", "-H", "127.0.0.1", "-p", str(port)],
            stdout=f, stderr=subprocess.STDOUT, start_new_session=True,
        )  # fmt: skip
    try:
        _wait_port(port, proc, "moto server")
        env = {
            "AWS_ACCESS_KEY_ID": "btfquilt-test-key",
            "AWS_SECRET_ACCESS_KEY": secret,
            "AWS_ENDPOINT_URL": f"http://127.0.0.1:{port}",
            "AWS_DEFAULT_REGION": "us-east-1",
        }
        s3 = boto3.client(
            "s3", endpoint_url=env["AWS_ENDPOINT_URL"], aws_access_key_id=env["AWS_ACCESS_KEY_ID"],
            aws_secret_access_key=secret, region_name="us-east-1",
        )  # fmt: skip
        s3.create_bucket(Bucket="btf")
        yield env
    finally:
        _stop(proc)
