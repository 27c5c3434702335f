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

from ._atomic import BUNDLE, FILE, STORE, atomic_file, check_output, check_outputs
from ._png import save_png
from .btf import BTF, open_btf
from .errors import BtfquiltError, did_you_mean

__all__ = ["DemoOptions", "run_demo"]

_COMPRESSION_KEYS = (
    "ratio",
    "psnr",
    "psnr_heldout",
    "psnr_heldout_raw_interpolation",
    "rmse_linear",
    "payload_bytes",
    "output_bytes",
    "input_bytes_dense_8bit",
    "seconds_compress",
    "seconds_evaluate",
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
    rd_crop: int = 64  # the rate-distortion sweep's crop: the whole default sample
    seed: int = 0

    def __post_init__(self) -> None:
        """Every option checked before anything runs (nothing is written for a bad one)."""
        from .sample.materials import MATERIALS

        if self.btf is None and self.material not in MATERIALS:
            raise BtfquiltError(
                f"unknown material {self.material!r}; choose one of: {', '.join(MATERIALS)}"
                + did_you_mean(self.material, MATERIALS),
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
    """Runs named stages, prints progress per stage, records what each took and produced, and
    the seconds the stage itself reports of its parts (``parts``: its own figures, which the
    report sets beside the wall time)."""

    def __init__(self) -> None:
        self.rows: list[dict[str, Any]] = []

    def __call__(
        self,
        name: str,
        fn: Callable[[], Any],
        produced: Callable[[Any], str],
        parts: Callable[[Any], dict[str, float]] | None = None,
    ) -> Any:
        print(f"[{len(self.rows) + 1}] {name} ...", file=sys.stderr, flush=True)
        t = time.perf_counter()
        result = fn()
        self.rows.append(
            {
                "stage": name,
                "seconds": round(time.perf_counter() - t, 2),
                "produced": produced(result),
                "parts": {k: round(v, 2) for k, v in (parts(result) if parts else {}).items()},
            }
        )
        return result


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
    from .compress.bundle import attach_quilting_map
    from .compress.evaluate import plot_rate_distortion, rate_distortion, side_by_side
    from .compress.run import compress_to_bundle
    from .directions import ubo2003
    from .io import crop
    from .preview import save_contact_sheet
    from .render.camera import Camera, PointLight
    from .render.environment import EnvironmentTable, builtin_environment
    from .render.exposure import auto_exposure, exposed
    from .render.material import REALTIME_COMPONENTS, RenderMaterial
    from .render.mesh import plane, torus_knot
    from .render.renderer import Renderer
    from .render.scene import default_camera, turntable_frames
    from .render.video import write_video
    from .sample import sample_material
    from .synth.btf_synthesis import btf_seam_ratio_against_random, preview, synthesize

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
        "fig4": "fig4-torus-knot.png", "fig4env": "fig4-torus-knot-studio.png",
        "seams": "fig4-seams.png", "turntable": "turntable.mp4",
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
            return f"{names[name]}: {r['ratio']:.2f}:1, {r['psnr']:.2f} dB"

        def own(r: dict[str, Any]) -> dict[str, float]:
            return {"compress": r["seconds_compress"], "measure": r["seconds_evaluate"]}

        report = stage(f"compress ({name} preset)", run, made, own)
        metrics[f"compression_{name}"] = {k: report.get(k) for k in _COMPRESSION_KEYS}
    model = load_bundle(paths["balanced"])

    # 3. Synthesis.
    size = (opts.output_size, opts.output_size)
    qm, syn = stage(
        f"synthesize {opts.output_size}x{opts.output_size}, {opts.patch}x{opts.patch} patches",
        lambda: synthesize(model, size, opts.patch, seed=opts.seed, progress=False),
        lambda r: names["qmap"],
        lambda r: {k.removeprefix("seconds_"): v for k, v in r[1].items()
                   if k.startswith("seconds_") and isinstance(v, (int, float))},
    )  # fmt: skip
    qm.save(paths["qmap"], force)
    attach_quilting_map(paths["balanced"], qm, force=True, model=model)
    ratios = stage(
        "seam ratio (synthesized and random tiling)",
        lambda: btf_seam_ratio_against_random(model, qm),
        lambda r: f"{r[0]:.3f} vs random {r[1]:.3f}",
    )
    metrics["synthesis"] = {
        "seconds": syn.get("seconds", syn.get("seconds_total")), "seam_ratio": round(ratios[0], 3),
        "seam_ratio_random": round(ratios[1], 3), "output": list(size), "patch": opts.patch,
        "overlap": qm.meta["overlap"], "p": qm.meta.get("p"),
    }  # fmt: skip
    stage("synthesis pictures", lambda: (save_png(preview(model, qm), paths["synthesis"], force),
                                         save_png(_qmap_picture(qm), paths["qmap_png"], force)),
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
            exposure = auto_exposure(r, flat, view1, [light1])  # one for every figure
            kw: dict[str, Any] = {"exposure": exposure, "tonemap": "aces"}
            shots = {
                "fig3a": (flat, view1, [light1], {}), "fig3b": (flat, view1, [light2], {}),
                "fig3c": (flat, view1, [light1, light2], {}),
                "fig3d": (flat, view2, [light1, light2], {}),
                "fig4": (knot, knot_cam, knot_lights, {}),
                "seams": (knot, knot_cam, knot_lights, {"overlay": "seams"}),
            }  # fmt: skip
            t = time.perf_counter()
            for key, (mesh, cam, lights, extra) in shots.items():
                save_png(r.render(mesh, cam, lights, **kw, **extra), paths[key], force)
            # Figure 4 again, lit by the studio environment alone (exposed for it).
            r.set_environment(EnvironmentTable.build(builtin_environment("studio"), mat))
            env_exposure = auto_exposure(r, knot, knot_cam, [])
            save_png(r.render(knot, knot_cam, [], exposure=env_exposure), paths["fig4env"], force)
            r.set_environment(None)
            stills = time.perf_counter() - t
        m = n - n % 2 if n <= 384 else 384
        t = time.perf_counter()
        with Renderer(mat, (m, m)) as r:
            frames = turntable_frames(r, knot, knot_cam, knot_lights, opts.frames, "light", **kw)
            write_video(frames, paths["turntable"], 24, force, total=opts.frames)
        return {"exposure": round(exposure, 3),
                "seconds_per_still": round(stills / (len(shots) + 1), 3),
                "seconds_stills": round(stills, 3), "env_exposure": round(env_exposure, 3),
                "seconds_turntable": round(time.perf_counter() - t, 3),
                "gpu_bytes": mat.info["gpu_bytes_total"],
                "dense_sample_bytes_float16": mat.info["dense_bytes_float16"],
                "components": mat.info["components"]}  # fmt: skip

    metrics["rendering"] = stage(
        f"render figures 3 (a)-(d), 4 at {n}x{n} and a {opts.frames}-frame turntable",
        renders,
        lambda r: "fig3a-d, fig4, turntable.mp4",
        lambda r: {"stills": r["seconds_stills"], "turntable": r["seconds_turntable"]},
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
        side_by_side(small, models, paths["side"], display=exposed, force=force)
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


#: A column of a report table: (key in the record, the label a reader sees, how a value reads).
_Column = tuple[str, str, Callable[[Any], str]]


def _fixed(digits: int) -> Callable[[Any], str]:
    return lambda v: f"{v:.{digits}f}"


def _mib(v: Any) -> str:
    return f"{v / 2**20:.2f}"


_COMPRESSION_COLUMNS: list[_Column] = [
    ("preset", "preset", str),
    ("ratio", "compression ratio (dense 8-bit : payload)*", lambda v: f"{v:.2f}:1"),
    ("psnr", "PSNR, all samples (dB)", _fixed(2)),
    ("psnr_heldout", "PSNR, held-out lights (dB)", _fixed(2)),
    ("psnr_heldout_raw_interpolation", "PSNR, held-out lights by raw interpolation (dB)",
     _fixed(2)),
    ("rmse_linear", "RMSE (linear radiance)", _fixed(4)),
    ("payload_bytes", "payload (MiB)", _mib),
    ("output_bytes", "bundle on disk (MiB)", _mib),
    ("input_bytes_dense_8bit", "dense at 8 bits (MiB)", _mib),
    ("seconds_compress", "compressing (s)", _fixed(2)),
    ("seconds_evaluate", "measuring (s)", _fixed(2)),
]  # fmt: skip

_SYNTHESIS_COLUMNS: list[_Column] = [
    ("output", "output (texels)", lambda v: f"{v[0]} x {v[1]}"),
    ("patch", "patch (texels)", str),
    ("overlap", "overlap (texels)", str),
    ("p", "tolerance p of the patch choice", str),
    ("seam_ratio", "seam ratio, synthesized", _fixed(3)),
    ("seam_ratio_random", "seam ratio, random tiling", _fixed(3)),
    ("seconds", "synthesizing (s)", _fixed(2)),
]

_RENDERING_COLUMNS: list[_Column] = [
    ("exposure", "exposure (set from the frame, for every point-lit figure)", _fixed(3)),
    ("env_exposure", "exposure under the studio environment", _fixed(3)),
    ("seconds_per_still", "seconds per still", _fixed(3)),
    ("seconds_turntable", "turntable (s)", _fixed(2)),
    ("components", "texel components decoded", lambda v: f"{v[0]} of {v[1]}"),
    ("gpu_bytes", "material in GPU memory (MiB)", _mib),
    ("dense_sample_bytes_float16", "the dense sample at float16, for comparison (MiB)", _mib),
]


def _cell(value: Any, show: Callable[[Any], str]) -> str:
    if value is None:
        return "–"
    try:
        return html.escape(show(value))
    except (TypeError, ValueError, IndexError):
        return html.escape(str(value))


def _table(rows: list[dict[str, Any]], columns: list[_Column]) -> str:
    """Rows as a table, a column per entry of ``columns`` that some row has."""
    cols = [c for c in columns if any(c[0] in r for r in rows)]
    head = "".join(
        f"<th{' class=text' if k == cols[0][0] else ''}>{html.escape(label)}</th>"
        for k, label, _ in cols
    )
    body = "".join(
        "<tr>"
        + "".join(
            f"<td{' class=text' if k == cols[0][0] else ''}>{_cell(r.get(k), show)}</td>"
            for k, _, show in cols
        )
        + "</tr>"
        for r in rows
    )
    return f"<table><tr>{head}</tr>{body}</table>"


def _fields(record: dict[str, Any], columns: list[_Column]) -> str:
    """One record as a two-column table: label, value."""
    rows = "".join(
        f"<tr><th>{html.escape(label)}</th><td>{_cell(record.get(k), show)}</td></tr>"
        for k, label, show in columns
        if k in record
    )
    return f'<table class="fields">{rows}</table>'


def _stages(rows: list[dict[str, Any]]) -> str:
    """The stage table: wall time, and beside it the parts the stage reports itself, the rest
    named as such, so that the two sets of figures can be read against each other."""

    def parts(r: dict[str, Any]) -> str:
        own = r.get("parts") or {}
        if not own:
            return ""
        rest = r["seconds"] - sum(own.values())
        shown = [f"{k.replace('_', ' ')} {v:.2f}" for k, v in own.items()]
        return ", ".join([*shown, f"the rest {max(rest, 0.0):.2f}"])

    body = "".join(
        f"<tr><td class='text'>{html.escape(r['stage'])}</td><td>{r['seconds']:.2f}</td>"
        f"<td class='text'>{html.escape(parts(r))}</td>"
        f"<td class='text'>{html.escape(str(r['produced']))}</td></tr>"
        for r in rows
    )
    total = sum(r["seconds"] for r in rows)
    return (
        "<table><tr><th class='text'>stage</th><th>wall time (s)</th>"
        "<th class='text'>of which, as the stage reports it (s)</th>"
        "<th class='text'>output</th></tr>"
        f"{body}<tr><th class='text'>total</th><th>{total:.2f}</th><th></th><th></th></tr></table>"
    )


def _report(btf: BTF, result: dict[str, Any], names: dict[str, str]) -> str:
    from .compress.config import RATIO_DEFINITION

    m = result["metrics"]
    comp = [
        {"preset": k.split("_", 1)[1], **v} for k, v in m.items() if k.startswith("compression_")
    ]
    syn = m["synthesis"]

    def fig(key: str, caption: str, cls: str = "") -> str:
        return (f'<figure class="{cls}"><img src="{names[key]}" alt="{html.escape(caption)}">'
                f"<figcaption>{html.escape(caption)}</figcaption></figure>")  # fmt: skip

    side_caption = (
        "reference samples (left) against their reconstructions by each preset; each row at one "
        "exposure set from its images as a render's is (ACES, sRGB), each texel enlarged"
    )

    return f"""<!doctype html>
<html lang="en"><head><meta charset="utf-8"><title>btfquilt demo: {html.escape(btf.name)}</title>
<style>
body {{ font: 15px/1.45 system-ui, sans-serif; margin: 2em auto; max-width: 1100px; color: #222; }}
figure {{ display: inline-block; margin: 0 1em 1em 0; vertical-align: top; }}
figure.wide {{ display: block; margin: 0 0 1.5em; }}
img, video {{ max-width: 100%; image-rendering: auto; border: 1px solid #ccc; }}
figure.wide img {{ image-rendering: pixelated; }}
figcaption {{ font-size: 13px; color: #555; }}
table {{ border-collapse: collapse; margin: 0.5em 0 1.5em; font-size: 13px; }}
td, th {{ border: 1px solid #ccc; padding: 2px 8px; text-align: right; }}
th {{ background: #f4f4f4; }}
.fields th, td.text, th.text {{ text-align: left; }}
.note {{ font-size: 13px; color: #555; }}
.row figure {{ width: 48%; }}
</style></head><body>
<h1>btfquilt demo: {html.escape(btf.name)}</h1>
<p>{btf.size[0]}x{btf.size[1]} texels, {len(btf.views)} views x {len(btf.lights)} lights
({html.escape(btf.views.name)}). Compressed with the paper's method (light SH per texel and view)
and with ours (<code>balanced</code>), quilted to {syn["output"][0]}x{syn["output"][1]} with
{syn["patch"]}x{syn["patch"]} patches on the compressed coefficients, rendered by the GLSL
shaders through the Quilting Map.</p>
<h2>Stages</h2>{_stages(result["stages"])}
<h2>The sample</h2>{fig("sheet", "contact sheet: rows are views, columns lights")}
<h2>Compression</h2>{_table(comp, _COMPRESSION_COLUMNS)}
<p class="note">* {html.escape(RATIO_DEFINITION)}. PSNR on clipped sRGB over all samples;
held-out: fitted without a subset of the lights, evaluated on them, next to raw interpolation
of the fitted lights. MiB = 2<sup>20</sup> bytes.</p>
{fig("side", side_caption, "wide")}
{fig("rd", "rate-distortion of the sample: PSNR against compression ratio", "wide")}
<h2>Synthesis</h2>{_fields(syn, _SYNTHESIS_COLUMNS)}
<p class="note">Seam ratio: how visible the seams are against the material's own texel-to-texel
differences, synthesized / random tiling of the same patches; 1.0 means seams as smooth as
the material itself.</p>
{fig("synthesis", "synthesized, its seams, and random tiling of the same sample")}
{fig("qmap_png", "the Quilting Map (red: sample column, green: sample row; white: seams)")}
<h2>Rendering (the paper's figures)</h2>{_fields(m["rendering"], _RENDERING_COLUMNS)}
<div class="row">{fig("fig3a", "(a) light position 1")}{fig("fig3b", "(b) light position 2")}</div>
<div class="row">{fig("fig3c", "(c) viewpoint 1")}{fig("fig3d", "(d) viewpoint 2")}</div>
<div class="row">{fig("fig4", "figure 4: a complex object (torus knot), two point lights")}
{fig("fig4env", "the same lit by the studio environment (through the light coefficients)")}</div>
<div class="row">{fig("seams", "figure 4 with the seam map")}</div>
<figure><video src="{names["turntable"]}" controls loop muted autoplay></video>
<figcaption>turntable: the light orbits the object</figcaption></figure>
</body></html>
"""
