"""Make, compress, synthesize and render bidirectional texture functions (BTFs).

The command line, ``btfquilt SUBCOMMAND ...``: each subcommand parses, calls the library, reports.

Expected failures (:class:`~btfquilt.errors.BtfquiltError`), and errors of the machine
(OSError: a full disk, a read-only folder), print one line and exit 2; Ctrl-C, SIGTERM and SIGHUP
stop cleanly (exit 128 + the signal: 130, 143, 129), leaving no partial output. Numbers given as
options are checked when they are parsed (finite, within range). When the reader of stdout goes
away (``btfquilt info X | head -1``) the command ends quietly with exit 1: its output was not
all delivered.
"""

from __future__ import annotations

import argparse
import errno
import json
import math
import os
import sys
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from . import __version__
from ._atomic import interrupt_status
from ._progress import ctrl_c_checked
from .errors import BtfquiltError

DEFAULT_MATERIAL = "beetle"


# -- argument types: numbers are finite and within range, or refused before anything runs -------


def _bounded(
    kind: type[int] | type[float],
    lo: float | None = None,
    hi: float | None = None,
    *,
    above: bool = False,
) -> Callable[[str], Any]:
    """An argparse type: a finite ``kind`` (int or float) in [lo, hi], or (lo, hi] with
    ``above``; ``nan`` and ``inf`` are refused."""
    noun = "an integer" if kind is int else "a number"
    if lo is not None and hi is not None:
        want = f"{noun} {'>' if above else '>='} {lo:g} and <= {hi:g}"
        if kind is int and not above:
            want = f"{noun} from {int(lo)} to {int(hi)}"
    elif lo is not None:
        want = f"{noun} {'>' if above else '>='} {lo:g}"
    elif hi is not None:
        want = f"{noun} <= {hi:g}"
    else:
        want = "a finite number" if kind is float else noun

    def parse(text: str) -> Any:
        try:
            x = kind(text)
        except (ValueError, OverflowError):
            raise argparse.ArgumentTypeError(f"expected {want}, got {text!r}") from None
        if isinstance(x, float) and not math.isfinite(x):
            raise argparse.ArgumentTypeError(f"expected {want}, got {text!r}")
        if (lo is not None and (x <= lo if above else x < lo)) or (hi is not None and x > hi):
            raise argparse.ArgumentTypeError(f"expected {want}, got {text!r}")
        return x

    parse.__name__ = kind.__name__
    return parse


#: Seeds: what ``numpy.random.default_rng`` takes, kept to 32 bits (JSON and the browser too).
MAX_SEED = 2**32 - 1
_SEED = _bounded(int, 0, MAX_SEED)
_COUNT = _bounded(int, 1)  # frames, candidates, channels, ...
_NONNEGATIVE = _bounded(int, 0)
_POSITIVE = _bounded(float, 0, above=True)


def _add_sample(sub: Any) -> None:
    p = sub.add_parser(
        "sample", help="render a built-in material with the virtual gonioreflectometer"
    )
    p.add_argument(
        "--material", default=DEFAULT_MATERIAL, help="built-in material (see `materials`)"
    )
    p.add_argument("--size", type=int, default=64, help="texels per side (default 64)")
    p.add_argument(
        "--directions",
        default="ubo2003",
        help="view directions: ubo2003, ubo2014 or uniform-N (default ubo2003)",
    )
    p.add_argument("--light-directions", help="light directions, if not the view directions")
    p.add_argument("--seed", type=_SEED, default=0, help=f"0 to {MAX_SEED} (default 0)")
    p.add_argument("--supersample", type=int, default=2, help="rays per pixel per axis (default 2)")
    p.add_argument(
        "--dtype",
        choices=("float16", "float32"),
        default="float16",
        help="storage type on disk (default float16)",
    )
    p.add_argument("-o", "--output", required=True, help="output store, NAME.btf.zarr")
    p.add_argument("--force", action="store_true", help="overwrite an existing output")
    p.add_argument("--json", action="store_true", help="print the summary as one JSON object")
    p.set_defaults(run=_sample)


