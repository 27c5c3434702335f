"""Benchmark a new user's first hour: the commands of the README's sequence, each timed in fresh
processes, as a user runs them.

- ``btfquilt synthesize`` of the paper's experiment from a bundle: pebbles sampled at 64 x 64
  texels and UBO2003's 81 x 81 directions, compressed with ``--preset paper``, quilted to
  256 x 256 with 32-texel patches and the paper's method (``PAPER_METHOD``, as
  ``synthesize --help`` states it), the map stored into the bundle (``--force``). Target: at
  most 3 s of wall time from start to exit.

Each command runs once first, uncounted (numba's on-disk cache is then built), then in
``--repeat`` fresh processes (default 3); the figure is the median wall time from start to exit,
with the median CPU time (user + system, ``os.times``) beside it: on a busy machine the wall time
grows with the load while the CPU time does not. The load average before and after is printed.
For ``synthesize`` the command's own total and its stages (``--json``) are shown too: the
difference from the wall time is the interpreter's start, before the command's clock.

Prints one line per figure, then one JSON line with every figure::

    python benchmarks/bench_first_hour.py [--repeat 3] [--workdir DIR]
"""

from __future__ import annotations

import argparse
import json
import os
import shlex
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

from btfquilt.cli.synth import PAPER_METHOD

BTFQUILT = [sys.executable, "-m", "btfquilt"]


def run_once(cmd: list[str]) -> tuple[float, float, str]:
    """(wall seconds, CPU seconds, stdout) of one fresh process running ``cmd``; it must exit
    0."""
    before = _children_cpu()
    t = time.perf_counter()
    p = subprocess.run(cmd, capture_output=True)
    wall = time.perf_counter() - t
    if p.returncode != 0:
        raise SystemExit(f"{shlex.join(cmd)}: exit {p.returncode}\n{p.stderr.decode()}")
    return wall, _children_cpu() - before, p.stdout.decode()


def _children_cpu() -> float:
    """CPU seconds (user + system) of this process's children reaped so far."""
    t = os.times()
    return t.children_user + t.children_system


def bundle_of_the_paper(work: Path) -> Path:
    """The README's bundle: pebbles, 64 x 64 at UBO2003, compressed with the paper's preset."""
    store, bundle = work / "pebbles.btf.zarr", work / "pebbles.btfc"
    if not bundle.exists():
        sample = ["sample", "--material", "pebbles", "--size", "64", "--directions", "ubo2003"]
        subprocess.run([*BTFQUILT, *sample, "-o", str(store), "--force"], check=True,
                       stdout=subprocess.DEVNULL)  # fmt: skip
        compress = ["compress", str(store), "-o", str(bundle), "--preset", "paper", "--force"]
        subprocess.run([*BTFQUILT, *compress], check=True, stdout=subprocess.DEVNULL)
    return bundle


def synthesize_figures(bundle: Path, repeat: int) -> dict[str, Any]:
    """``btfquilt synthesize`` of the paper's experiment, in fresh processes."""
    cmd = [*BTFQUILT, "synthesize", str(bundle), "--size", "256", "--patch", "32"]
    cmd += [*shlex.split(PAPER_METHOD), "--force", "--json"]
    run_once(cmd)  # builds numba's cache where it is missing
    runs = [run_once(cmd) for _ in range(repeat)]
    reports = [json.loads(out) for _, _, out in runs]
    stages = {
        k: round(statistics.median(r["seconds_by_stage"][k] for r in reports), 3)
        for k in reports[0]["seconds_by_stage"]
    }
    return {
        "seconds": round(statistics.median(w for w, _, _ in runs), 3),
        "cpu_seconds": round(statistics.median(c for _, c, _ in runs), 3),
        "command_seconds": round(statistics.median(r["seconds"] for r in reports), 3),
        "stages": stages,
        "seam_ratio": reports[0]["seam_ratio"],
        "seam_ratio_random": reports[0]["seam_ratio_random"],
        "target_seconds": 3.0,
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3, help="fresh processes per command")
    ap.add_argument("--workdir", help="scratch folder, kept (default: a temporary one, removed)")
    args = ap.parse_args()
    work = Path(args.workdir or tempfile.mkdtemp(prefix="bench-first-hour-"))
    work.mkdir(parents=True, exist_ok=True)
    result: dict[str, Any] = {"benchmark": "first_hour", "repeat": args.repeat}
    try:
        bundle = bundle_of_the_paper(work)
        load_before = os.getloadavg()[0]
        s = result["synthesize_paper_experiment"] = synthesize_figures(bundle, args.repeat)
        stages = "  ".join(f"{k} {v:.3f}" for k, v in s["stages"].items())
        print(
            f"synthesize, the paper's experiment (64 -> 256, patch 32): {s['seconds']:.3f} s "
            f"wall, {s['cpu_seconds']:.3f} s CPU (median of {args.repeat}; target <= 3 s); "
            f"the command's own total {s['command_seconds']:.3f} s: {stages}"
        )
        load_after = os.getloadavg()[0]
        result["load_average"] = {"before": round(load_before, 2), "after": round(load_after, 2)}
        print(f"load average {load_before:.2f} before, {load_after:.2f} after")
    finally:
        if not args.workdir:
            shutil.rmtree(work, ignore_errors=True)
    print(json.dumps(result))


if __name__ == "__main__":
    main()
