"""The quilting commands: ``quilt-image`` (a plain image) and ``synthesize`` (a compressed
material into a Quilting Map)."""

from __future__ import annotations

import argparse
import time
from pathlib import Path
from typing import Any

from ..errors import BtfquiltError
from ._args import COUNT, MAX_SEED, NONNEGATIVE, SEED, bounded, size

#: As synth.options' IMAGE_* defaults, stated without importing the library (a test holds
#: them equal).
IMAGE_SSD_WEIGHT = 0.15
IMAGE_USAGE_WEIGHT = 0.2
IMAGE_MARGIN = False
IMAGE_OVERLAP = "a sixth of the patch, Efros and Freeman's"
#: As synth.btf_synthesis.SEAM_SAMPLES, which the help states without importing the library.
SEAM_SAMPLES = 16

#: The paper's method as ``synthesize`` options (with 32-texel patches), as
#: benchmarks/bench_synth.py runs it; its help states them.
PAPER_METHOD = (
    "--overlap 6 --rule paper --cut-cost overlap --cut-jump 1 --no-margin --features paper"
)


def _add_quilt_options(p: argparse.ArgumentParser, unit: str, image: bool) -> None:
    """The options of the quilting itself, as ``quilt-image`` (``image``) and ``synthesize``
    share them, with the defaults of each."""
    ssd_weight, usage_weight = (IMAGE_SSD_WEIGHT, IMAGE_USAGE_WEIGHT) if image else (0.0, 0.0)
    margin = IMAGE_MARGIN if image else True
    overlap = IMAGE_OVERLAP if image else (
        "the narrowest of 1/3, 1/2, 5/8, 3/4 of the patch whose first rows of patches join "
        "within a seam ratio of 1.3, else the widest"
    )  # fmt: skip
    p.add_argument("--size", type=size, default=(256, 256), help="N or WxH (default 256)")
    p.add_argument(
        "--patch", type=bounded(int, 2), default=32, help=f"patch edge in {unit} (default 32)"
    )
    p.add_argument(
        "--overlap",
        type=NONNEGATIVE,
        help=f"overlap in {unit} (default: {overlap})",
    )
    p.add_argument(
        "--rule",
        choices=("seam", "paper", "efros-freeman"),
        default="seam",
        help="patch choice: the cheapest cut of the --candidates best matches (default), one "
        "within --p of equation (2), or within --tolerance of the best",
    )
    p.add_argument("--candidates", type=COUNT, default=16, help="short list of --rule seam")
    p.add_argument(
        "--ssd-weight",
        type=bounded(float, 0),
        default=ssd_weight,
        help=f"--rule seam: price a candidate by its seam plus this times its match's SSD "
        f"(default {ssd_weight:g})",
    )
    p.add_argument(
        "--usage-weight",
        type=bounded(float, 0),
        default=usage_weight,
        help=f"--rule seam: also multiply its price by 1 + this times how much of its sample "
        f"window earlier patches took, relative to uniform use (default {usage_weight:g})",
    )
    p.add_argument("--p", type=bounded(float, 0), default=0.1, help="tolerance p of equation (2)")
    p.add_argument(
        "--tolerance", type=bounded(float, 0), default=0.1, help="Efros-Freeman tolerance"
    )
    p.add_argument("--cut-cost", choices=("seam", "overlap"), default="seam", help="cut price")
    p.add_argument(
        "--cut-jump",
        type=NONNEGATIVE,
        default=0,
        help=f"{unit} the cut may move from one row to the next: 1 as in equation (4), 0 any "
        "number (default 0)",
    )
    p.add_argument(
        "--margin",
        action=argparse.BooleanOptionalAction,
        default=margin,
        help="quilt beyond the edges and leave that out, so that no strip of patches matched on "
        f"one side or none lines them (default {'on' if margin else 'off'})",
    )
    p.add_argument("--seed", type=SEED, default=0, help=f"0 to {MAX_SEED} (default 0)")
    p.add_argument("--tileable", action="store_true", help="make the output tile seamlessly")