def _sample(a: argparse.Namespace) -> dict[str, Any]:
    from ._atomic import STORE, check_output
    from .btf import store_bytes
    from .directions import direction_set
    from .sample import sample_material

    check_output(a.output, a.force, STORE)  # before the material is made
    if a.supersample < 1 or a.supersample > 8:
        raise BtfquiltError(f"expected 1 to 8, got {a.supersample}", field="--supersample")
    views = direction_set(a.directions)
    lights = direction_set(a.light_directions) if a.light_directions else views
    t = time.perf_counter()
    btf = sample_material(
        a.material,
        a.size,
        views,
        lights,
        seed=a.seed,
        supersample=a.supersample,
        out=a.output,
        dtype=a.dtype,
        force=a.force,
    )
    return {
        "output": str(btf.path),
        "material": a.material,
        "shape": list(btf.shape),
        "views": views.name,
        "lights": lights.name,
        "bytes": store_bytes(a.output),
        "seconds": round(time.perf_counter() - t, 3),
    }


def _add_info(sub: Any) -> None:
    p = sub.add_parser("info", help="describe a BTF store: shape, directions, size, value range")
    p.add_argument("path")
    p.add_argument("--json", action="store_true", help="print as one JSON object")
    p.add_argument(
        "--verify",
        action="store_true",
        help="read every shard whole, check its checksums and values, and print a verdict",
    )
    p.set_defaults(run=_info)


def _info(a: argparse.Namespace) -> dict[str, Any]:
    import numpy as np

    from ._progress import progress_bar
    from .btf import open_btf, store_bytes, verify_btf

    btf = open_btf(a.path)
    if a.verify:
        return {"path": str(btf.path), **verify_btf(btf)}
    lo, hi, total, count = np.inf, -np.inf, np.zeros(3), 0
    for _, block in progress_bar(btf.iter_views(), total=btf.shape[0], desc="scan", unit="view"):
        lo, hi = min(lo, float(block.min())), max(hi, float(block.max()))
        total += block.reshape(-1, 3).sum(axis=0, dtype=np.float64)
        count += block.size // 3

    def table(d: Any) -> dict[str, Any]:
        rings = sorted({round(float(t), 2) for t in np.degrees(d.theta)})
        return {"name": d.name, "count": len(d), "theta_rings_deg": rings}

    data = btf.data
    return {
        "path": str(btf.path),
        "name": btf.name,
        "shape": {
            k: n
            for k, n in zip(("views", "lights", "rows", "cols", "channels"), btf.shape, strict=True)
        },
        "dtype": str(data.dtype),
        "chunks": list(data.chunks),
        "shards": list(data.shards or []),
        "color_space": btf.color_space,
        "views": table(btf.views),
        "lights": table(btf.lights),
        "bytes_on_disk": store_bytes(a.path),
        "bytes_dense_8bit": int(np.prod(btf.shape)),
        "min": lo,
        "max": hi,
        "mean_rgb": [round(float(x), 6) for x in total / max(count, 1)],
        "provenance": btf.provenance,
    }


def _add_preview(sub: Any) -> None:
    p = sub.add_parser("preview", help="write a labelled contact sheet of a BTF as a PNG")
    p.add_argument("path")
    p.add_argument("-o", "--output", required=True, help="output PNG")
    p.add_argument("--cell", type=int, help="edge of a grid cell in pixels")
    p.add_argument("--force", action="store_true", help="overwrite an existing output")
    p.set_defaults(run=_preview)


def _preview(a: argparse.Namespace) -> dict[str, Any]:
    from ._atomic import FILE, check_output, check_outputs
    from .btf import open_btf
    from .preview import save_contact_sheet

    check_outputs([a.path], {"-o": a.output})
    check_output(a.output, a.force, FILE)
    if a.cell is not None and not 16 <= a.cell <= 1024:
        raise BtfquiltError(f"expected 16 to 1024 pixels, got {a.cell}", field="--cell")
    out = save_contact_sheet(open_btf(a.path), a.output, force=a.force, cell=a.cell)
    return {"output": str(out)}


