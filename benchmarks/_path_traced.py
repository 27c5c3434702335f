"""The path-traced inputs of the benchmarks: built-in materials of deep relief rendered by
Mitsuba 3 (``btfquilt sample --renderer mitsuba``, interreflection included) at benchmark time,
kept in the stores folder so that bench_mitsuba, bench_compress and bench_synth share them. A
render stopped halfway continues (``--resume``) on the next run.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

#: The deep-relief materials rendered by Mitsuba (pebbles: tall stones, hard shadows; weave:
#: threads passing over and under, light bouncing between them).
MATERIALS = ("pebbles", "weave")
PREFIX = "mitsuba-"


def store_path(material: str, size: int, stores: str | Path) -> Path:
    return Path(stores) / f"{PREFIX}{material}-{size}.btf.zarr"


def path_traced_store(
    material: str, size: int, stores: str | Path, *, variant: str = "auto", spp: int | None = None
) -> tuple[Path, dict | None]:
    """The store of ``material`` rendered by Mitsuba at ``size`` (ubo2003 x ubo2003, default
    spp unless given), rendered now if missing; with the render's summary when it was."""
    out = store_path(material, size, stores)
    if out.exists():
        return out, None
    out.parent.mkdir(parents=True, exist_ok=True)
    cmd = [
        sys.executable, "-m", "btfquilt", "sample", "--renderer", "mitsuba", "--material",
        material, "--size", str(size), "--variant", variant, "--resume", "--json", "-o", str(out),
    ]  # fmt: skip
    if spp is not None:
        cmd += ["--spp", str(spp)]
    r = subprocess.run(cmd, stdout=subprocess.PIPE, text=True, check=True)
    return out, json.loads(r.stdout)
