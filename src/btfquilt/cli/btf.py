"""The BTF store's commands: ``sample``, ``import``, ``info``, ``preview``, ``materials``."""

from __future__ import annotations

import argparse
import math
import time
from typing import Any

from ..errors import BtfquiltError
from ._args import DEFAULT_MATERIAL, MAX_SEED, SEED


def add_sample(sub: Any) -> None:
    p = sub.add_parser(
        "sample",
        help="render a built-in material with the virtual gonioreflectometer (or Mitsuba 3)",
        description="--renderer mitsuba path-traces a built-in material or your own Mitsuba 3 "
        "scene (--scene FILE.xml; conventions in docs/mitsuba.md), resumably (--resume).",
    )
    p.add_argument(
        "--material", help=f"built-in material (see `materials`; default {DEFAULT_MATERIAL})"
    )
    p.add_argument(
        "--renderer",
        choices=("builtin", "mitsuba"),
        default="builtin",
        help="builtin: the ray-marching gonioreflectometer (single scattering); mitsuba: path "
        "tracing with interreflection (needs the mitsuba package)",
    )
    p.add_argument("--scene", help="with --renderer mitsuba: your Mitsuba 3 scene, FILE.xml")
    p.add_argument("--spp", type=int, help="mitsuba: samples per texel (default 16)")
    p.add_argument(
        "--max-depth", type=int, help="mitsuba: longest path in segments, -1 unbounded (default 6)"
    )
    p.add_argument(
        "--integrator",
        choices=("path", "volpath", "direct"),
        help="mitsuba: path (default), volpath (media), direct (no interreflection)",
    )
    p.add_argument(
        "--variant",
        choices=("auto", "cuda_ad_rgb", "llvm_ad_rgb", "scalar_rgb"),
        help="mitsuba: auto (default) takes CUDA on a GPU, else LLVM where found, else scalar",
    )
    p.add_argument(
        "--resume",
        action="store_true",
        help="mitsuba: continue an interrupted run from the views it kept in OUTPUT.partial",
    )
    p.add_argument("--size", type=int, default=64, help="texels per side (default 64)")
    p.add_argument(
        "--directions",
        default="ubo2003",
        help="view directions: ubo2003, ubo2014 or uniform-N (default ubo2003)",
    )
    p.add_argument("--light-directions", help="light directions, if not the view directions")
    p.add_argument("--seed", type=SEED, default=0, help=f"0 to {MAX_SEED} (default 0)")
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
    from ..btf import store_bytes
    from ..directions import direction_set
    from ..sample import sample_material

    _check_store_output(a.output, a.force)  # before the material is made
    if a.supersample < 1 or a.supersample > 8:
        raise BtfquiltError(f"expected 1 to 8, got {a.supersample}", field="--supersample")
    views = direction_set(a.directions)
    lights = direction_set(a.light_directions) if a.light_directions else views
    if a.renderer == "mitsuba":
        return _sample_mitsuba(a, views, lights)
    for option in ("scene", "spp", "max_depth", "integrator", "variant"):
        if getattr(a, option) is not None:
            flag = "--" + option.replace("_", "-")
            raise BtfquiltError("only with --renderer mitsuba", field=flag)
    if a.resume:
        raise BtfquiltError("only with --renderer mitsuba", field="--resume")
    a.material = a.material or DEFAULT_MATERIAL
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


def _sample_mitsuba(a: argparse.Namespace, views: Any, lights: Any) -> dict[str, Any]:
    import sys

    from .._atomic import check_outputs
    from ..btf import store_bytes
    from ..sample.mitsuba import (
        DEFAULT_MAX_DEPTH,
        DEFAULT_SPP,
        RenderSettings,
        partial_path,
        render_mitsuba,
    )

    if a.scene is not None and a.material is not None:
        raise BtfquiltError("give --material or --scene, not both", field="--scene")
    if a.supersample != 2:
        raise BtfquiltError("only with the builtin renderer (use --spp)", field="--supersample")
    check_outputs([a.scene], {"-o": a.output})
    settings = RenderSettings(
        spp=DEFAULT_SPP if a.spp is None else a.spp,
        max_depth=DEFAULT_MAX_DEPTH if a.max_depth is None else a.max_depth,
        integrator=a.integrator or "path",
        seed=a.seed,
    )
    try:
        summary = render_mitsuba(
            a.output,
            views,
            lights,
            material=None if a.scene else (a.material or DEFAULT_MATERIAL),
            scene_file=a.scene,
            size=a.size,
            material_seed=a.seed,
            settings=settings,
            variant=a.variant or "auto",
            dtype=a.dtype,
            force=a.force,
            resume=a.resume,
        )
    except KeyboardInterrupt:
        kept = partial_path(a.output)
        if kept.is_dir():
            print(
                f"btfquilt sample: finished views are kept in {kept}; the same command with "
                "--resume continues",
                file=sys.stderr,
            )
        raise
    return {
        **summary,
        "shape": [len(views), len(lights), a.size, a.size, 3],
        "views": views.name,
        "lights": lights.name,
        "bytes": store_bytes(a.output),
    }


def add_info(sub: Any) -> None:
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
    from ..btf import describe_store, open_btf, verify_btf

    if a.verify:
        btf = open_btf(a.path)
        return {"path": str(btf.path), **verify_btf(btf)}
    return describe_store(a.path)


def add_preview(sub: Any) -> None:
    p = sub.add_parser("preview", help="write a labelled contact sheet of a BTF as a PNG")
    p.add_argument("path")
    p.add_argument("-o", "--output", required=True, help="output PNG")
    p.add_argument("--cell", type=int, help="edge of a grid cell in pixels")
    p.add_argument("--force", action="store_true", help="overwrite an existing output")
    p.set_defaults(run=_preview)


def _preview(a: argparse.Namespace) -> dict[str, Any]:
    from .._atomic import FILE, check_name, check_output, check_outputs
    from ..btf import open_btf
    from ..preview import save_contact_sheet

    check_outputs([a.path], {"-o": a.output})
    check_output(a.output, a.force, FILE)
    check_name(a.output, "png", "-o")
    if a.cell is not None and not 16 <= a.cell <= 1024:
        raise BtfquiltError(f"expected 16 to 1024 pixels, got {a.cell}", field="--cell")
    out = save_contact_sheet(open_btf(a.path), a.output, force=a.force, cell=a.cell)
    return {"output": str(out)}


def add_import(sub: Any) -> None:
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
    from .._atomic import check_outputs
    from .._remote import is_url
    from ..btf import store_bytes
    from ..io import import_btf

    if not is_url(a.output):
        check_outputs([a.path], {"-o": a.output})
    _check_store_output(a.output, a.force)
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
    decoded = float(math.prod(btf.shape)) * 4  # bytes as float32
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


def add_materials(sub: Any) -> None:
    p = sub.add_parser("materials", help="list the built-in materials")
    p.set_defaults(run=_materials)


def _materials(a: argparse.Namespace) -> dict[str, Any]:
    from ..sample.materials import MATERIALS

    return {m.name: m.description for m in MATERIALS.values()}


def _check_store_output(output: str, force: bool) -> None:
    """A store's output, a path or a URL (s3://BUCKET/NAME.btf.zarr): refused if it exists
    without ``force``, or if its name does not end in .btf.zarr."""
    from pathlib import Path

    from .._atomic import STORE, check_name
    from .._remote import StoreURL, check_store_output

    where = check_store_output(output, force, STORE)
    check_name(Path(where.name) if isinstance(where, StoreURL) else where, "store", "-o")
