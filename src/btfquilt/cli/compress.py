"""The compression commands: ``compress`` (a BTF into a material bundle) and
``evaluate-compression`` (rate-distortion of the methods on a BTF)."""

from __future__ import annotations

import argparse
import math
import time
from pathlib import Path
from typing import Any

from ..errors import BtfquiltError
from ._args import COUNT, MAX_SEED, NONNEGATIVE, SEED, bounded


def add_compress(sub: Any) -> None:
    p = sub.add_parser(
        "compress",
        help="compress a BTF into a material bundle (NAME.btfc)",
        description="Compress a BTF into a material bundle (NAME.btfc). The compression ratio "
        "it reports (and --target-ratio) is dense 8-bit bytes (views x lights x rows x cols x 3 "
        "channels, one byte each) : payload bytes (the bundle's arrays, not its manifest or a "
        "Quilting Map); see docs/format-bundle.md.",
    )
    p.add_argument(
        "input",
        nargs="+",
        help="a BTF store, NAME.btf.zarr (a path or a URL: s3://BUCKET/NAME.btf.zarr); "
        "several: each to OUTPUT/NAME.btfc, on one scheduler",
    )
    p.add_argument(
        "-o",
        "--output",
        required=True,
        help="output bundle, NAME.btfc; with several inputs, an existing folder",
    )
    p.add_argument(
        "--preset", default="balanced", help="paper, balanced or small (default balanced)"
    )
    p.add_argument("--basis", choices=("sh", "hsh"), help="light basis")
    p.add_argument("--light-order", type=COUNT, help="light basis order n (n*n coefficients)")
    p.add_argument("--transfer", choices=("linear", "srgb"), help="domain of the fit")
    p.add_argument(
        "--view-components",
        type=NONNEGATIVE,
        help="view PCA weights J (0: keep every view sample)",
    )
    p.add_argument("--texel-components", type=NONNEGATIVE, help="texel PCA components M (0: none)")
    p.add_argument(
        "--target-ratio",
        type=bounded(float, 1),
        help="choose M to reach this compression ratio (see above)",
    )
    p.add_argument("--quantization", choices=("float16", "uint8"))
    p.add_argument(
        "--regularization", type=bounded(float, 0), help="relative Tikhonov weight (1e-4)"
    )
    p.add_argument("--seed", type=SEED, help=f"0 to {MAX_SEED}")
    p.add_argument("--no-holdout", action="store_true", help="skip the held-out-light measure")
    p.add_argument(
        "--scheduler",
        help="stream over texel tiles through Dask: 'threads' (here, bounded memory) or a "
        "dask.distributed scheduler address (tcp://HOST:8786); default: in memory",
    )
    p.add_argument("--tile", type=COUNT, help="tile edge in texels (default: the store's chunk)")
    p.add_argument("--force", action="store_true", help="overwrite an existing output")
    p.add_argument("--json", action="store_true", help="print the report as one JSON object")
    p.set_defaults(run=_compress)


def _compress_config(a: argparse.Namespace) -> Any:
    from dataclasses import replace

    from ..compress.config import preset

    cfg = preset(a.preset).with_(
        basis=a.basis,
        light_order=a.light_order,
        transfer=a.transfer,
        quantization=a.quantization,
        regularization=a.regularization,
        seed=a.seed,
    )
    if a.view_components is not None:
        j = a.view_components
        cfg = cfg.with_(view_stage="pca" if j > 0 else "none", view_components=j or None)
    if a.texel_components is not None:  # an explicit M overrides the preset's target ratio
        m = a.texel_components
        cfg = replace(cfg, texel_stage="pca" if m > 0 else "none", target_ratio=None)
        cfg = cfg.with_(texel_components=m or None)
    if a.target_ratio is not None:
        cfg = cfg.with_(texel_stage="pca", target_ratio=a.target_ratio)
    return cfg


def _compress(a: argparse.Namespace) -> dict[str, Any]:
    from .._atomic import BUNDLE, check_name, check_output, check_outputs
    from ..btf import open_btf
    from ..compress.run import compress_to_bundle

    if len(a.input) > 1:
        return _compress_many(a)
    [source] = a.input
    check_outputs([source], {"-o": a.output})
    check_output(a.output, a.force, BUNDLE)
    check_name(a.output, "bundle", "-o")
    cfg = _compress_config(a)
    return compress_to_bundle(
        open_btf(source),
        cfg,
        a.output,
        holdout=not a.no_holdout,
        force=a.force,
        scheduler=a.scheduler,
        tile=a.tile,
    )


