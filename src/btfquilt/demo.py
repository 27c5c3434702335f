"""The main job: the paper's experiment end to end, with a report.

Sample (or take) a small BTF, compress it with the paper's method and with ours, synthesize a
larger texture by quilting on the compressed coefficients, render the paper's figures (planes
under two lights and from two viewpoints, a torus knot, a turntable with the light orbiting) and
write ``report.html`` with every picture and figure of merit.
"""

from __future__ import annotations

import html
import json
import os
import sys
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np
from PIL import Image

from ._atomic import BUNDLE, FILE, STORE, atomic_file, check_output, check_outputs
from .btf import BTF, open_btf
from .errors import BtfquiltError

__all__ = ["DemoOptions", "run_demo"]

_COMPRESSION_KEYS = (
    "ratio",
    "psnr",
    "psnr_heldout",
    "psnr_heldout_raw_interpolation",
    "rmse_linear",
    "output_bytes",
    "input_bytes_dense_8bit",
    "seconds_compress",
)


@dataclass(frozen=True)
class DemoOptions:
    """What the demo runs on. ``btf``: an existing store (e.g. an imported measured BTF) instead
    of sampling ``material``; ``size``: the sample's edge in texels."""

    material: str = "beetle"
    size: int = 64
    patch: int = 32
    output_size: int = 256
    btf: str | None = None
    render_size: int = 512
    frames: int = 48
    rd_crop: int = 64  # the whole default sample: 18 s of the run
    seed: int = 0

    def __post_init__(self) -> None:
        """Every option checked before anything runs (nothing is written for a bad one)."""
        from .sample import MATERIALS

        if self.btf is None and self.material not in MATERIALS:
            raise BtfquiltError(
                f"unknown material {self.material!r}; choose one of: {', '.join(MATERIALS)}",
                field="material",
            )
        for name, lo, hi in (
            ("size", 8, 4096),
            ("patch", 2, 4096),
            ("output_size", 1, 65536),
            ("render_size", 16, 16384),
            ("frames", 1, 100000),
            ("rd_crop", 1, 65536),
            ("seed", 0, 2**32 - 1),
        ):
            v = getattr(self, name)
            if not isinstance(v, int) or isinstance(v, bool) or not lo <= v <= hi:
                raise BtfquiltError(f"expected an integer from {lo} to {hi}, got {v!r}", field=name)


class _Stages:
    """Runs named stages, prints progress per stage, records what each took and produced."""

    def __init__(self) -> None:
        self.rows: list[dict[str, Any]] = []

    def __call__(self, name: str, fn: Callable[[], Any], produced: Callable[[Any], str]) -> Any:
        print(f"[{len(self.rows) + 1}] {name} ...", file=sys.stderr, flush=True)
        t = time.perf_counter()
        result = fn()
        self.rows.append(
            {
                "stage": name,
                "seconds": round(time.perf_counter() - t, 2),
                "produced": produced(result),
            }
        )
        return result


def _save(img: np.ndarray | Image.Image, path: Path, force: bool) -> Path:
    with atomic_file(path, force) as tmp:
        (img if isinstance(img, Image.Image) else Image.fromarray(img)).save(tmp, format="PNG")
    return path


def _qmap_picture(qm: Any) -> np.ndarray:
    """The Quilting Map as false colour (red: sample column, green: sample row) with its seams."""
    hs, ws = qm.sample_shape
    idx = qm.indices.astype(np.float32)
    img = np.stack([idx[..., 1] / max(ws - 1, 1), idx[..., 0] / max(hs - 1, 1),
                    np.full(qm.size, 0.35)], axis=-1)  # fmt: skip
    out = (img * 255).astype(np.uint8)
    out[qm.seam_mask()] = (255, 255, 255)
    return out


