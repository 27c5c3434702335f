"""Benchmark of the synthesis (issue: synthesis).

Targets on the 2-core build machine:
- the paper's experiment, a 64x64 sample, 32x32 patches, 256x256 output: at most 0.3 s, the
  features prepared from the compressed material included;
- image mode, a 128x128 grey texture to 256x256 with 32x32 blocks: at most 0.1 s;
- a 256x256 sample to 4096x4096 with 64x64 patches: at most 30 s, growing about linearly with
  the output area (1024, 2048, 4096);
- seam ratio at most 1.5 on the built-in materials with default parameters, below random tiling
  (shown beside the paper's method: the old defaults), with the overlap the defaults chose for
  each material and the time of the paper's experiment on it.

Materials are sampled and compressed (preset ``paper``) once, in a temporary folder. Times are
medians of repeated runs after a warm-up, with the default threads (the cores, up to 4) and, for
the three time targets, on one thread. The seam table also has ``mitsuba-pebbles`` and
``mitsuba-weave``: the built-in materials path-traced by Mitsuba 3 at 64x64, interreflection
included (``--stores DIR/mitsuba-NAME-64.btf.zarr``, rendered when missing, see
benchmarks/_path_traced.py; ``--no-path-traced`` leaves them out). Prints a table, then one
JSON line.

    python benchmarks/bench_synth.py [--repeat 5] [--quick] [--stores DIR] [--no-path-traced]
"""

from __future__ import annotations

import argparse
import json
import statistics
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
from _path_traced import MATERIALS as PATH_TRACED
from _path_traced import PREFIX, path_traced_store

from btfquilt.btf import open_btf
from btfquilt.compress import CompressedBTF, compress, preset
from btfquilt.directions import ubo2003
from btfquilt.sample import MATERIALS, make_material, sample_material
from btfquilt.synth import PatchSearch, quilt
from btfquilt.synth.btf_synthesis import MATCH_CHANNELS, btf_seam_ratio, synthesize
from btfquilt.synth.features import metric_features
from btfquilt.synth.quilt import random_tiling
from btfquilt.synth.wavefront import default_threads


def median_time(fn: Callable[[], Any], repeat: int) -> float:
    fn()  # warm-up (JIT, caches)
    times = []
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return statistics.median(times)


def search_cost(m: CompressedBTF, patch: int) -> float:
    """The cost model's estimate of one patch's search with synthesize's defaults, which
    decides its default threads."""
    features = metric_features(m).features[..., :MATCH_CHANNELS]
    return PatchSearch(features, patch).estimate(patch, patch)


def material(name: str, size: int, tmp: Path) -> CompressedBTF:
    btf = sample_material(name, size, ubo2003(), out=tmp / f"{name}-{size}.btf.zarr")
    return compress(btf, preset("paper"), progress=False)