def _quilt_options(a: argparse.Namespace) -> dict[str, Any]:
    return {
        "ssd_weight": a.ssd_weight,
        "usage_weight": a.usage_weight,
        "rule": a.rule,
        "candidates": a.candidates,
        "p": a.p,
        "tolerance": a.tolerance,
        "cut_cost": a.cut_cost,
        "cut_jump": a.cut_jump,
        "margin": a.margin,
        "seed": a.seed,
        "tileable": a.tileable,
    }


def add_quilt_image(sub: Any) -> None:
    p = sub.add_parser("quilt-image", help="image quilting of a plain image (PNG, JPEG, ...)")
    p.add_argument("input", help="the sample image")
    p.add_argument("-o", "--output", required=True, help="output PNG")
    _add_quilt_options(p, "pixels", image=True)
    p.add_argument("--seams", help="also write the output with its seams drawn, as this PNG")
    p.add_argument("--map", help="also write the Quilting Map (.qmap.npz)")
    p.add_argument("--force", action="store_true", help="overwrite existing outputs")
    p.add_argument("--json", action="store_true", help="print the summary as one JSON object")
    p.set_defaults(run=_quilt_image)


def _quilt_image(a: argparse.Namespace) -> dict[str, Any]:
    import numpy as np

    from .._atomic import FILE, check_name, check_output, check_outputs
    from .._png import save_png
    from ..synth.image import load_image, quilt_image, seam_overlay
    from ..synth.quilt import seam_ratio_against_random

    outputs = {"-o": a.output, "--seams": a.seams, "--map": a.map}
    check_outputs([a.input], outputs)
    for (option, out), what in zip(outputs.items(), ("png", "png", "qmap"), strict=True):
        if out:
            check_output(out, a.force, FILE)
            check_name(out, what, option)
    image = load_image(a.input)
    t = time.perf_counter()
    result, qm = quilt_image(image, a.size, a.patch, a.overlap, **_quilt_options(a))
    seconds = time.perf_counter() - t
    save_png(result, a.output, a.force)
    if a.seams:
        save_png(seam_overlay(result, qm), a.seams, a.force)
    if a.map:
        qm.save(a.map, a.force)
    quilted, random = seam_ratio_against_random(qm, image.astype(np.float32) / 255.0)
    return {
        "output": a.output,
        "size": list(qm.size),
        "patch": a.patch,
        "overlap": qm.meta["overlap"],
        "overlap_trials": qm.meta["overlap_trials"],
        "seconds": round(seconds, 4),
        "seam_ratio": round(quilted, 4),
        "seam_ratio_random": round(random, 4),
    }


def add_synthesize(sub: Any) -> None:
    p = sub.add_parser(
        "synthesize",
        help="quilt a compressed material into a Quilting Map, stored in the bundle",
        description="Quilt a compressed material into a Quilting Map and store it in the bundle "
        "(quilting_map.bin, docs/format-bundle.md), where render, view and export find it; "
        "with -o, write it to a NAME.qmap.npz file instead (the bundle untouched). Prints the "
        "seam ratio (1.0: seams as smooth as the material itself) of the map and of random "
        f"tiling, measured on {SEAM_SAMPLES} of the material's views and {SEAM_SAMPLES} of its "
        "lights, and the seconds of each stage. Defaults are the measured best; "
        f"{PAPER_METHOD} is the paper's method (with 32-texel patches, as "
        "benchmarks/bench_synth.py runs it).",
    )
    p.add_argument("material", help="a compressed material bundle, NAME.btfc")
    p.add_argument(
        "-o",
        "--output",
        metavar="NAME.qmap.npz",
        help="write the map to this file instead of the bundle",
    )
    _add_quilt_options(p, "texels", image=False)
    p.add_argument("--features", choices=("metric", "paper"), default="metric")
    p.add_argument("--bands", type=COUNT, default=2, help="light bands matched (paper features)")
    p.add_argument(
        "--max-theta",
        type=bounded(float, 0, 90),
        default=30.0,
        help="views matched (paper features): within this many degrees of the normal",
    )
    p.add_argument("--channels", type=COUNT, default=16, help="feature channels (default 16)")
    p.add_argument(
        "--preview",
        metavar="PNG",
        help="also draw the synthesized texture, its seams and random tiling as this PNG",
    )
    p.add_argument(
        "--force",
        action="store_true",
        help="replace the bundle's stored map, and overwrite existing outputs",
    )
    p.add_argument("--json", action="store_true", help="print the summary as one JSON object")
    p.set_defaults(run=_synthesize)


