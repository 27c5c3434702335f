"""The quick commands load only what they use: no numba, SciPy, moderngl, Dask or Zarr (each
costs a large part of a second before the command can answer). Speed itself is measured in
benchmarks/bench_startup.py, not here."""

import json
import subprocess
import sys

import pytest

HEAVY = {"numba", "scipy", "moderngl", "dask", "asyncio", "zarr", "mitsuba", "drjit"}


def modules_loaded(*args: str) -> set[str]:
    """The top-level packages of HEAVY that ``btfquilt ARGS`` loads, in a fresh process."""
    code = (
        "import json, sys\n"
        "from btfquilt.cli import main\n"
        "try:\n"
        f"    code = main({list(args)!r})\n"
        "except SystemExit as e:\n"
        "    code = e.code\n"
        "assert code == 0, code\n"
        "print(json.dumps(sorted({m.split('.')[0] for m in sys.modules})), file=sys.stderr)\n"
    )
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    return set(json.loads(r.stderr.strip().splitlines()[-1])) & HEAVY


@pytest.mark.parametrize("args", [["--help"], ["materials"], ["materials", "--help"]])
def test_help_and_materials_load_no_heavy_library(args):
    assert modules_loaded(*args) == set()


def test_info_loads_no_heavy_library(pebbles8_store):
    # The statistics its writer recorded: the store's metadata is all `info` reads.
    assert modules_loaded("info", str(pebbles8_store)) == set()
