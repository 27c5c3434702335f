"""Benchmark of compression (issue 3): presets, the paper's method at our budgets, per-view PCA.

Per material (256x256 x 81 x 81 by default, the built-in materials) and preset: ratio, PSNR over
all samples, held-out PSNR next to the raw-interpolation ceiling, compression time (median over
``--repeat`` runs, each in a fresh child process so that its peak memory, ru_maxrss, is its own)
and peak memory against the dense input; then, at 130:1 and 300:1, the paper's method (SH, best
order 3..6, then texel PCA fitted to the budget, half floats) against ours (``balanced``,
``small``) and per-view PCA (Sattler 2003) where it reaches the size; PSNR by light and view
elevation of ``balanced``. The held-out PSNR of each preset is shown beside that of its light fit
alone (no view or texel stage), which separates the fit's interpolation from the rate's error;
then balanced's stages at each of ``--heldout-ratios`` (fitted without the held-out lights) give
the largest ratio whose held-out PSNR is within 1 dB of the ceiling. Prints tables, then one JSON
line.

    python benchmarks/bench_compress.py [--stores DIR] [--materials beetle,pebbles] \
        [--repeat 3] [--crop 0:128,0:128] [--presets-only]
    python benchmarks/bench_compress.py --cluster [--size 256] [--memory-limit 2GiB]

``--cluster``: the first material's store compressed (balanced) in memory, on ``--scheduler
threads`` and on 2 local workers (``dask worker``, 1 thread each, a memory limit below the dense
input), from the local store and from the same store on an S3-compatible server (moto): wall
time, peak memory per worker and bytes moved between workers, one run each.

Stores are ``DIR/MATERIAL-256.btf.zarr`` (made with ``btfquilt sample`` when missing). The
materials ``mitsuba-pebbles`` and ``mitsuba-weave`` are the built-in ones path-traced by Mitsuba 3
(interreflection included) at ``--mitsuba-size`` (``DIR/mitsuba-NAME-SIZE.btf.zarr``, rendered
when missing, see benchmarks/_path_traced.py). The machine is shared: timings are noisy, so
medians are reported.
"""

from __future__ import annotations

import argparse
import json
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

from _path_traced import PREFIX, path_traced_store

BUDGETS = (130.0, 300.0)


def _open(store: str, crop: str | None) -> Any:
    from btfquilt.btf import open_btf

    btf = open_btf(store)
    if crop:
        from btfquilt.io import crop as crop_btf

        btf = crop_btf(btf, crop)
    return btf