def _add_import(sub: Any) -> None:
    p = sub.add_parser(
        "import",
        help="import a measured BTF (UBO2003/ATRIUM/UTIA images, UBO2014 .btf, image table)",
        description="Formats: ubo2003 (zip or folder of 'tl015 pl060 tv030 pv120.jpg'), utia "
        "('tv030_pv120/tl015_pl060_tv030_pv120.png|.exr'), ubo2014 (.btf, !DFMF08FC), table "
        "(images with a CSV/JSON direction table: file, theta_l, phi_l, theta_v, phi_v), "
        "btfquilt (a .btf.zarr store). See docs/formats-import.md.",
    )
    p.add_argument("path", help="the file or folder as downloaded")
    p.add_argument("-o", "--output", required=True, help="output store, NAME.btf.zarr")
    p.add_argument("--format", default="auto", help="skip detection: ubo2003, utia, ubo2014, ...")
    p.add_argument("--crop", help="ROW0:ROW1,COL0:COL1, half-open, row 0 at the top")
    p.add_argument(
        "--directions", help="resample views and lights to ubo2003, ubo2014 or uniform-N"
    )
    p.add_argument("--light-directions", help="resample lights to this set instead")
    p.add_argument(
        "--dtype",
        choices=("float16", "float32"),
        default="float16",
        help="storage type on disk (default float16)",
    )
    p.add_argument("--force", action="store_true", help="overwrite an existing output")
    p.add_argument("--json", action="store_true", help="print the summary as one JSON object")
    p.set_defaults(run=_import)


def _import(a: argparse.Namespace) -> dict[str, Any]:
    import numpy as np

    from ._atomic import check_outputs
    from .btf import store_bytes
    from .io import import_btf

    check_outputs([a.path], {"-o": a.output})
    t = time.perf_counter()
    btf = import_btf(
        a.path,
        a.output,
        format=a.format,
        crop=a.crop,
        views=a.directions,
        lights=a.light_directions,
        dtype=a.dtype,
        force=a.force,
    )
    seconds = time.perf_counter() - t
    decoded = float(np.prod(btf.shape)) * 4
    return {
        "output": str(btf.path),
        "format": btf.provenance.get("format"),
        "shape": list(btf.shape),
        "views": btf.views.name,
        "lights": btf.lights.name,
        "crop": btf.provenance.get("crop"),
        "dtype": a.dtype,
        "bytes": store_bytes(a.output),
        "seconds": round(seconds, 3),
        "decoded_mb_per_s": round(decoded / 1e6 / max(seconds, 1e-9), 1),
    }


def _size(text: str) -> tuple[int, int]:
    """``256`` or ``512x256`` (width x height) to (rows, cols)."""
    try:
        w, _, h = text.lower().partition("x")
        return (int(h or w), int(w))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected N or WxH, got {text!r}") from None


def _add_quilt_options(p: argparse.ArgumentParser, unit: str) -> None:
    """The options of the quilting itself, as ``quilt-image`` and ``synthesize`` share them."""
    p.add_argument("--size", type=_size, default=(256, 256), help="N or WxH (default 256)")
    p.add_argument(
        "--patch", type=_bounded(int, 2), default=32, help=f"patch edge in {unit} (default 32)"
    )
    p.add_argument(
        "--overlap",
        type=_NONNEGATIVE,
        help=f"overlap in {unit} (default: the narrowest of 1/3, 1/2, 5/8 of the patch whose "
        "first rows of patches join smoothly enough)",
    )
    p.add_argument(
        "--rule",
        choices=("seam", "paper", "efros-freeman"),
        default="seam",
        help="patch choice: the cheapest cut of the --candidates best matches (default), one "
        "within --p of equation (2), or within --tolerance of the best",
    )
    p.add_argument("--candidates", type=_COUNT, default=16, help="short list of --rule seam")
    p.add_argument("--p", type=_bounded(float, 0), default=0.1, help="tolerance p of equation (2)")
    p.add_argument(
        "--tolerance", type=_bounded(float, 0), default=0.1, help="Efros-Freeman tolerance"
    )
    p.add_argument("--cut-cost", choices=("seam", "overlap"), default="seam", help="cut price")
    p.add_argument("--seed", type=_SEED, default=0, help=f"0 to {MAX_SEED} (default 0)")
    p.add_argument("--tileable", action="store_true", help="make the output tile seamlessly")


