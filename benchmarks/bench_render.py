"""Benchmark of the real-time renderer (issue: rendering).

Targets: on this 2-core machine's software GL (llvmpipe) at least 10 frames per second at
512x512 for the default (demo) material on the torus knot, one point light, full filtering;
1920x1080 reported too, with the cost of each feature (filtering, number of lights, decode
form); on a GPU at least 120 frames per second at 1920x1080. Environment lighting (the built-in
studio, through the light coefficients) at most 1.5x the frame time of one point light at
512x512: each form's frame lit by the environment alone and by it with the point light. GPU
memory of the demo material and Quilting Map next to what the uncompressed BTF would need.

The demo material (beetle 64x64 at the UBO2003 directions, ``balanced``, decoded with the
renderer's default REALTIME_COMPONENTS texel components; with all of them; ``paper`` for the
per-view form; a 256x256 Quilting Map with 32x32 patches) is made once under ``--cache``.
Each figure is the median frame time over ``--frames`` frames, ``ctx.finish()`` inside the
timed region, after a warm-up frame. Also writes the filtering figure: a plane receding to the
horizon: nearest level 0, full filtering, and a 6x6 supersampled reference, side by side.

    python benchmarks/bench_render.py [--frames 15] [--cache out/bench] [--figure PATH]
"""

from __future__ import annotations

import argparse
import json
import statistics
import time
from pathlib import Path
from typing import Any

import numpy as np
from PIL import Image

from btfquilt.compress import compress, load_bundle, preset, save_bundle
from btfquilt.directions import ubo2003
from btfquilt.quilting_map import QuiltingMap
from btfquilt.render.camera import Camera, PointLight
from btfquilt.render.context import create_context, gl_info
from btfquilt.render.environment import EnvironmentTable, builtin_environment
from btfquilt.render.material import REALTIME_COMPONENTS, RenderMaterial
from btfquilt.render.mesh import plane, torus_knot
from btfquilt.render.renderer import Renderer
from btfquilt.render.scene import default_camera, default_lights
from btfquilt.sample import sample_material
from btfquilt.synth.btf_synthesis import synthesize


def demo_materials(cache: Path) -> dict[str, RenderMaterial]:
    cache.mkdir(parents=True, exist_ok=True)
    store = cache / "beetle-64.btf.zarr"
    if not store.exists():
        sample_material("beetle", 64, ubo2003(), out=store, progress=False)
    btf = None
    models = {}
    for name in ("balanced", "paper"):
        path = cache / f"beetle-64-{name}.btfc"
        if not path.exists():
            from btfquilt.btf import open_btf

            btf = btf or open_btf(store).load()
            save_bundle(compress(btf, preset(name), progress=False), path)
        models[name] = load_bundle(path)
    qpath = cache / "beetle-64-256.qmap.npz"
    if not qpath.exists():
        qm, _ = synthesize(models["balanced"], (256, 256), 32, progress=False)
        qm.save(qpath)
    qm = QuiltingMap.load(qpath)
    return {
        "balanced": RenderMaterial.build(models["balanced"], qm, components=REALTIME_COMPONENTS),
        "balanced-all": RenderMaterial.build(models["balanced"], qm),
        "paper": RenderMaterial.build(models["paper"], qm),
    }


def frame_ms(r: Renderer, mesh: Any, camera: Camera, lights: list[PointLight], n: int, **kw: Any):
    r.draw(mesh, camera, lights, **kw)
    r.finish()
    times = []
    for _ in range(n):
        t = time.perf_counter()
        r.draw(mesh, camera, lights, **kw)
        r.finish()
        times.append(time.perf_counter() - t)
    return 1000 * statistics.median(times)


def unit(key: str, value: float) -> str:
    """A figure of the table with its unit, named by the key's ending."""
    if key.endswith("_ms"):
        return f"{value} ms"
    if key.endswith("_s"):
        return f"{value} s"
    if key.endswith("_bytes"):
        return f"{value / 2**20:.1f} MiB"
    return f"{value}x" if key.endswith("_ratio") else str(value)