def run_demo(out: str | os.PathLike[str], opts: DemoOptions, force: bool = False) -> dict[str, Any]:
    """Run the demo into folder ``out``; returns the stage table, metrics and outputs."""
    from .compress import load_bundle, preset
    from .compress.evaluate import plot_rate_distortion, rate_distortion, side_by_side
    from .compress.run import compress_to_bundle
    from .directions import ubo2003
    from .io import crop
    from .preview import save_contact_sheet
    from .render.camera import Camera, PointLight
    from .render.material import REALTIME_COMPONENTS, RenderMaterial
    from .render.mesh import plane, torus_knot
    from .render.renderer import Renderer
    from .render.scene import default_camera, turntable_frames
    from .render.video import write_video
    from .sample import sample_material
    from .synth.material import btf_seam_ratio, preview, synthesize
    from .synth.quilt import random_tiling

    out = Path(out)
    if opts.output_size < opts.patch or opts.size < opts.patch:
        raise BtfquiltError(
            f"patch {opts.patch} must fit the sample ({opts.size}) and the output "
            f"({opts.output_size})",
            field="patch",
        )
    if os.path.lexists(out) and not out.is_dir():
        raise BtfquiltError("is not a folder; expected the demo's output folder", path=out)
    names = {
        "btf": "sample.btf.zarr", "sheet": "contact-sheet.png", "paper": "paper.btfc",
        "balanced": "balanced.btfc", "qmap": "quilting-map.qmap.npz",
        "synthesis": "synthesis.png", "qmap_png": "quilting-map.png",
        "fig3a": "fig3a-light-1.png", "fig3b": "fig3b-light-2.png",
        "fig3c": "fig3c-view-1.png", "fig3d": "fig3d-view-2.png",
        "fig4": "fig4-torus-knot.png", "seams": "fig4-seams.png", "turntable": "turntable.mp4",
        "rd": "rate-distortion.png", "side": "compression-side-by-side.png",
        "report": "report.html", "metrics": "metrics.json",
    }  # fmt: skip
    paths = {k: out / v for k, v in names.items()}
    written = {k: p for k, p in paths.items() if not (k == "btf" and opts.btf)}
    check_outputs([opts.btf], {names[k]: p for k, p in written.items()})
    if opts.btf:
        open_btf(opts.btf)  # a missing or broken store fails before the folder is made
    kinds = {"btf": STORE, "paper": BUNDLE, "balanced": BUNDLE}
    out.mkdir(parents=True, exist_ok=True)
    for k, p in written.items():
        check_output(p, force, kinds.get(k, FILE))
    stage = _Stages()
    metrics: dict[str, Any] = {}

    # 1. The sample.
    btf: BTF
    if opts.btf:
        src = opts.btf
        btf = stage(f"open {src}", lambda: open_btf(src).load(), lambda b: src)
        if btf.size[0] < opts.patch or btf.size[1] < opts.patch:
            raise BtfquiltError(f"the BTF is smaller than the patch {opts.patch}", path=opts.btf)
    else:
        btf = stage(
            f"sample {opts.material} {opts.size}x{opts.size} at the 81 x 81 UBO2003 directions",
            lambda: sample_material(
                opts.material, opts.size, ubo2003(), out=paths["btf"], force=force
            ).load(),
            lambda b: names["btf"],
        )
    stage("contact sheet", lambda: save_contact_sheet(btf, paths["sheet"], force=force),
          lambda p: names["sheet"])  # fmt: skip

    # 2. Compression: the paper's method and ours.
    for name in ("paper", "balanced"):

        def run(name: str = name) -> dict[str, Any]:
            return compress_to_bundle(btf, preset(name), paths[name], force=force)

        def made(r: dict[str, Any], name: str = name) -> str:
            return f"{names[name]}: {r['ratio']}:1, {r['psnr']} dB"

        report = stage(f"compress ({name} preset)", run, made)
        metrics[f"compression_{name}"] = {k: report.get(k) for k in _COMPRESSION_KEYS}
    model = load_bundle(paths["balanced"])

    # 3. Synthesis.
    size = (opts.output_size, opts.output_size)
    qm, syn = stage(
        f"synthesize {opts.output_size}x{opts.output_size}, {opts.patch}x{opts.patch} patches",
        lambda: synthesize(model, size, opts.patch, seed=opts.seed, progress=False),
        lambda r: names["qmap"],
    )
    qm.save(paths["qmap"], force)
    from .compress import bundle as bundle_io

    if hasattr(bundle_io, "attach_quilting_map"):
        bundle_io.attach_quilting_map(paths["balanced"], qm, force=True)
    baseline = random_tiling(model.size, size, opts.patch, qm.meta["overlap"], opts.seed)
    ratios = stage(
        "seam ratio (synthesized and random tiling)",
        lambda: (btf_seam_ratio(model, qm, step=2), btf_seam_ratio(model, baseline, step=2)),
        lambda r: f"{r[0]:.3f} vs random {r[1]:.3f}",
    )
    metrics["synthesis"] = {
        "seconds": syn.get("seconds", syn.get("seconds_total")), "seam_ratio": round(ratios[0], 3),
        "seam_ratio_random": round(ratios[1], 3), "output": list(size), "patch": opts.patch,
        "overlap": qm.meta["overlap"], "p": qm.meta.get("p"),
    }  # fmt: skip
    stage("synthesis pictures", lambda: (_save(preview(model, qm), paths["synthesis"], force),
                                         _save(_qmap_picture(qm), paths["qmap_png"], force)),
          lambda r: f"{names['synthesis']}, {names['qmap_png']}")  # fmt: skip

    # 4. Rendering: the paper's figures 3 (a)-(d) and 4, and a turntable.
    mat = RenderMaterial.build(model, qm, components=REALTIME_COMPONENTS)
    n = opts.render_size
    flat, knot = plane(), torus_knot()
    view1 = Camera.orbit(0.0, 55.0, 3.6)
    view2 = Camera.orbit(35.0, 28.0, 3.4)
    light1 = PointLight((-1.2, 1.6, 1.0), 4.0)
    light2 = PointLight((1.6, 0.5, -0.4), 4.0)
    knot_cam = default_camera(knot)
    knot_lights = [PointLight((2.5, 3.0, 3.5), 30.0), PointLight((-3.0, -1.0, 2.0), 8.0)]

    def renders() -> dict[str, Any]:
        with Renderer(mat, (n, n)) as r:
            probe = r.render(flat, view1, [light1], output="linear")[..., :3]
            lum = probe.sum(-1)[probe.sum(-1) > 0]
            exposure = float(0.9 / max(np.percentile(lum, 99) / 3, 1e-6)) if lum.size else 1.0
            kw = {"exposure": exposure, "tonemap": "aces"}
            shots = {
                "fig3a": (flat, view1, [light1], {}), "fig3b": (flat, view1, [light2], {}),
                "fig3c": (flat, view1, [light1, light2], {}),
                "fig3d": (flat, view2, [light1, light2], {}),
                "fig4": (knot, knot_cam, knot_lights, {}),
                "seams": (knot, knot_cam, knot_lights, {"overlay": "seams"}),
            }  # fmt: skip
            t = time.perf_counter()
            for key, (mesh, cam, lights, extra) in shots.items():
                _save(r.render(mesh, cam, lights, **kw, **extra), paths[key], force)
            per_frame = (time.perf_counter() - t) / len(shots)
        m = n - n % 2 if n <= 384 else 384
        with Renderer(mat, (m, m)) as r:
            frames = turntable_frames(r, knot, knot_cam, knot_lights, opts.frames, "light", **kw)
            write_video(frames, paths["turntable"], 24, force, total=opts.frames)
        return {"exposure": round(exposure, 3), "seconds_per_still": round(per_frame, 3),
                "gpu_bytes": mat.info["gpu_bytes_total"],
                "dense_sample_bytes_float16": mat.info["dense_bytes_float16"],
                "components": mat.info["components"]}  # fmt: skip

    metrics["rendering"] = stage(
        f"render figures 3 (a)-(d), 4 at {n}x{n} and a {opts.frames}-frame turntable",
        renders,
        lambda r: "fig3a-d, fig4, turntable.mp4",
    )

    # 5. Rate-distortion, on at most a crop of rd_crop texels so that the sweep stays short.
    def rd() -> list[dict[str, Any]]:
        c = min(opts.rd_crop, *btf.size)
        small = crop(btf, f"0:{c},0:{c}")
        points, models = rate_distortion(
            small, orders=(2, 3, 4), budgets=(130.0, 300.0), ratios=(60.0, 130.0, 300.0),
            view_components=(2, 4, 8, 16), presets=("paper", "balanced"), progress=False,
        )  # fmt: skip
        plot_rate_distortion(points, paths["rd"], title=f"{btf.name}, {c}x{c} texels",
                             force=force)  # fmt: skip
        side_by_side(small, models, paths["side"], force=force)
        return points

    points = stage("rate-distortion sweep", rd, lambda p: f"{names['rd']}: {len(p)} points")
    metrics["rate_distortion"] = points
    result = {
        "stages": stage.rows,
        "metrics": metrics,
        "options": asdict(opts),
        "report": str(paths["report"]),
    }
    with atomic_file(paths["metrics"], force) as tmp:
        tmp.write_text(json.dumps(result, indent=1, default=str))
    with atomic_file(paths["report"], force) as tmp:
        tmp.write_text(_report(btf, result, names), encoding="utf-8")
    return result