def _quilt_options(a: argparse.Namespace) -> dict[str, Any]:
    return {
        "rule": a.rule,
        "candidates": a.candidates,
        "p": a.p,
        "tolerance": a.tolerance,
        "cut_cost": a.cut_cost,
        "seed": a.seed,
        "tileable": a.tileable,
    }


def _add_quilt_image(sub: Any) -> None:
    p = sub.add_parser("quilt-image", help="image quilting of a plain image (PNG, JPEG, ...)")
    p.add_argument("input", help="the sample image")
    p.add_argument("-o", "--output", required=True, help="output PNG")
    _add_quilt_options(p, "pixels")
    p.add_argument("--seams", help="also write the output with its seams drawn, as this PNG")
    p.add_argument("--map", help="also write the Quilting Map (.qmap.npz)")
    p.add_argument("--force", action="store_true", help="overwrite existing outputs")
    p.add_argument("--json", action="store_true", help="print the summary as one JSON object")
    p.set_defaults(run=_quilt_image)


def _quilt_image(a: argparse.Namespace) -> dict[str, Any]:
    import numpy as np

    from ._atomic import FILE, atomic_file, check_output, check_outputs
    from .synth.image import load_image, quilt_image, save_png, seam_overlay
    from .synth.metrics import seam_ratio
    from .synth.quilt import random_tiling

    outputs = {"-o": a.output, "--seams": a.seams, "--map": a.map}
    check_outputs([a.input], outputs)
    for out in outputs.values():
        if out:
            check_output(out, a.force, FILE)
    image = load_image(a.input)
    t = time.perf_counter()
    result, qm = quilt_image(image, a.size, a.patch, a.overlap, **_quilt_options(a))
    seconds = time.perf_counter() - t
    with atomic_file(a.output, a.force) as tmp:
        save_png(result, tmp)
    if a.seams:
        with atomic_file(a.seams, a.force) as tmp:
            save_png(seam_overlay(result, qm), tmp)
    if a.map:
        qm.save(a.map, a.force)
    values = image.astype(np.float32) / 255.0
    baseline = random_tiling(image.shape[:2], a.size, a.patch, qm.meta["overlap"], a.seed)
    return {
        "output": a.output,
        "size": list(qm.size),
        "patch": a.patch,
        "overlap": qm.meta["overlap"],
        "overlap_trials": qm.meta["overlap_trials"],
        "seconds": round(seconds, 4),
        "seam_ratio": round(seam_ratio(qm, values), 4),
        "seam_ratio_random": round(seam_ratio(baseline, values), 4),
    }


def _add_synthesize(sub: Any) -> None:
    p = sub.add_parser(
        "synthesize",
        help="quilt a compressed material into a Quilting Map",
        description="Quilt a compressed material into a Quilting Map: a NAME.qmap.npz file "
        "(-o), or, with --into-bundle, quilting_map.bin inside the bundle itself, where the "
        "renderer finds it (docs/format-bundle.md). Defaults are the measured best; "
        "--overlap 5 --rule paper --cut-cost overlap --features paper is the paper's method.",
    )
    p.add_argument("material", help="a compressed material bundle, NAME.btfc")
    p.add_argument("-o", "--output", help="output Quilting Map, NAME.qmap.npz")
    p.add_argument(
        "--into-bundle",
        action="store_true",
        help="store the map in the bundle (quilting_map.bin); an existing one only with --force",
    )
    _add_quilt_options(p, "texels")
    p.add_argument("--features", choices=("metric", "paper"), default="metric")
    p.add_argument("--bands", type=_COUNT, default=2, help="light bands matched (paper features)")
    p.add_argument(
        "--max-theta",
        type=_bounded(float, 0, 90),
        default=30.0,
        help="views matched (paper features): within this many degrees of the normal",
    )
    p.add_argument("--channels", type=_COUNT, default=16, help="feature channels (default 16)")
    p.add_argument("--preview", help="preview PNG (default: the output with .png)")
    p.add_argument("--force", action="store_true", help="overwrite existing outputs")
    p.add_argument("--json", action="store_true", help="print the summary as one JSON object")
    p.set_defaults(run=_synthesize)


