"""Stores on object storage: ``s3://`` URLs against moto's S3-compatible server, a process on
loopback (servers.py), for ``sample``, ``import``, ``info`` and ``compress``, in memory and over
a running Dask cluster whose workers read their tiles from the bucket. The credentials are the
environment's; the secret key never shows in an output, an error, a store or a bundle."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest

from btfquilt.compress import load_bundle

from .servers import Cluster, s3_server
from .test_tiled import _close

pytest.importorskip("s3fs")

SECRET = "btfquilt-secret-5c1e8d0a"
BTFQUILT = [sys.executable, "-m", "btfquilt"]
SAMPLE = ["sample", "--material", "pebbles", "--size", "16", "--directions", "uniform-12",
          "--supersample", "1"]  # fmt: skip
#: A light order and view weights that 12 directions determine.
COMPRESS = ["--no-holdout", "--light-order", "3", "--view-components", "8"]


@pytest.fixture(scope="module")
def s3(tmp_path_factory):
    with s3_server(tmp_path_factory.mktemp("moto"), SECRET) as env:
        yield {**os.environ, **env}


def run(env: dict[str, str], *args: str) -> subprocess.CompletedProcess:
    r = subprocess.run([*BTFQUILT, *args], capture_output=True, text=True, env=env, timeout=300)
    assert SECRET not in r.stdout + r.stderr
    return r


def run_all(*calls: tuple[dict[str, str], list[str]]) -> list[subprocess.CompletedProcess]:
    """:func:`run` of each ``(env, args)``, all at the same time (commands that do not depend
    on each other); the results in order."""
    with ThreadPoolExecutor(len(calls)) as pool:
        return list(pool.map(lambda call: run(call[0], *call[1]), calls))


def _objects(env: dict[str, str]) -> dict[str, bytes]:
    import boto3

    s3 = boto3.client(
        "s3", endpoint_url=env["AWS_ENDPOINT_URL"], aws_access_key_id=env["AWS_ACCESS_KEY_ID"],
        aws_secret_access_key=SECRET, region_name="us-east-1",
    )  # fmt: skip
    keys = [o["Key"] for o in s3.list_objects_v2(Bucket="btf").get("Contents", [])]
    return {k: s3.get_object(Bucket="btf", Key=k)["Body"].read() for k in keys}


def _no_secret_in(folder: Path) -> None:
    for f in folder.rglob("*"):
        if f.is_file():
            assert SECRET.encode() not in f.read_bytes(), f


@pytest.fixture(scope="module")
def stores(s3, tmp_path_factory) -> tuple[Path, subprocess.CompletedProcess]:
    """The same sample twice, made at once by ``sample``: a local store, and
    ``s3://btf/t.btf.zarr`` (with ``--json``; its run, for test_store_on_s3 to check)."""
    local = tmp_path_factory.mktemp("stores") / "t.btf.zarr"
    made, remote = run_all((s3, [*SAMPLE, "-o", str(local)]),
                           (s3, [*SAMPLE, "-o", "s3://btf/t.btf.zarr", "--json"]))  # fmt: skip
    assert made.returncode == 0, made.stderr
    return local, remote