def _table(rows: list[dict[str, Any]]) -> str:
    if not rows:
        return ""
    keys = list(rows[0])
    head = "".join(f"<th>{html.escape(k)}</th>" for k in keys)
    body = "".join(
        "<tr>" + "".join(f"<td>{html.escape(str(r.get(k, '')))}</td>" for k in keys) + "</tr>"
        for r in rows
    )
    return f"<table><tr>{head}</tr>{body}</table>"


def _report(btf: BTF, result: dict[str, Any], names: dict[str, str]) -> str:
    m = result["metrics"]
    comp = [
        {"preset": k.split("_", 1)[1], **v} for k, v in m.items() if k.startswith("compression_")
    ]
    syn = m["synthesis"]

    def fig(key: str, caption: str) -> str:
        return (f'<figure><img src="{names[key]}" alt="{html.escape(caption)}">'
                f"<figcaption>{html.escape(caption)}</figcaption></figure>")  # fmt: skip

    return f"""<!doctype html>
<html lang="en"><head><meta charset="utf-8"><title>btfquilt demo: {html.escape(btf.name)}</title>
<style>
body {{ font: 15px/1.45 system-ui, sans-serif; margin: 2em auto; max-width: 1100px; color: #222; }}
figure {{ display: inline-block; margin: 0 1em 1em 0; vertical-align: top; }}
img, video {{ max-width: 100%; image-rendering: auto; border: 1px solid #ccc; }}
figcaption {{ font-size: 13px; color: #555; }}
table {{ border-collapse: collapse; margin: 0.5em 0 1.5em; font-size: 13px; }}
td, th {{ border: 1px solid #ccc; padding: 2px 8px; text-align: right; }}
.row figure {{ width: 48%; }}
</style></head><body>
<h1>btfquilt demo: {html.escape(btf.name)}</h1>
<p>{btf.size[0]}x{btf.size[1]} texels, {len(btf.views)} views x {len(btf.lights)} lights
({html.escape(btf.views.name)}). Compressed with the paper's method (light SH per texel and view)
and with ours (<code>balanced</code>), quilted to {syn["output"][0]}x{syn["output"][1]} with
{syn["patch"]}x{syn["patch"]} patches on the compressed coefficients, rendered by the GLSL
shaders through the Quilting Map.</p>
<h2>Stages</h2>{_table(result["stages"])}
<h2>The sample</h2>{fig("sheet", "contact sheet: rows are views, columns lights")}
<h2>Compression</h2>{_table(comp)}
<p>Ratios against the dense size at 8 bits per sample and channel; PSNR on clipped sRGB over
all samples; held-out: fitted without a subset of the lights, evaluated on them, next to raw
interpolation of the fitted lights.</p>
{fig("rd", "rate-distortion of the sample")}{fig("side", "reference against reconstructions")}
<h2>Synthesis</h2>
<p>Seam ratio {syn["seam_ratio"]} (random tiling {syn["seam_ratio_random"]}); 1.0 means seams
as smooth as the material itself. Overlap {syn["overlap"]}, p = {syn["p"]}.</p>
{fig("synthesis", "synthesized, its seams, and random tiling of the same sample")}
{fig("qmap_png", "the Quilting Map (red: sample column, green: sample row; white: seams)")}
<h2>Rendering (the paper's figures)</h2>
<div class="row">{fig("fig3a", "(a) light position 1")}{fig("fig3b", "(b) light position 2")}</div>
<div class="row">{fig("fig3c", "(c) viewpoint 1")}{fig("fig3d", "(d) viewpoint 2")}</div>
<div class="row">{fig("fig4", "figure 4: a complex object (torus knot)")}
{fig("seams", "the same with the seam map")}</div>
<figure><video src="{names["turntable"]}" controls loop muted autoplay></video>
<figcaption>turntable: the light orbits the object</figcaption></figure>
<h2>Metrics</h2><pre>{html.escape(json.dumps(m["rendering"], indent=1))}</pre>
</body></html>
"""