def _synthesize(a: argparse.Namespace) -> dict[str, Any]:
    from ._atomic import FILE, atomic_file, check_output, check_outputs
    from .compress import load_bundle
    from .compress.bundle import QUILTING_MAP, attach_quilting_map
    from .synth.material import btf_seam_ratio, preview, synthesize
    from .synth.quilt import random_tiling

    if not a.output and not a.into_bundle:
        raise BtfquiltError("expected -o OUTPUT.qmap.npz, --into-bundle, or both", field="-o")
    out = Path(a.output) if a.output else None
    shown = Path(a.preview) if a.preview else None
    if shown is None and out is not None:
        shown = out.with_name(out.name.split(".")[0] + ".png")
    check_outputs([a.material], {"-o": out, "--preview": shown})
    for path in (out, shown):
        if path is not None:
            check_output(path, a.force, FILE)
    bundle = Path(a.material)
    if a.into_bundle and not a.force and (bundle / f"{QUILTING_MAP}.bin").exists():
        raise BtfquiltError(
            "already holds a Quilting Map (use --force to replace it)", path=bundle,
            field=QUILTING_MAP,
        )  # fmt: skip
    model = load_bundle(bundle)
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
    if out is not None:
        qm.save(out, a.force)
    if a.into_bundle:
        attach_quilting_map(bundle, qm, a.force, model=model)
    if shown is not None:
        with atomic_file(shown, a.force) as tmp:
            preview(model, qm).save(tmp, format="PNG")
    baseline = random_tiling(model.size, a.size, a.patch, qm.meta["overlap"], a.seed)
    return {
        "output": None if out is None else str(out),
        "bundle": str(bundle / f"{QUILTING_MAP}.bin") if a.into_bundle else None,
        "preview": None if shown is None else str(shown),
        "size": list(qm.size),
        "overlap": qm.meta["overlap"],
        "overlap_trials": qm.meta["overlap_trials"],
        **report,
        "seam_ratio": round(btf_seam_ratio(model, qm), 4),
        "seam_ratio_random": round(btf_seam_ratio(model, baseline), 4),
    }


def _add_materials(sub: Any) -> None:
    p = sub.add_parser("materials", help="list the built-in materials")
    p.set_defaults(run=_materials)


def _materials(a: argparse.Namespace) -> dict[str, Any]:
    from .sample import MATERIALS

    return {m.name: m.description for m in MATERIALS.values()}


def _add_demo(sub: Any) -> None:
    p = sub.add_parser("demo", help="the main job: the paper's experiment end to end, a report")
    p.add_argument("-o", "--output", default="out/demo", help="output folder (default out/demo)")
    p.add_argument("--material", default=DEFAULT_MATERIAL, help="built-in material to sample")
    p.add_argument("--btf", help="use this BTF store (e.g. an imported one) instead of sampling")
    p.add_argument(
        "--size", type=_bounded(int, 8, 4096), default=64, help="sample edge in texels (default 64)"
    )
    p.add_argument("--patch", type=_bounded(int, 2), default=32, help="patch edge (default 32)")
    p.add_argument(
        "--output-size",
        type=_bounded(int, 1, 65536),
        default=256,
        help="synthesized edge (default 256)",
    )
    p.add_argument(
        "--render-size", type=_bounded(int, 16, 16384), default=512, help="figure edge in pixels"
    )
    p.add_argument(
        "--frames", type=_bounded(int, 1, 100000), default=48, help="turntable frames (default 48)"
    )
    p.add_argument("--force", action="store_true", help="overwrite earlier outputs")
    p.add_argument("--json", action="store_true", help="print the summary as one JSON object")
    p.set_defaults(run=_demo)


def _demo(a: argparse.Namespace) -> dict[str, Any]:
    from .demo import DemoOptions, run_demo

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