@pytest.mark.slow
def test_store_on_s3(s3, stores, tmp_path) -> None:
    """sample and import into the bucket, info and --verify of it, compress from it: the same
    values and the same bundle as from the local store."""
    local, r = stores
    assert r.returncode == 0, r.stderr
    assert json.loads(r.stdout)["output"] == "s3://btf/t.btf.zarr"
    # What needs only the two stores, at once.
    r, info, mine, verified, *compressed = run_all(
        (s3, ["import", str(local), "-o", "s3://btf/i.btf.zarr"]),
        (s3, ["info", "s3://btf/t.btf.zarr", "--json"]),
        (s3, ["info", str(local), "--json"]),
        (s3, ["info", "--verify", "file://" + str(local)]),
        *((s3, ["compress", src, "-o", str(tmp_path / out), *COMPRESS, "--json"])
          for src, out in (("s3://btf/t.btf.zarr", "s.btfc"), (str(local), "l.btfc"))),
    )  # fmt: skip
    assert r.returncode == 0, r.stderr
    keys = _objects(s3)
    assert "t.btf.zarr/zarr.json" in keys and "i.btf.zarr/data/c/0/0/0/0/0" in keys
    assert not [k for k in keys if ".btfquilt-" in k]  # the temporary prefixes are gone
    assert not [k for k, v in keys.items() if SECRET.encode() in v]

    info, mine = json.loads(info.stdout), json.loads(mine.stdout)
    assert info["shape"] == mine["shape"] and info["mean_rgb"] == mine["mean_rgb"]
    r = verified
    assert r.returncode == 0 and "every CRC-32C checksum matched" in r.stdout
    r = run(s3, "info", "--verify", "s3://btf/i.btf.zarr")
    assert r.returncode == 0 and "every CRC-32C checksum matched" in r.stdout, r.stderr

    for r in compressed:
        assert r.returncode == 0, r.stderr
    a, b = load_bundle(tmp_path / "s.btfc"), load_bundle(tmp_path / "l.btfc")
    assert a.coefficients.tobytes() == b.coefficients.tobytes()
    _no_secret_in(tmp_path)
    _no_secret_in(local.parent)


@pytest.mark.slow
def test_errors_on_s3(s3, stores) -> None:
    """One line each, naming the URL, never the secret; nothing written."""
    cases = [
        (["info", "s3://btf/none.btf.zarr"], "no zarr.json there"),
        ([*SAMPLE, "-o", "s3://no-bucket/x.btf.zarr"], "no such bucket"),
        (["info", "s3://key:secret@btf/t.btf.zarr"], "credentials in it is refused"),
        ([*SAMPLE, "-o", "s3://btf/x.png"], "expected a name ending in .btf.zarr"),
    ]
    # Each case, a second write of the bucket's store and an unreachable service, at once.
    *errors, again, unreachable = run_all(
        *((s3, args) for args, _ in cases),
        (s3, [*SAMPLE, "-o", "s3://btf/t.btf.zarr"]),  # written by `sample` (stores)
        ({**s3, "AWS_ENDPOINT_URL": "http://127.0.0.1:9"}, ["info", "s3://btf/e.btf.zarr"]),
    )
    for (args, words), r in zip(cases, errors, strict=True):
        assert r.returncode == 2, (args, r.stderr)
        lines = r.stderr.strip().splitlines()
        assert len(lines) == 1 and words in lines[0], (args, r.stderr)
        assert "secret@" not in r.stderr
    assert stores[1].returncode == 0
    r = again
    assert r.returncode == 2 and "already exists (use --force" in r.stderr
    r = unreachable
    assert r.returncode == 2 and "cannot connect to the storage service" in r.stderr, r.stderr
    assert not [k for k in _objects(s3) if k.startswith(("x.", ".x"))]


@pytest.mark.slow
def test_cluster_reads_from_s3(s3, stores, tmp_path) -> None:
    """compress s3://... --scheduler tcp://...: the workers read the tiles from the bucket (the
    credentials from their environment); the model is the local in-memory one."""
    local, _ = stores
    out = tmp_path / "c.btfc"
    with Cluster(env=s3) as cluster, ThreadPoolExecutor(1) as pool:
        # The in-memory model while the cluster starts and computes.
        in_memory = pool.submit(
            run, s3, "compress", str(local), "-o", str(tmp_path / "m.btfc"), *COMPRESS
        )
        cluster.start(tmp_path)
        cluster.add_workers(2, "1GiB")
        r = run(s3, "compress", "s3://btf/t.btf.zarr", "-o", str(out), *COMPRESS,
                "--tile", "8", "--scheduler", cluster.address)  # fmt: skip
        assert r.returncode == 0, r.stderr
        assert in_memory.result().returncode == 0
        logs = b"".join(p.read_bytes() for p in cluster.logs)
    assert SECRET.encode() not in logs
    _close(load_bundle(out), load_bundle(tmp_path / "m.btfc"))
    _no_secret_in(tmp_path)