def filtering_figure(ctx: Any, mat: RenderMaterial, path: Path) -> dict[str, float]:
    """Nearest level 0, full filtering and a 6x6 supersampled reference, side by side; RMS
    error (8-bit levels) over the plane's pixels."""
    from PIL import ImageDraw

    from btfquilt.render.reference import display

    recede = Camera((0.0, 0.35, 1.2), (0.0, 0.0, -3.0), fov_y=55, far=200)
    big = plane(size=40.0)
    light = PointLight((0.0, 3.0, -2.0), 60.0)
    kw: dict[str, Any] = {"uv_scale": 24, "exposure": 2.0, "tonemap": "aces"}
    w, h, ss = 320, 200, 6
    with Renderer(mat, (w * ss, h * ss), ctx) as hi:
        lin = hi.render(big, recede, [light], filter="bilinear", output="linear", **kw)
    lin = lin.reshape(h, ss, w, ss, 4).mean(axis=(1, 3))
    covered = lin[..., 3] > 0.999
    ref = np.round(display(lin[..., :3], kw["exposure"], "aces") * 255).astype(np.uint8)
    panels, err = [], {}
    with Renderer(mat, (w, h), ctx) as lo:
        for f in ("nearest", "full"):
            img = lo.render(big, recede, [light], filter=f, **kw)
            panels.append(img)
            d = img.astype(float)[covered] - ref[covered]
            err[f] = float(np.sqrt(np.mean(d**2)))
    ref[~covered] = panels[0][~covered]  # the same background
    sheet = Image.fromarray(np.concatenate([*panels, ref], axis=1))
    draw = ImageDraw.Draw(sheet)
    for i, label in enumerate(
        ("level 0, nearest (aliased)", "full: output-space bilinear + mips", "6x6 supersampled")
    ):
        draw.text((i * w + 6, 6), label, fill=(235, 235, 235))
    sheet.save(path)
    return err


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=15)
    ap.add_argument("--cache", default="out/bench")
    ap.add_argument("--figure", default="docs/images/filtering.png")
    a = ap.parse_args()
    mats = demo_materials(Path(a.cache))
    ctx = create_context()
    info = gl_info(ctx)
    knot = torus_knot()
    cam = default_camera(knot)
    one = default_lights(knot)
    extra = [PointLight((-2.0, 1.0, 1.5), 4.0), PointLight((0.0, -2.0, 2.0), 3.0)]
    extra.append(PointLight((2.0, 2.0, -2.0), 3.0))
    res: dict[str, Any] = {"device": info["renderer"], "gl": info["version"]}
    print(f"device: {info['renderer']} ({info['version']})")
    studio = builtin_environment("studio")
    for form, mat in mats.items():
        for size in ((512, 512), (1920, 1080)) if form == "balanced" else ((512, 512),):
            with Renderer(mat, size, ctx) as r:
                full = frame_ms(r, knot, cam, one, a.frames, filter="full")
                key = f"{form}_{size[0]}x{size[1]}"
                res[key] = {"full_ms": round(full, 2), "fps": round(1000 / full, 1)}
                if form == "balanced":
                    for f in ("nearest", "bilinear"):
                        res[key][f"{f}_ms"] = round(
                            frame_ms(r, knot, cam, one, a.frames, filter=f), 2
                        )
                    for n in (2, 4):
                        ms = frame_ms(r, knot, cam, one + extra[: n - 1], a.frames, filter="full")
                        res[key][f"lights{n}_ms"] = round(ms, 2)
                if size == (512, 512):
                    t = time.perf_counter()
                    table = EnvironmentTable.build(studio, mat)
                    res[key]["env_table_s"] = round(time.perf_counter() - t, 2)
                    res[key]["env_table_bytes"] = table.info["bytes"]
                    r.set_environment(table)
                    env = frame_ms(r, knot, cam, [], a.frames, filter="full")
                    both = frame_ms(r, knot, cam, one, a.frames, filter="full")
                    r.set_environment(None)
                    res[key].update(
                        env_ms=round(env, 2),
                        env_light_ms=round(both, 2),
                        env_ratio=round(env / full, 2),
                    )
                row = res[key]
                print(
                    f"{form:12s} {size[0]}x{size[1]}: full filtering {row['full_ms']:.1f} ms = "
                    f"{row['fps']:.1f} fps"
                    + "".join(
                        f"; {k} {unit(k, v)}" for k, v in row.items() if k not in ("full_ms", "fps")
                    )
                )
        gb = mat.info
        res[f"{form}_gpu_bytes"] = gb["gpu_bytes_total"]
        print(
            f"{form:12s} GPU memory {gb['gpu_bytes_total'] / 2**20:.1f} MiB "
            f"({', '.join(f'{k} {v / 2**20:.2f}' for k, v in gb['gpu_bytes'].items())}); dense "
            f"sample as float16 {gb['dense_bytes_float16'] / 2**20:.0f} MiB, dense 256x256 "
            f"output {gb['dense_output_bytes_float16'] / 2**20:.0f} MiB"
        )
    res["dense_sample_bytes_float16"] = mats["balanced"].info["dense_bytes_float16"]
    res["dense_output_bytes_float16"] = mats["balanced"].info["dense_output_bytes_float16"]
    fig = Path(a.figure)
    fig.parent.mkdir(parents=True, exist_ok=True)
    err = filtering_figure(ctx, mats["balanced"], fig)
    print(
        f"filtering figure {fig}: RMS error against the 6x6 supersampled reference (8-bit "
        f"levels): level 0 nearest {err['nearest']:.1f}, full filtering {err['full']:.1f}"
    )
    res["filtering_rms"] = err
    target = res["balanced_512x512"]["fps"]
    print(f"target: >= 10 fps at 512x512 (balanced, full filtering); measured {target:.1f} fps")
    ratios = ", ".join(f"{f} {res[f'{f}_512x512']['env_ratio']}x" for f in mats)
    print(f"target: environment <= 1.5x one point light at 512x512; measured {ratios}")
    print(json.dumps({"benchmark": "render", **res}))


if __name__ == "__main__":
    main()