def _add_render(sub: Any) -> None:
    from .render.material import REALTIME_COMPONENTS

    p = sub.add_parser("render", help="render a material bundle on a mesh (headless GL)")
    p.add_argument("bundle", help="a compressed material bundle, NAME.btfc")
    p.add_argument("-o", "--output", required=True, help="output PNG")
    p.add_argument("--qmap", help="a Quilting Map, NAME.qmap.npz (default: the bundle's own)")
    p.add_argument("--mesh", default="torus-knot", help="plane, sphere, torus-knot or a file")
    p.add_argument(
        "--light",
        action="append",
        help="point light X,Y,Z[:INTENSITY][:R,G,B] (repeatable, up to 4; default one above)",
    )
    p.add_argument("--camera", help="orbit:AZ,EL,DIST or eye=X,Y,Z;target=X,Y,Z;fov=DEG")
    p.add_argument("--size", type=_size, default=(768, 1024), help="WxH (default 1024x768)")
    p.add_argument(
        "--uv-scale", type=_bounded(float, 0, 1e6, above=True), default=1.0,
        help="texture repeats (default 1)",
    )  # fmt: skip
    p.add_argument("--exposure", type=_bounded(float, 0, 1e12, above=True), default=1.0)
    p.add_argument("--tonemap", choices=("clip", "reinhard", "aces"), default="aces")
    p.add_argument("--filter", choices=("nearest", "bilinear", "full"), default="full")
    p.add_argument("--overlay", choices=("none", "quilting-map", "seams"), default="none")
    p.add_argument(
        "--components",
        type=_NONNEGATIVE,
        default=REALTIME_COMPONENTS,
        help=f"texel components decoded (default {REALTIME_COMPONENTS}; 0: all)",
    )
    p.add_argument(
        "--dense",
        metavar="STORE",
        help="render the dense sample NAME.btf.zarr itself (uncompressed) through the same map",
    )
    p.add_argument("--turntable", help="also write a turntable video, NAME.mp4")
    _add_any_sample(p)
    p.add_argument("--orbit", choices=("light", "camera"), default="light")
    p.add_argument(
        "--frames", type=_bounded(int, 1, 100000), default=90, help="turntable frames (default 90)"
    )
    p.add_argument("--fps", type=_bounded(float, 0, 1000, above=True), default=30.0)
    p.add_argument("--force", action="store_true", help="overwrite existing outputs")
    p.add_argument("--json", action="store_true", help="print the summary as one JSON object")
    p.set_defaults(run=_render)


def _render(a: argparse.Namespace) -> dict[str, Any]:
    from ._atomic import FILE, check_output, check_outputs
    from .render.camera import parse_camera, parse_light
    from .render.context import gl_info
    from .render.mesh import get_mesh
    from .render.renderer import Renderer
    from .render.scene import (
        default_camera,
        default_lights,
        load_material,
        save_png,
        turntable_frames,
    )
    from .render.video import write_video

    inputs = [a.bundle, a.qmap, a.dense, a.mesh]  # a mesh file; a built-in name is no file
    check_outputs(inputs, {"-o": a.output, "--turntable": a.turntable})
    check_output(a.output, a.force, FILE)
    if a.turntable:
        check_output(a.turntable, a.force, FILE)
    if a.frames < 1:
        raise BtfquiltError(f"expected at least 1 frame, got {a.frames}", field="frames")
    mesh = get_mesh(a.mesh)
    camera = parse_camera(a.camera) if a.camera else default_camera(mesh)
    lights = [parse_light(s) for s in a.light] if a.light else default_lights(mesh)
    material = load_material(
        a.bundle, a.qmap, a.components or None, a.dense, any_sample=a.any_sample
    )
    kw = {
        "exposure": a.exposure,
        "tonemap": a.tonemap,
        "filter": a.filter,
        "overlay": a.overlay,
        "uv_scale": a.uv_scale,
    }
    t = time.perf_counter()
    with Renderer(material, (a.size[1], a.size[0])) as r:  # _size gives (rows, cols)
        save_png(r.render(mesh, camera, lights, **kw), a.output, a.force)
        result: dict[str, Any] = {"output": a.output, "seconds": 0.0}
        if a.turntable:
            frames = turntable_frames(r, mesh, camera, lights, a.frames, a.orbit, **kw)
            write_video(frames, a.turntable, a.fps, a.force, total=a.frames)
            result["turntable"] = a.turntable
        result["seconds"] = round(time.perf_counter() - t, 3)
        result["gl"] = gl_info(r.ctx)["renderer"]
    result["material"] = material.info
    return result