def _synthesize(a: argparse.Namespace) -> dict[str, Any]:
    stages = _Stages()
    from .._atomic import FILE, atomic_file, check_name, check_output, check_outputs
    from ..compress.bundle import QUILTING_MAP, attach_quilting_map, open_bundle
    from ..synth.btf_synthesis import (
        btf_seam_ratio_against_random,
        preview,
        seam_samples,
        synthesize,
    )

    stages.lap("import")
    bundle = Path(a.material)
    out = Path(a.output) if a.output else None
    shown = Path(a.preview) if a.preview else None
    check_outputs([bundle], {"-o": out, "--preview": shown})
    for path, what, option in ((out, "qmap", "-o"), (shown, "png", "--preview")):
        if path is not None:
            check_output(path, a.force, FILE)
            check_name(path, what, option)
    opened = open_bundle(bundle)
    if out is None and opened.holds_quilting_map and not a.force:
        raise BtfquiltError(
            "already holds a Quilting Map (use --force to replace it, or -o NAME.qmap.npz to "
            "write a separate file)",
            path=bundle,
            field=QUILTING_MAP,
        )
    model = opened.model
    stages.lap("load")
    qm, report = synthesize(
        model,
        a.size,
        a.patch,
        a.overlap,
        features=a.features,
        bands=a.bands,
        max_theta_deg=a.max_theta,
        channels=a.channels,
        **_quilt_options(a),
    )
    qm.meta["material"] = str(bundle)
    stages.lap("quilt")
    stages.split("quilt", "features", report["seconds_features"])
    quilted, random = btf_seam_ratio_against_random(model, qm, progress=None)
    stages.lap("seam_ratio")
    if out is None:
        written = attach_quilting_map(bundle, qm, a.force, model=model)
    else:
        written = qm.save(out, a.force)
    if shown is not None:
        with atomic_file(shown, a.force) as tmp:
            preview(model, qm).save(tmp, format="PNG")
    stages.lap("write")
    return {
        "output": str(written),
        "in_bundle": out is None,
        "preview": None if shown is None else str(shown),
        "size": list(qm.size),
        "patch": a.patch,
        "overlap": qm.meta["overlap"],
        "overlap_trials": qm.meta["overlap_trials"],
        "features": report["features"],
        "seam_ratio": round(quilted, 4),
        "seam_ratio_random": round(random, 4),
        "seam_ratio_samples": {
            "views": len(seam_samples(len(model.views))),
            "lights": len(seam_samples(len(model.lights))),
        },
        "seconds": stages.total(),
        "seconds_by_stage": stages.rounded(),
    }


class _Stages:
    """Seconds of a command's stages, each from the end of the one before; the first from the
    command's start (the interpreter's own start-up before it is not counted)."""

    def __init__(self) -> None:
        self._last = time.perf_counter()
        self._seconds: dict[str, float] = {}

    def lap(self, name: str) -> None:
        now = time.perf_counter()
        self._seconds[name] = self._seconds.get(name, 0.0) + now - self._last
        self._last = now

    def split(self, name: str, first: str, seconds: float) -> None:
        """Split ``seconds`` of stage ``name`` off as stage ``first``, before it."""
        whole = self._seconds.pop(name)
        self._seconds[first] = min(seconds, whole)
        self._seconds[name] = whole - self._seconds[first]

    def total(self) -> float:
        return round(sum(self._seconds.values()), 3)

    def rounded(self) -> dict[str, float]:
        return {k: round(v, 3) for k, v in self._seconds.items()}
