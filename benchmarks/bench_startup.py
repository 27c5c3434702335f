"""Benchmark the start-up of the quick commands: ``btfquilt --help``, ``btfquilt materials`` and
``btfquilt info STORE`` (a small store made first: 8 x 8 texels at 6 x 6 directions), against
``python -c "import numpy"`` in the same run.

Each command runs in ``--repeat`` fresh processes (default 5); the figure is the median wall time
from start to exit, and the median CPU time (user + system, ``os.wait4``) beside it: on a busy
machine the wall time grows with the load while the CPU time does not. The load average before
and after is printed too. The target is at most 0.5 s of wall time for each command.

Prints one line per command, then one JSON line with every figure::

    python benchmarks/bench_startup.py [--repeat 5] [--workdir DIR]
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path


def run_once(cmd: list[str]) -> tuple[float, float]:
    """(wall seconds, CPU seconds) of one fresh process running ``cmd``; it must exit 0."""
    t = time.perf_counter()
    p = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    _, status, usage = os.wait4(p.pid, 0)
    wall = time.perf_counter() - t
    p.returncode = os.waitstatus_to_exitcode(status)
    err = p.stderr.read().decode() if p.stderr else ""
    if p.returncode != 0:
        raise SystemExit(f"{' '.join(cmd)}: exit {p.returncode}\n{err}")
    return wall, usage.ru_utime + usage.ru_stime


def measure(cmd: list[str], repeat: int) -> dict[str, float]:
    runs = [run_once(cmd) for _ in range(repeat)]
    return {
        "seconds": round(statistics.median(w for w, _ in runs), 3),
        "cpu_seconds": round(statistics.median(c for _, c in runs), 3),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5, help="fresh processes per command")
    ap.add_argument("--workdir", help="scratch folder (default: a temporary one, removed)")
    args = ap.parse_args()
    work = Path(args.workdir or tempfile.mkdtemp(prefix="bench-startup-"))
    work.mkdir(parents=True, exist_ok=True)
    btfquilt = [sys.executable, "-m", "btfquilt"]
    store = work / "small.btf.zarr"
    try:
        make = [*btfquilt, "sample", "--material", "pebbles", "--size", "8"]
        make += ["--directions", "uniform-6", "--supersample", "1", "-o", str(store), "--force"]
        subprocess.run(make, check=True, stdout=subprocess.DEVNULL)
        load_before = os.getloadavg()[0]
        cases = {
            "import numpy": [sys.executable, "-c", "import numpy"],
            "btfquilt --help": [*btfquilt, "--help"],
            "btfquilt materials": [*btfquilt, "materials"],
            "btfquilt info STORE": [*btfquilt, "info", str(store)],
        }
        figures: dict[str, dict[str, float]] = {}
        for name, cmd in cases.items():
            figures[name] = measure(cmd, args.repeat)
            f = figures[name]
            print(
                f"{name:22s} {f['seconds']:6.3f} s wall  {f['cpu_seconds']:6.3f} s CPU"
                f"  (median of {args.repeat})",
                flush=True,
            )
        load_after = os.getloadavg()[0]
        print(f"load average {load_before:.2f} before, {load_after:.2f} after")
        print(
            json.dumps(
                {
                    "repeat": args.repeat,
                    "load_before": round(load_before, 2),
                    "load_after": round(load_after, 2),
                    **{name.replace(" ", "_"): f for name, f in figures.items()},
                }
            )
        )
    finally:
        if not args.workdir:
            shutil.rmtree(work, ignore_errors=True)


if __name__ == "__main__":
    main()