#: The paper's method, as the defaults were before the seam rule: equation (1) features, the
#: overlap the old benchmark used, acceptance within p (equation 2), the overlap-error cut.
PAPER = dict(
    features="paper", overlap=6, rule="paper", cut_cost="overlap", cut_jump=1, margin=False
)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--repeat", type=int, default=5)
    p.add_argument("--quick", action="store_true", help="skip the 4096 case and the 256 sample")
    p.add_argument("--stores", default="/tmp/btfcache", help="folder of the path-traced stores")
    p.add_argument("--no-path-traced", action="store_true", help="only the built-in sampler's")
    a = p.parse_args()
    result: dict[str, Any] = {"benchmark": "synth"}
    with tempfile.TemporaryDirectory(dir=".") as tmpdir:
        tmp = Path(tmpdir)
        beetle = material("beetle", 64, tmp)
        result["paper_experiment_s"] = median_time(
            lambda: synthesize(beetle, (256, 256), 32, seed=0, progress=False), a.repeat
        )
        result["paper_experiment_one_thread_s"] = median_time(
            lambda: synthesize(beetle, (256, 256), 32, seed=0, progress=False, threads=1),
            a.repeat,
        )
        result["paper_experiment_paper_method_s"] = median_time(
            lambda: synthesize(beetle, (256, 256), 32, seed=0, progress=False, **PAPER), a.repeat
        )
        result["paper_experiment_threads"] = default_threads(search_cost(beetle, 32))
        print(
            f"paper experiment (beetle 64 -> 256, patch 32, defaults, features included): "
            f"{result['paper_experiment_s']:.3f} s (target <= 0.3 s) on "
            f"{result['paper_experiment_threads']} thread(s); on one thread "
            f"{result['paper_experiment_one_thread_s']:.3f} s; the paper's method "
            f"{result['paper_experiment_paper_method_s']:.3f} s"
        )

        grey = make_material("pebbles", 128).albedo.mean(axis=-1, keepdims=True).astype(np.float32)
        result["image_mode_s"] = median_time(
            lambda: quilt(grey, (256, 256), 32, seed=0, progress=False), a.repeat
        )
        result["image_mode_one_thread_s"] = median_time(
            lambda: quilt(grey, (256, 256), 32, seed=0, progress=False, threads=1), a.repeat
        )
        result["image_mode_threads"] = default_threads(PatchSearch(grey, 32).estimate(32, 32))
        print(
            f"image mode (grey 128 -> 256, blocks 32, defaults): {result['image_mode_s']:.3f} s "
            f"(target <= 0.1 s) on {result['image_mode_threads']} thread(s); on one thread "
            f"{result['image_mode_one_thread_s']:.3f} s"
        )

        rows = []
        extra = [] if a.no_path_traced else [PREFIX + n for n in PATH_TRACED]
        for name in [*MATERIALS, *extra]:
            if name.startswith(PREFIX):
                store, _ = path_traced_store(name[len(PREFIX) :], 64, a.stores)
                m = compress(open_btf(store), preset("paper"), progress=False)
            else:
                m = beetle if name == "beetle" else material(name, 64, tmp)
            qm, _ = synthesize(m, (256, 256), 32, seed=0, progress=False)
            seconds = median_time(
                lambda m=m: synthesize(m, (256, 256), 32, seed=0, progress=False), a.repeat
            )
            old, _ = synthesize(m, (256, 256), 32, seed=0, progress=False, **PAPER)
            rnd = random_tiling(m.size, (256, 256), 32, qm.meta["overlap"], seed=0)
            rows.append(
                {
                    "material": name,
                    "overlap": qm.meta["overlap"],
                    "seconds": round(seconds, 4),
                    "seam_ratio": round(btf_seam_ratio(m, qm, samples=None), 3),
                    "seam_ratio_paper_method": round(btf_seam_ratio(m, old, samples=None), 3),
                    "seam_ratio_random": round(btf_seam_ratio(m, rnd, samples=None), 3),
                }
            )
        result["seam_ratios"] = rows
        print(
            "seam ratio over all samples, 64 -> 256, patch 32, seed 0 (target <= 1.5 with the "
            "defaults):"
        )
        print("  material         overlap  time s  defaults  paper's method  random tiling")
        for r in rows:
            print(
                f"  {r['material']:15s}  {r['overlap']:7d}  {r['seconds']:6.3f}  "
                f"{r['seam_ratio']:8.3f}  {r['seam_ratio_paper_method']:14.3f}  "
                f"{r['seam_ratio_random']:13.3f}"
            )

        if not a.quick:
            big = material("pebbles", 256, tmp)
            feats_t = time.perf_counter()
            synthesize(big, (64, 64), 64, None, seed=0, progress=False)
            result["features_256_s"] = time.perf_counter() - feats_t
            scaling = {}
            for n in (1024, 2048, 4096):
                t = time.perf_counter()
                qm, _ = synthesize(big, (n, n), 64, None, seed=0, progress=False)
                scaling[n] = time.perf_counter() - t
                print(
                    f"256 -> {n}, patch 64, overlap {qm.meta['overlap']}: {scaling[n]:.1f} s "
                    f"({scaling[n] / (n / 1024) ** 2:.2f} s per 1024^2)"
                )
            result["scaling_s"] = scaling
            t = time.perf_counter()
            synthesize(big, (4096, 4096), 64, None, seed=0, progress=False, threads=1)
            result["4096_one_thread_s"] = time.perf_counter() - t
            result["4096_threads"] = default_threads(search_cost(big, 64))
            print(
                f"target: 4096 <= 30 s; measured {scaling[4096]:.1f} s on "
                f"{result['4096_threads']} thread(s) (on one thread "
                f"{result['4096_one_thread_s']:.1f} s)"
            )
    result["cores"] = default_threads()
    print(f"cores used at most: {result['cores']}")
    print(json.dumps(result))


if __name__ == "__main__":
    main()
