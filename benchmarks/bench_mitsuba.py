"""Benchmark of path-traced sampling with Mitsuba 3 (issue 21).

Targets on the 2-core build machine:
- 64x64 texels x 81 x 81 directions (6,561 renders) at the default spp with the LLVM variant:
  at most 6 minutes, the whole command as a user runs it (start-up and kernel compilation
  included).

Also the noise per spp: PSNR (sRGB, clipped to [0, 1], as ``compress`` reports) between two
seeds over a few views x 81 lights, which is the PSNR against the converged image less 3 dB;
and the time per image at each spp. Where ``device`` lends a GPU, run it with
``--variant cuda_ad_rgb`` for the CUDA variant's time. The timed store is kept in ``--stores``
as the path-traced input of bench_compress and bench_synth (benchmarks/_path_traced.py).
Prints the figures, then one JSON line.

    python benchmarks/bench_mitsuba.py [--material pebbles] [--variant llvm_ad_rgb] \
        [--spp-list 4,16,64] [--noise-views 0,25,60] [--stores DIR] [--skip-full]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np
from _path_traced import store_path


def full_run(material: str, size: int, variant: str, stores: Path) -> dict[str, Any]:
    """``btfquilt sample --renderer mitsuba`` of ubo2003 x ubo2003 at the default spp, timed."""
    stores.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(dir=stores) as tmp:
        out = Path(tmp) / "t.btf.zarr"
        cmd = [
            sys.executable, "-m", "btfquilt", "sample", "--renderer", "mitsuba", "--material",
            material, "--size", str(size), "--variant", variant, "--json", "-o", str(out),
        ]  # fmt: skip
        t = time.perf_counter()
        r = subprocess.run(cmd, stdout=subprocess.PIPE, text=True, check=True)
        wall = time.perf_counter() - t
        summary = json.loads(r.stdout)
        keep = store_path(material, size, stores)
        if not keep.exists():
            os.replace(out, keep)
    return {"wall_s": round(wall, 1), **summary}


def noise(material: str, size: int, variant: str, spps: list[int], views: list[int]) -> list:
    """PSNR between two seeds and seconds per image, per spp."""
    from btfquilt.color import linear_to_srgb
    from btfquilt.directions import ubo2003
    from btfquilt.sample import make_material
    from btfquilt.sample import mitsuba as M

    mi = M.choose_variant(variant)
    dirs = ubo2003()
    scene = M.material_scene(mi, make_material(material, size, 0), name=material)
    M.MitsubaGonioreflectometer(mi, scene, M.RenderSettings(spp=1)).render_view(
        0, dirs.vectors[0], dirs
    )  # kernel compilation outside the clock
    rows = []
    for spp in spps:
        images, seconds = [], 0.0
        for seed in (1, 2):
            g = M.MitsubaGonioreflectometer(mi, scene, M.RenderSettings(spp=spp, seed=seed))
            t = time.perf_counter()
            block = np.stack([g.render_view(i, dirs.vectors[i], dirs) for i in views])
            seconds += time.perf_counter() - t
            images.append(np.clip(linear_to_srgb(np.clip(block, 0, None)), 0, 1))
        mse = float(np.mean((images[0].astype(np.float64) - images[1]) ** 2))
        per_image = seconds / (2 * len(views) * len(dirs))
        rows.append(
            {
                "spp": spp,
                "psnr_between_seeds_db": round(10 * np.log10(1 / mse), 2),
                "seconds_per_image": round(per_image, 4),
                "full_btf_estimate_s": round(per_image * len(dirs) ** 2, 1),
            }
        )
    return rows


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--material", default="pebbles")
    p.add_argument("--size", type=int, default=64)
    p.add_argument("--variant", default="llvm_ad_rgb")
    p.add_argument("--spp-list", default="4,16,64")
    p.add_argument("--noise-views", default="0,25,60", help="ubo2003 view indices")
    p.add_argument("--stores", default="/tmp/btfcache", help="where the timed store is kept")
    p.add_argument("--skip-full", action="store_true", help="only the noise per spp")
    a = p.parse_args()
    import mitsuba

    from btfquilt.sample.mitsuba import DEFAULT_MAX_DEPTH, DEFAULT_SPP

    result: dict[str, Any] = {
        "benchmark": "mitsuba",
        "material": a.material,
        "size": a.size,
        "variant": a.variant,
        "mitsuba": mitsuba.__version__,
        "default_spp": DEFAULT_SPP,
        "max_depth": DEFAULT_MAX_DEPTH,
        "cores": os.cpu_count(),
        "load_average_before": round(os.getloadavg()[0], 2),
    }
    if not a.skip_full:
        full = full_run(a.material, a.size, a.variant, Path(a.stores))
        result.update(
            {
                "full_wall_s": full["wall_s"],
                "full_render_s": full["seconds"],
                "full_target_s": 360,
                "full_variant": full["variant"],
            }
        )
        print(
            f"{a.material} {a.size}x{a.size} x 81 x 81 ({81 * 81} renders) at {DEFAULT_SPP} spp, "
            f"depth {DEFAULT_MAX_DEPTH}, {full['variant']}: {full['wall_s']:.1f} s for the "
            f"command ({full['seconds']:.1f} s in render_mitsuba; target <= 360 s)"
        )
    spps = [int(s) for s in a.spp_list.split(",")]
    views = [int(v) for v in a.noise_views.split(",")]
    rows = noise(a.material, a.size, a.variant, spps, views)
    result["noise"] = rows
    print(
        f"noise per spp ({len(views)} views x 81 lights; PSNR between two seeds, sRGB, "
        "= PSNR against converged - 3 dB):"
    )
    print("  spp  PSNR dB  s/image  81x81 estimate s")
    for r in rows:
        print(
            f"  {r['spp']:3d}  {r['psnr_between_seeds_db']:7.2f}  {r['seconds_per_image']:7.4f}"
            f"  {r['full_btf_estimate_s']:16.1f}"
        )
    result["load_average_after"] = round(os.getloadavg()[0], 2)
    print(
        f"load average before / after: {result['load_average_before']} / "
        f"{result['load_average_after']} on {result['cores']} cores (the machine is shared)"
    )
    print(json.dumps(result))


if __name__ == "__main__":
    main()