def _compress_many(a: argparse.Namespace) -> dict[str, Any]:
    """Several stores, each to OUTPUT/NAME.btfc: a line per material as it ends (a JSON object
    with --json); the exit status is 2 if any failed, and the last line names them."""
    import json
    import sys

    from .._remote import location
    from ..compress.run import compress_bundles

    folder = Path(a.output)
    if not folder.is_dir():
        raise BtfquiltError(
            "with several inputs, -o is an existing folder for their bundles", path=folder
        )
    jobs: list[tuple[str, Path]] = []
    for src in a.input:
        name = location(src).name.removesuffix("/")
        for ending in (".btf.zarr", ".zarr"):
            name = name.removesuffix(ending)
        out = folder / f"{name}.btfc"
        if any(out == o for _, o in jobs):
            raise BtfquiltError(f"two inputs are both named {name!r}", path=out, field="-o")
        jobs.append((src, out))
    cfg = _compress_config(a)

    def said(src: str, result: dict[str, Any] | BtfquiltError) -> None:
        if isinstance(result, BtfquiltError):
            line = (
                json.dumps({"input": src, "error": str(result)})
                if a.json
                else f"{src}: failed: {result}"
            )
        elif a.json:
            line = json.dumps(result)
        else:
            line = (
                f"{src}: {result['ratio']:.1f}:1, PSNR {result['psnr']:.2f} dB, "
                f"{result['seconds_compress']:.1f} s -> {result['output']}"
            )
        print(line, flush=True)
        sys.stderr.flush()

    failed = compress_bundles(
        jobs,
        cfg,
        said=said,
        holdout=not a.no_holdout,
        force=a.force,
        scheduler=a.scheduler,
        tile=a.tile,
    )
    if failed:
        raise BtfquiltError(f"{len(failed)} of {len(jobs)} materials failed: {', '.join(failed)}")
    return {"materials": len(jobs), "failed": 0, "outputs": [str(o) for _, o in jobs]}


def add_evaluate_compression(sub: Any) -> None:
    p = sub.add_parser(
        "evaluate-compression",
        help="rate-distortion of the paper's method, per-view PCA and our presets on a BTF",
    )
    p.add_argument("input", help="a BTF store, NAME.btf.zarr")
    p.add_argument("-o", "--output", required=True, help="the plot, rd.png")
    p.add_argument("--side-by-side", help="reference vs reconstructions (default OUTPUT-side.png)")
    p.add_argument("--crop", help="evaluate on ROW0:ROW1,COL0:COL1 of the texels")
    p.add_argument("--orders", default="2,3,4,5,6", help="SH orders of the paper's method")
    p.add_argument("--ratios", default="60,130,300,600", help="target ratios of our stages")
    p.add_argument("--force", action="store_true", help="overwrite existing outputs")
    p.add_argument("--json", action="store_true", help="print the points as one JSON object")
    p.set_defaults(run=_evaluate_compression)


def _evaluate_compression(a: argparse.Namespace) -> dict[str, Any]:
    from .._atomic import FILE, check_name, check_output, check_outputs
    from ..btf import open_btf
    from ..compress.evaluate import plot_rate_distortion, rate_distortion, side_by_side
    from ..render.exposure import exposed

    try:
        orders = [int(x) for x in a.orders.split(",")]
        ratios = [float(x) for x in a.ratios.split(",")]
        if not all(math.isfinite(r) and r >= 1 for r in ratios):
            raise ValueError(a.ratios)
    except ValueError:
        raise BtfquiltError("expected comma-separated numbers", field="--orders/--ratios") from None
    out = Path(a.output)
    side = Path(a.side_by_side) if a.side_by_side else out.with_name(out.stem + "-side.png")
    check_outputs([a.input], {"-o": out, "--side-by-side": side})
    for path, option in ((out, "-o"), (side, "--side-by-side")):
        check_output(path, a.force, FILE)
        check_name(path, "png", option)
    btf = open_btf(a.input)
    if a.crop:
        from ..io import crop

        btf = crop(btf, a.crop)
    t = time.perf_counter()
    points, models = rate_distortion(btf, orders=orders, ratios=ratios)
    plot_rate_distortion(points, out, title=f"{btf.name} {btf.shape}", force=a.force)
    side_by_side(btf, models, side, display=exposed, force=a.force)
    return {
        "output": str(out),
        "side_by_side": str(side),
        "points": points,
        "seconds": round(time.perf_counter() - t, 1),
    }