def _add_compress(sub: Any) -> None:
    p = sub.add_parser("compress", help="compress a BTF into a material bundle (NAME.btfc)")
    p.add_argument("input", help="a BTF store, NAME.btf.zarr")
    p.add_argument("-o", "--output", required=True, help="output bundle, NAME.btfc")
    p.add_argument(
        "--preset", default="balanced", help="paper, balanced or small (default balanced)"
    )
    p.add_argument("--basis", choices=("sh", "hsh"), help="light basis")
    p.add_argument("--light-order", type=_COUNT, help="light basis order n (n*n coefficients)")
    p.add_argument("--transfer", choices=("linear", "srgb"), help="domain of the fit")
    p.add_argument(
        "--view-components",
        type=_NONNEGATIVE,
        help="view PCA weights J (0: keep every view sample)",
    )
    p.add_argument("--texel-components", type=_NONNEGATIVE, help="texel PCA components M (0: none)")
    p.add_argument("--target-ratio", type=_bounded(float, 1), help="choose M to reach this ratio")
    p.add_argument("--quantization", choices=("float16", "uint8"))
    p.add_argument(
        "--regularization", type=_bounded(float, 0), help="relative Tikhonov weight (1e-4)"
    )
    p.add_argument("--seed", type=_SEED, help=f"0 to {MAX_SEED}")
    p.add_argument("--no-holdout", action="store_true", help="skip the held-out-light measure")
    p.add_argument(
        "--scheduler",
        help="stream over texel tiles through Dask: 'threads' (here, bounded memory) or a "
        "dask.distributed scheduler address (tcp://HOST:8786); default: in memory",
    )
    p.add_argument("--tile", type=_COUNT, help="tile edge in texels (default: the store's chunk)")
    p.add_argument("--force", action="store_true", help="overwrite an existing output")
    p.add_argument("--json", action="store_true", help="print the report as one JSON object")
    p.set_defaults(run=_compress)


def _add_evaluate_compression(sub: Any) -> None:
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
    from ._atomic import FILE, check_output, check_outputs
    from .btf import open_btf
    from .compress.evaluate import plot_rate_distortion, rate_distortion, side_by_side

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
    for path in (out, side):
        check_output(path, a.force, FILE)
    btf = open_btf(a.input)
    if a.crop:
        from .io import crop

        btf = crop(btf, a.crop)
    t = time.perf_counter()
    points, models = rate_distortion(btf, orders=orders, ratios=ratios)
    plot_rate_distortion(points, out, title=f"{btf.name} {btf.shape}", force=a.force)
    side_by_side(btf, models, side, force=a.force)
    return {
        "output": str(out),
        "side_by_side": str(side),
        "points": points,
        "seconds": round(time.perf_counter() - t, 1),
    }


def _compress_config(a: argparse.Namespace) -> Any:
    from dataclasses import replace

    from .compress.config import preset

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
    from ._atomic import check_outputs
    from .btf import open_btf
    from .compress.run import compress_to_bundle

    check_outputs([a.input], {"-o": a.output})
    cfg = _compress_config(a)
    return compress_to_bundle(
        open_btf(a.input),
        cfg,
        a.output,
        holdout=not a.no_holdout,
        force=a.force,
        scheduler=a.scheduler,
        tile=a.tile,
    )


def _add_dense(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--dense",
        metavar="STORE",
        help="the dense sample, NAME.btf.zarr, for the compressed/dense toggle (default: the "
        "bundle's recorded input, where it exists)",
    )


def _add_any_sample(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--any-sample",
        action="store_true",
        help="use a --qmap made from another sample than this bundle's material (its "
        "sample_hash differs; refused otherwise)",
    )


def _add_view(sub: Any) -> None:
    p = sub.add_parser(
        "view", help="look at a material in the browser (WebGL2, a local server on 127.0.0.1)"
    )
    p.add_argument("bundle", help="a compressed material bundle, NAME.btfc")
    p.add_argument("--qmap", help="a Quilting Map, NAME.qmap.npz (default: the bundle's own)")
    p.add_argument("--mesh", default="plane", help="plane, sphere, torus-knot or a mesh file")
    p.add_argument(
        "--port", type=_bounded(int, 0, 65535), default=0,
        help="port on 127.0.0.1 (default: a free one)",
    )  # fmt: skip
    p.add_argument("--no-browser", action="store_true", help="print the URL, open no browser")
    _add_dense(p)
    _add_any_sample(p)
    p.set_defaults(run=_view)


