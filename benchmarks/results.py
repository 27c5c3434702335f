"""Collect the benchmarks' JSON lines into ``benchmarks/RESULTS.md`` (``make bench``).

Each benchmark prints its figures, then one JSON line. Given the captured output of each
(``LOG`` files named after the benchmark, e.g. ``bench_synth.log``), this writes one section per
benchmark: when it ran, on what machine, and a table of every figure of its JSON line (nested
keys joined by ``/``). Sections of benchmarks not given are kept from the existing file, so one
benchmark can be rerun alone. The file is replaced atomically.

    python benchmarks/results.py [-o benchmarks/RESULTS.md] LOG [LOG ...]
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import re
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

HEADER = (
    "# Benchmark results\n\n"
    "Written by `make bench` (`benchmarks/results.py`) from the JSON line each benchmark in\n"
    "`benchmarks/` prints last; rerun a benchmark to update its section.\n"
)
SECTION = re.compile(r"^## (\S+)\s*$", re.MULTILINE)


def json_line(text: str) -> dict[str, Any] | None:
    """The last line of ``text`` that is a JSON object."""
    for line in reversed(text.splitlines()):
        line = line.strip()
        if line.startswith("{"):
            try:
                value = json.loads(line)
            except ValueError:
                continue
            if isinstance(value, dict):
                return value
    return None


def flatten(value: Any, key: str = "") -> list[tuple[str, Any]]:
    """``(path, scalar)`` rows of a JSON value: objects and lists descend, joined by ``/``;
    a list of scalars stays one row."""
    if isinstance(value, dict):
        rows = []
        for k, v in value.items():
            rows += flatten(v, f"{key}/{k}" if key else str(k))
        return rows
    if isinstance(value, list) and any(isinstance(v, dict | list) for v in value):
        rows = []
        for i, v in enumerate(value):
            rows += flatten(v, f"{key}/{i}" if key else str(i))
        return rows
    return [(key, value)]


def cell(value: Any) -> str:
    """A table cell: numbers to 6 significant digits, lists joined, ``|`` escaped."""
    if isinstance(value, bool) or value is None:
        text = json.dumps(value)
    elif isinstance(value, float):
        text = f"{value:.6g}" if math.isfinite(value) else str(value)
    elif isinstance(value, list):
        text = ", ".join(cell(v) for v in value)
    else:
        text = str(value)
    return text.replace("|", "\\|").replace("\n", " ")


def machine() -> str:
    """CPU model, cores, OS and Python of this machine."""
    cpu = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as f:
            names = [ln.split(":", 1)[1].strip() for ln in f if ln.startswith("model name")]
        cpu = names[0] if names else cpu
    except OSError:
        pass
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    return f"{cpu}, {cores} cores, {platform.platform()}, Python {platform.python_version()}"


def section(name: str, figures: dict[str, Any], when: float, where: str) -> str:
    """The markdown section of one benchmark."""
    lines = [
        f"## {name}",
        "",
        f"Run {time.strftime('%Y-%m-%d %H:%M %Z', time.localtime(when))} on {where}.",
        "",
        "| figure | value |",
        "|---|---|",
    ]
    lines += [f"| {cell(k)} | {cell(v)} |" for k, v in flatten(figures)]
    return "\n".join(lines) + "\n"


def existing_sections(text: str) -> dict[str, str]:
    """The sections of an existing RESULTS.md by benchmark name."""
    marks = list(SECTION.finditer(text))
    out = {}
    for m, nxt in zip(marks, [*marks[1:], None], strict=True):
        end = nxt.start() if nxt is not None else len(text)
        out[m[1]] = text[m.start() : end].rstrip("\n") + "\n"
    return out


def write_atomic(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` under a temporary name in its folder, then rename."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as f:
            f.write(text)
        os.replace(tmp, path)
    except BaseException:
        os.unlink(tmp)
        raise


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("logs", nargs="+", type=Path, help="captured output of a benchmark, NAME.log")
    p.add_argument("-o", "--output", type=Path, default=Path(__file__).with_name("RESULTS.md"))
    a = p.parse_args(argv)
    sections = existing_sections(a.output.read_text()) if a.output.exists() else {}
    where = machine()
    for log in a.logs:
        figures = json_line(log.read_text(errors="replace"))
        if figures is None:
            print(f"{log}: no JSON line; its section is left as it was", file=sys.stderr)
            continue
        sections[log.stem] = section(log.stem, figures, log.stat().st_mtime, where)
    body = "\n".join(sections[name] for name in sorted(sections))
    write_atomic(a.output, HEADER + "\n" + body)
    print(f"wrote {a.output} ({len(sections)} benchmarks)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