def child(
    store: str, crop: str | None, name: str, budget: float | None, order: int, mode: str
) -> dict:
    """One compression in this process. ``mode``: ``report`` (the bundle and every measure of
    ``btfquilt compress``), ``budget`` (the same without the held-out fit), ``time`` (the
    compression alone, for its time and peak memory) or ``heldout`` (the held-out PSNR alone of
    the preset's stages at the ratio ``budget``)."""
    import numpy as np

    from btfquilt.compress import compress, preset
    from btfquilt.compress.run import compress_to_bundle

    btf = _open(store, crop)
    cfg = preset(name)
    if mode == "heldout":  # the preset's stages at another ratio: its held-out PSNR alone
        from btfquilt.compress.config import payload_bytes, resolve
        from btfquilt.compress.run import heldout_psnr

        cfg = cfg.with_(target_ratio=budget)
        ratio = float(np.prod(btf.shape)) / payload_bytes(resolve(cfg, btf.shape), btf.shape)
        return {
            "target_ratio": budget,
            "ratio": round(ratio, 1),
            "psnr_heldout": heldout_psnr(btf, cfg),
        }
    if budget is not None:  # the paper's method at a budget: SH order, texel PCA, half floats
        cfg = cfg.with_(light_order=order, texel_stage="pca", target_ratio=budget)
    from btfquilt.compress import _kernels  # JIT warm-up outside the clock

    _kernels.transfer(np.ones(4, np.float32), _kernels.ENCODE, True)
    if mode == "time":
        t = time.perf_counter()
        compress(btf, cfg, progress=False)
        rep: dict[str, Any] = {"seconds_compress": time.perf_counter() - t}
    else:
        with tempfile.TemporaryDirectory() as tmp:
            out = Path(tmp) / "b.btfc"
            rep = compress_to_bundle(btf, cfg, out, holdout=mode == "report", progress=False)
        if mode == "report" and (cfg.view_stage, cfg.texel_stage) != ("none", "none"):
            rep["psnr_heldout_light_fit"] = light_fit_heldout(btf, cfg)
    rep["peak_rss_mib"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    return rep


def light_fit_heldout(btf: Any, cfg: Any) -> float:
    """Held-out PSNR of the preset's light fit alone (its basis, order and transfer; no view
    or texel stage, half floats): how well the fit interpolates, without the rate's error."""
    from btfquilt.compress.run import heldout_psnr

    light = cfg.with_(view_stage="none", texel_stage="none", quantization="float16")
    return heldout_psnr(btf, light)


def run_child(
    store: str, crop: str | None, name: str, budget: float | None, order: int, mode: str
) -> dict:
    cmd = [sys.executable, __file__, "--child", store, crop or "", name, str(budget or "")]
    r = subprocess.run([*cmd, str(order), mode], capture_output=True, text=True, check=True)
    return json.loads(r.stdout.strip().splitlines()[-1])


def per_view(store: str, crop: str | None) -> list[dict]:
    from btfquilt.compress.evaluate import per_view_pca_bytes, per_view_pca_errors

    btf = _open(store, crop)
    dense = 1
    for s in btf.shape:
        dense *= s
    counts = [1, 2, 3, 4, 6, 8]
    errs = per_view_pca_errors(btf, counts, progress=False)
    return [
        {"components": m, "ratio": dense / per_view_pca_bytes(btf.shape, m), "psnr": e.psnr()}
        for m, e in errs.items()
    ]


SUMMARY = (
    "ratio",
    "psnr",
    "psnr_heldout",
    "psnr_heldout_light_fit",
    "psnr_heldout_raw_interpolation",
    "seconds_median",
    "seconds_runs",
    "peak_rss_mib_max",
    "psnr_by_light_theta",
    "psnr_by_view_theta",
)


def _summary(r: dict) -> dict:
    return {k: r.get(k) for k in SUMMARY}


def _worker_peak() -> int:
    """This worker process's peak resident memory, bytes."""
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024


def _transfers(dask_worker: Any) -> int:
    """Bytes this worker fetched from other workers."""
    return int(sum(t["total"] for t in dask_worker.transfer_incoming_log))


def _timed_cli(args: list[str], env: dict[str, str] | None = None) -> float:
    t = time.perf_counter()
    subprocess.run([sys.executable, "-m", "btfquilt", *args], check=True, env=env,
                   stdout=subprocess.DEVNULL)  # fmt: skip
    return time.perf_counter() - t


def cluster_bench(a: argparse.Namespace) -> None:
    """--cluster: one store compressed (balanced) in memory, on --scheduler threads and on 2
    local workers (1 thread each, a memory limit below the dense input), from a local store and
    from a store on an S3-compatible server (moto, on loopback), in the same run."""
    import os

    sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests"))
    from compress.servers import Cluster, s3_server

    size, limit = a.size, a.memory_limit
    dense = 81 * 81 * size * size * 3 * 4
    tmp = Path(tempfile.mkdtemp(prefix="bench-cluster-"))
    store = Path(a.stores) / f"{a.materials.split(',')[0]}-{size}.btf.zarr"
    if not store.exists():
        _timed_cli(["sample", "--material", a.materials.split(",")[0], "--size", str(size),
                    "-o", str(store)])  # fmt: skip
    base = ["--no-holdout", "--force"]
    tiled = ["--tile", str(a.tile)]  # tiles that fit a worker's memory limit
    rows: dict[str, Any] = {}
    rows["memory"] = {"seconds": _timed_cli(["compress", str(store), "-o", str(tmp / "m.btfc"),
                                             *base])}  # fmt: skip
    threads = ["compress", str(store), "-o", str(tmp / "t.btfc"), "--scheduler", "threads"]
    rows["threads"] = {"seconds": _timed_cli([*threads, *tiled, *base])}
    with s3_server(tmp, "bench-secret") as env:
        env = {**os.environ, **env}
        url = f"s3://btf/{store.name}"
        _timed_cli(["import", str(store), "-o", url], env)
        with Cluster(env=env) as cluster:
            cluster.start(tmp)
            cluster.add_workers(2, limit)
            for name, src in (("cluster", str(store)), ("cluster_s3", url)):
                before = cluster.workers()
                secs = _timed_cli(["compress", src, "-o", str(tmp / f"{name}.btfc"),
                                   "--scheduler", cluster.address, *tiled, *base], env)  # fmt: skip
                with cluster.client() as c:
                    peaks = c.run(_worker_peak)
                    moved = sum(c.run(_transfers).values())
                rows[name] = {
                    "seconds": secs,
                    "peak_mib_per_worker": sorted(round(v / 2**20) for v in peaks.values()),
                    "bytes_between_workers": moved,
                    "workers_restarted": len(before - cluster.workers()),
                }
                # The next run's peaks and transfers are its own: fresh workers.
                with cluster.client() as c:
                    c.restart()
    print(f"\n{store.name}: 81 x 81 x {size} x {size}, dense float32 {dense / 2**20:.0f} MiB; "
          f"2 workers x 1 thread, memory limit {limit}")  # fmt: skip
    print(f"{'path':12} {'time s':>7} {'peak MiB/worker':>16} {'moved MiB':>10} {'restarts':>8}")
    for name, r in rows.items():
        peak = ",".join(map(str, r.get("peak_mib_per_worker", []))) or "-"
        moved = r.get("bytes_between_workers")
        print(f"{name:12} {r['seconds']:7.1f} {peak:>16} "
              f"{'-' if moved is None else f'{moved / 2**20:.1f}':>10} "
              f"{r.get('workers_restarted', '-'):>8}")  # fmt: skip
    print(json.dumps({"benchmark": "compress_cluster", "size": size, "memory_limit": limit,
                      "dense_bytes": dense, "paths": rows,
                      "time": time.strftime("%Y-%m-%dT%H:%M:%S")}))  # fmt: skip


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--cluster", action="store_true", help="the cluster benchmark (see above)")
    p.add_argument("--size", type=int, default=256, help="texels per side, --cluster")
    p.add_argument("--memory-limit", default="2GiB", help="per worker, --cluster")
    p.add_argument("--tile", type=int, default=64, help="tile edge of the tiled paths, --cluster")
    p.add_argument("--stores", default="/tmp/btfcache", help="folder of MATERIAL-256.btf.zarr")
    p.add_argument(
        "--materials", default="beetle,pebbles,weave,leather,mitsuba-pebbles,mitsuba-weave"
    )
    p.add_argument(
        "--mitsuba-size", type=int, default=64, help="texels of the path-traced materials"
    )
    p.add_argument("--repeat", type=int, default=3, help="runs per preset (median time)")
    p.add_argument("--crop", help="ROW0:ROW1,COL0:COL1 of each store (a quicker run)")
    p.add_argument("--orders", default="3,4,5,6", help="SH orders tried for paper-at-budget")
    p.add_argument(
        "--presets-only", action="store_true", help="skip the budgets and per-view PCA (quicker)"
    )
    p.add_argument(
        "--heldout-ratios",
        default="300,130,65,40,30,20",
        help="ratios at which balanced's stages are fitted without the held-out lights",
    )
    p.add_argument("--child", nargs=6, help=argparse.SUPPRESS)
    a = p.parse_args()
    if a.cluster:
        cluster_bench(a)
        return
    if a.child:
        store, crop, name, budget, order, mode = a.child
        rep = child(store, crop or None, name, float(budget) if budget else None, int(order), mode)
        print(json.dumps(rep))
        return

    orders = [int(x) for x in a.orders.split(",")]
    heldout_ratios = [float(x) for x in a.heldout_ratios.split(",")]
    results: dict[str, Any] = {"benchmark": "compress", "crop": a.crop, "materials": {}}
    for mat in a.materials.split(","):
        store = Path(a.stores) / f"{mat}-256.btf.zarr"
        if mat.startswith(PREFIX):
            store, _ = path_traced_store(mat[len(PREFIX) :], a.mitsuba_size, a.stores)
        elif not store.exists():
            subprocess.run(
                [
                    sys.executable,
                    "-m",
                    "btfquilt.cli",
                    "sample",
                    "--material",
                    mat,
                    "--size",
                    "256",
                    "-o",
                    str(store),
                ],
                check=True,
            )
        s = str(store)
        rows: dict[str, Any] = {}
        for name in ("paper", "balanced", "small"):
            r = run_child(s, a.crop, name, None, 4, "report")
            timed = [run_child(s, a.crop, name, None, 4, "time") for _ in range(a.repeat - 1)]
            r["seconds_runs"] = [round(x["seconds_compress"], 2) for x in [r, *timed]]
            r["seconds_median"] = statistics.median(r["seconds_runs"])
            # The compression's own peak (the report run also holds the evaluation's).
            r["peak_rss_mib_max"] = max(x["peak_rss_mib"] for x in timed or [r])
            rows[name] = r
        dense_mib = rows["paper"]["input_bytes_dense_8bit"] / 2**20
        print(
            f"\n{mat} {tuple(rows['paper']['shape'])}  dense 8-bit {dense_mib:.0f} MiB, "
            f"float32 {4 * dense_mib:.0f} MiB; times: median of {a.repeat}, peak memory of the "
            "compression alone (shared machine)"
        )
        print(
            f"{'preset':10} {'ratio':>7} {'PSNR':>6} {'held-out':>8} {'light fit':>9} "
            f"{'ceiling':>7} {'time s':>7} {'peak MiB':>8} {'peak/dense8':>11}"
        )
        for name, r in rows.items():
            # The paper preset is a light fit alone: its held-out PSNR is that of its fit.
            light = r.get("psnr_heldout_light_fit", r.get("psnr_heldout", 0))
            print(
                f"{name:10} {r['ratio']:7.1f} {r['psnr']:6.2f} {r.get('psnr_heldout', 0):8.2f} "
                f"{light:9.2f} {r.get('psnr_heldout_raw_interpolation', 0):7.2f} "
                f"{r['seconds_median']:7.1f} {r['peak_rss_mib_max']:8.0f} "
                f"{r['peak_rss_mib_max'] / dense_mib:11.2f}"
            )
        bal = rows["balanced"]
        print(
            "balanced, PSNR by light theta: "
            + "  ".join(f"{x['theta_deg']:.0f}:{x['psnr']:.1f}" for x in bal["psnr_by_light_theta"])
        )
        print(
            "balanced, PSNR by view theta:  "
            + "  ".join(f"{x['theta_deg']:.0f}:{x['psnr']:.1f}" for x in bal["psnr_by_view_theta"])
        )
        results["materials"][mat] = {"presets": {n: _summary(r) for n, r in rows.items()}}
        if a.presets_only:
            continue
        ceiling = bal["psnr_heldout_raw_interpolation"]
        sweep = [run_child(s, a.crop, "balanced", r, 0, "heldout") for r in heldout_ratios]
        within = [x["ratio"] for x in sweep if x["psnr_heldout"] >= ceiling - 1.0]
        print(
            f"balanced's stages, held-out PSNR by ratio (ceiling {ceiling:.2f}; within 1 dB "
            + (f"up to {max(within):.0f}:1" if within else "at none")
            + "): "
            + "  ".join(f"{x['ratio']:.0f}:1 {x['psnr_heldout']:.2f}" for x in sweep)
        )
        results["materials"][mat]["heldout_by_ratio"] = sweep
        pv = per_view(s, a.crop)
        budget_rows = []
        for budget, ours in zip(BUDGETS, ("balanced", "small"), strict=True):
            tries = [run_child(s, a.crop, "paper", budget, n, "budget") for n in orders]
            best = max(tries, key=lambda r: r["psnr"])
            reach = [x for x in pv if x["ratio"] >= budget]
            pvb = max(reach, key=lambda x: x["psnr"]) if reach else None
            row = {
                "budget": budget,
                "paper_order": best["config"]["light_order"],
                "paper_ratio": best["ratio"],
                "paper_psnr": best["psnr"],
                "ours": ours,
                "ours_ratio": rows[ours]["ratio"],
                "ours_psnr": rows[ours]["psnr"],
                "gain_db": round(rows[ours]["psnr"] - best["psnr"], 2),
                "per_view_pca_psnr": None if pvb is None else round(pvb["psnr"], 2),
                "per_view_pca_ratio": None if pvb is None else round(pvb["ratio"], 1),
            }
            budget_rows.append(row)
        print(
            f"{'budget':>6} {'paper (SH n + texel PCA)':>26} {'ours':>22} {'gain':>6} "
            f"{'per-view PCA':>16}"
        )
        for r in budget_rows:
            pvs = (
                "does not reach"
                if r["per_view_pca_psnr"] is None
                else f"{r['per_view_pca_psnr']:.2f} @ {r['per_view_pca_ratio']:.0f}:1"
            )
            paper = f"n={r['paper_order']} {r['paper_psnr']:.2f} dB @ {r['paper_ratio']:.0f}:1"
            ours = f"{r['ours']} {r['ours_psnr']:.2f} @ {r['ours_ratio']:.0f}:1"
            print(f"{r['budget']:6.0f} {paper:>26} {ours:>22} {r['gain_db']:+6.2f} {pvs:>16}")
        results["materials"][mat].update({"budgets": budget_rows, "per_view_pca": pv})
    results["balanced_target_s"] = 20
    results["time"] = time.strftime("%Y-%m-%dT%H:%M:%S")
    print(json.dumps(results))


if __name__ == "__main__":
    main()