def _view(a: argparse.Namespace) -> dict[str, Any]:
    from .viewer.commands import run_view

    return run_view(
        a.bundle,
        qmap=a.qmap,
        mesh=a.mesh,
        port=a.port,
        open_browser=not a.no_browser,
        dense=a.dense,
        any_sample=a.any_sample,
    )


def _add_export(sub: Any) -> None:
    p = sub.add_parser("export", help="write the browser viewer of a material as a static folder")
    p.add_argument("bundle", help="a compressed material bundle, NAME.btfc")
    p.add_argument("--html", required=True, metavar="DIR", help="the output folder")
    p.add_argument("--qmap", help="a Quilting Map, NAME.qmap.npz (default: the bundle's own)")
    p.add_argument("--mesh", default="plane", help="plane, sphere, torus-knot or a mesh file")
    _add_dense(p)
    _add_any_sample(p)
    p.add_argument("--force", action="store_true", help="overwrite an existing output")
    p.add_argument("--json", action="store_true", help="print the summary as one JSON object")
    p.set_defaults(run=_export)


def _export(a: argparse.Namespace) -> dict[str, Any]:
    from .viewer.commands import run_export

    return run_export(
        a.html, a.bundle, qmap=a.qmap, mesh=a.mesh, force=a.force, dense=a.dense,
        any_sample=a.any_sample,
    )  # fmt: skip


def _print(result: dict[str, Any], as_json: bool) -> None:
    if as_json:
        print(json.dumps(result))
        return
    for key, value in result.items():
        if isinstance(value, dict):
            print(f"{key}:")
            for k, v in value.items():
                print(f"  {k}: {v}")
        elif isinstance(value, list) and value and isinstance(value[0], dict):
            print(f"{key}:")
            for row in value:
                print("  " + "  ".join(f"{k}={v}" for k, v in row.items()))
        else:
            print(f"{key}: {value}")


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="btfquilt", description=__doc__.splitlines()[0])
    p.add_argument("--version", action="version", version=f"btfquilt {__version__}")
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for add in (
        _add_sample,
        _add_import,
        _add_info,
        _add_preview,
        _add_quilt_image,
        _add_synthesize,
        _add_materials,
        _add_demo,
        _add_compress,
        _add_evaluate_compression,
        _add_view,
        _add_export,
        _add_render,
    ):
        add(sub)
    return p


def _say(line: str) -> None:
    try:
        print(line, file=sys.stderr)
    except OSError:  # after SIGHUP the terminal may be gone
        pass


def main(argv: Sequence[str] | None = None) -> int:
    args = parser().parse_args(argv)
    try:
        # Ctrl-C, SIGTERM and SIGHUP raise KeyboardInterrupt here, so outputs are cleaned up.
        with ctrl_c_checked():
            result = args.run(args)
    except BtfquiltError as e:
        _say(f"btfquilt {args.command}: error: {e}")
        return 2
    except KeyboardInterrupt as e:
        _say(f"btfquilt {args.command}: interrupted; unfinished outputs were removed")
        return interrupt_status(e)
    except OSError as e:  # the machine's, not the input's: a full disk, a read-only folder
        _say(f"btfquilt {args.command}: error: {_os_error(e)}")
        return 2
    try:
        _print(result, getattr(args, "json", False))
        sys.stdout.flush()
    except BrokenPipeError:  # `btfquilt info X | head -1`: the reader has gone
        _quiet_stdout()
        return 1
    return 0


def _os_error(e: OSError) -> str:
    """``PATH: what`` of an OSError, as the other errors read."""
    what = e.strerror or errno.errorcode.get(e.errno or 0) or str(e) or type(e).__name__
    where = ": ".join(str(f) for f in (e.filename, e.filename2) if f is not None)
    return f"{where}: {what}" if where else what


def _quiet_stdout() -> None:
    """After a broken pipe on stdout: point it at the null device, so that the interpreter's
    flush at exit does not fail again (the Python documentation's way, in the note on SIGPIPE of
    the ``signal`` module)."""
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        os.close(devnull)
    except (OSError, ValueError, AttributeError):  # no file descriptor (captured in tests)
        pass


if __name__ == "__main__":
    sys.exit(main())
