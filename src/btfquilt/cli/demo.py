"""The ``demo`` command: the paper's experiment end to end, with a report."""

from __future__ import annotations

import argparse
import sys
from typing import Any

from ._args import DEFAULT_MATERIAL, bounded


def add_demo(sub: Any) -> None:
    p = sub.add_parser("demo", help="the main job: the paper's experiment end to end, a report")
    p.add_argument("-o", "--output", default="out/demo", help="output folder (default out/demo)")
    p.add_argument("--material", default=DEFAULT_MATERIAL, help="built-in material to sample")
    p.add_argument("--btf", help="use this BTF store (e.g. an imported one) instead of sampling")
    p.add_argument(
        "--size", type=bounded(int, 8, 4096), default=64, help="sample edge in texels (default 64)"
    )
    p.add_argument("--patch", type=bounded(int, 2), default=32, help="patch edge (default 32)")
    p.add_argument(
        "--output-size",
        type=bounded(int, 1, 65536),
        default=256,
        help="synthesized edge (default 256)",
    )
    p.add_argument(
        "--render-size", type=bounded(int, 16, 16384), default=512, help="figure edge in pixels"
    )
    p.add_argument(
        "--frames", type=bounded(int, 1, 100000), default=48, help="turntable frames (default 48)"
    )
    p.add_argument("--force", action="store_true", help="overwrite earlier outputs")
    p.add_argument("--json", action="store_true", help="print the summary as one JSON object")
    p.set_defaults(run=_demo)


def _demo(a: argparse.Namespace) -> dict[str, Any]:
    from ..demo import DemoOptions, run_demo

    opts = DemoOptions(
        material=a.material,
        size=a.size,
        patch=a.patch,
        output_size=a.output_size,
        btf=a.btf,
        render_size=a.render_size,
        frames=a.frames,
    )
    result = run_demo(a.output, opts, a.force)
    if not a.json:
        print(f"{'stage':58s} {'seconds':>8s}  produced", file=sys.stderr)
        for row in result["stages"]:
            print(f"{row['stage']:58s} {row['seconds']:8.2f}  {row['produced']}", file=sys.stderr)
        total = sum(r["seconds"] for r in result["stages"])
        print(f"{'total':58s} {total:8.2f}", file=sys.stderr)
        return {"report": result["report"]}
    return result
