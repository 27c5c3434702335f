"""Benchmark of the browser viewer (issue: interactive browser viewer).

Targets on the 2-core build machine (no GPU: Chromium's WebGL2 on ANGLE over Mesa llvmpipe):
- page load to first frame for the demo material (64x64 beetle, ``balanced``, a 256x256
  Quilting Map): at most 2 s;
- frames per second at 1280x720, reported (median of repeated frames, each synchronized by a
  1-pixel ``readPixels`` inside the timed region), beside the headless desktop renderer's time
  for the same frame;
- ``btfquilt view``'s time from start to its printed URL, the dense sample given: at most 2 s
  (median of 3 fresh processes);
- ``export --single-file``'s page against the bundle's bytes on disk: at most 1.5 times;
- environment lighting: the frame time at 512x512 lit by the studio and one point light against
  one point light alone (the torus knot filling the frame), at most 1.5 times, and the time the
  page takes to build an environment's table (``environment.js``).

The material is sampled, compressed and synthesized once, in a temporary folder; the viewer's
own server serves it; Chromium is Debian's (``--chromium``). Prints a table, then one JSON line.

    python benchmarks/bench_viewer.py [--frames 20] [--loads 3] [--gl angle|swiftshader]
                                      [--share-only]
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import statistics
import subprocess
import sys
import tempfile
import time
import urllib.request
from pathlib import Path
from typing import Any

from btfquilt.btf import store_bytes
from btfquilt.compress import compress, preset, save_bundle
from btfquilt.directions import ubo2003
from btfquilt.render.camera import Camera, PointLight
from btfquilt.render.material import REALTIME_COMPONENTS, RenderMaterial
from btfquilt.render.mesh import builtin
from btfquilt.render.renderer import Renderer
from btfquilt.sample import sample_material
from btfquilt.synth.btf_synthesis import synthesize
from btfquilt.viewer.export import export_single_file
from btfquilt.viewer.server import ViewerServer
from btfquilt.viewer.site import load_inputs, write_package_of

SIZE = (1280, 720)
ENV_SIZE = (512, 512)
FLAGS = ["--no-sandbox", "--disable-quic", "--no-first-run", "--disable-background-networking",
         "--disable-component-update", "--disable-sync"]  # fmt: skip
GL = {
    "angle": ["--use-gl=angle", "--use-angle=gl-egl", "--ignore-gpu-blocklist"],
    "swiftshader": ["--disable-gpu", "--enable-unsafe-swiftshader"],
}
LIGHT = PointLight((0.5, 1.5, 0.8), 3.0)
SCENES = {
    "plane, default view": ("plane", Camera.orbit(20, 50, 2.6), 2.0),
    "plane filling the frame": ("plane", Camera((0.0, 0.75, 0.01), (0.0, 0.0, 0.0)), 2.0),
    "torus knot": ("torus-knot", Camera.orbit(30, 25, 4.0), 1.0),
}


def demo_material(tmp: Path, size: int) -> tuple[Path, Path]:
    bundle, qmap = tmp / "beetle.btfc", tmp / "beetle.qmap.npz"
    if bundle.exists() and qmap.exists():  # kept from an earlier run (--keep)
        return bundle, qmap
    btf = sample_material("beetle", size, ubo2003(), out=tmp / "beetle.btf.zarr", progress=False)
    model = compress(btf, preset("balanced"), progress=False)
    bundle = save_bundle(model, tmp / "beetle.btfc")
    qm, _ = synthesize(model, (256, 256), 32, 6, seed=0, progress=False)
    return bundle, qm.save(tmp / "beetle.qmap.npz")


def view_times(bundle: Path, qmap: Path, dense: Path, runs: int = 3) -> list[tuple[float, float]]:
    """Seconds from starting ``btfquilt view`` (a fresh process) to its URL line, and to the
    page's first file (answered once the package is written), each run."""
    cmd = [sys.executable, "-m", "btfquilt", "view", str(bundle), "--qmap", str(qmap),
           "--dense", str(dense), "--no-browser"]  # fmt: skip
    env = {**os.environ, "DISPLAY": "", "WAYLAND_DISPLAY": ""}
    times = []
    for _ in range(runs):
        t = time.perf_counter()
        proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, text=True, env=env)
        try:
            line = proc.stdout.readline() if proc.stdout else ""
            url = time.perf_counter() - t
            if "http://127.0.0.1:" not in line:
                raise RuntimeError(f"btfquilt view printed {line!r}")
            address = line[line.index("http://") :].split()[0]
            with urllib.request.urlopen(address + "package/material.json", timeout=60) as r:
                r.read()
            times.append((url, time.perf_counter() - t))
        finally:
            proc.send_signal(signal.SIGINT)
            proc.wait(timeout=60)
            if proc.stdout:
                proc.stdout.close()
    return times


def share(tmp: Path, bundle: Path, qmap: Path, dense: Path) -> dict[str, Any]:
    """``view``'s time to its URL and the single-file page's size, printed and returned."""
    runs = view_times(bundle, qmap, dense)
    times = [u for u, _ in runs]
    page = export_single_file(tmp / "beetle.html", bundle, qmap=qmap)
    out = {
        "view_time_to_url_s": round(statistics.median(times), 3),
        "view_time_to_url_runs_s": [round(t, 3) for t in times],
        "view_time_to_package_s": round(statistics.median(p for _, p in runs), 3),
        "single_file_bytes": page["bytes"],
        "bundle_bytes": store_bytes(bundle),
    }
    out["single_file_per_bundle_byte"] = round(out["single_file_bytes"] / out["bundle_bytes"], 3)
    print(
        f"btfquilt view, start to URL: {out['view_time_to_url_s']:.2f} s (median of "
        f"{len(times)} fresh processes: {', '.join(f'{t:.2f}' for t in times)}; target <= 2 s); "
        f"to the package written: {out['view_time_to_package_s']:.2f} s (the dense sample "
        "waits for the page's toggle)"
    )
    print(f"export --single-file: {out['single_file_bytes'] / 2**10:.1f} KiB for a bundle of "
          f"{out['bundle_bytes'] / 2**10:.1f} KiB: {out['single_file_per_bundle_byte']:.2f} "
          "times (target <= 1.5)")  # fmt: skip
    return out


def environment_frames(browser: Any, url: str, frames: int) -> dict[str, Any]:
    """Frame times at :data:`ENV_SIZE` with the studio and one point light and with the light
    alone (medians), and the page's table build (median of 3 fresh builds), printed."""
    page = browser.new_context(
        viewport={"width": ENV_SIZE[0], "height": ENV_SIZE[1]}, device_scale_factor=1
    ).new_page()
    page.goto(url)
    while not page.evaluate("window.btfquilt !== undefined"):
        time.sleep(0.01)
    page.evaluate("window.btfquilt.ready")
    cam = Camera.orbit(30, 25, 3.2)
    light = {"position": list(LIGHT.position), "intensity": LIGHT.intensity}
    base = {"mesh": "torus-knot", "panel": False, "filter": "full", "uvScale": 2.0,
            "camera": {"eye": list(cam.eye), "target": list(cam.target), "fov": cam.fov_y},
            "lights": [light]}  # fmt: skip
    ms = {}
    for env in ("none", "studio"):
        page.evaluate("s => window.btfquilt.setState(s)", {**base, "env": env})
        page.evaluate("n => window.btfquilt.timeFrames(n)", 3)  # warm-up
        ms[env] = statistics.median(
            page.evaluate("n => window.btfquilt.timeFrames(n)", max(frames, 5))
        )
    builds = [
        page.evaluate("n => window.btfquilt.environmentTable(n, true).ms", name)
        for name in ("studio", "sky", "white")
    ]
    page.context.close()
    out = {
        "env_size": list(ENV_SIZE),
        "env_frame_ms": round(ms["studio"], 2),
        "point_light_frame_ms": round(ms["none"], 2),
        "env_frame_ratio": round(ms["studio"] / ms["none"], 3),
        "env_table_build_ms": round(statistics.median(builds), 1),
    }
    print(
        f"environment at {ENV_SIZE[0]}x{ENV_SIZE[1]} (torus knot): studio + 1 light "
        f"{out['env_frame_ms']:.1f} ms, 1 light {out['point_light_frame_ms']:.1f} ms: "
        f"{out['env_frame_ratio']:.2f} times (target <= 1.5); the page builds a table in "
        f"{out['env_table_build_ms']:.0f} ms (median of 3 maps)"
    )
    return out


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--frames", type=int, default=20, help="timed frames per scene")
    p.add_argument("--loads", type=int, default=3, help="page loads timed")
    p.add_argument("--size", type=int, default=64, help="texels per side of the material")
    p.add_argument("--gl", choices=sorted(GL), default="angle")
    p.add_argument("--chromium", default="/usr/bin/chromium")
    p.add_argument("--keep", help="make the demo material in this folder once, reuse it later")
    p.add_argument("--share-only", action="store_true",
                   help="only view's time to its URL and the single-file page's size")  # fmt: skip
    a = p.parse_args()
    from playwright.sync_api import sync_playwright

    result: dict[str, Any] = {"benchmark": "viewer", "size": list(SIZE), "gl": a.gl}
    with tempfile.TemporaryDirectory(dir=".") as tmpdir:
        tmp = Path(tmpdir)
        t = time.perf_counter()
        keep = Path(a.keep) if a.keep else tmp
        keep.mkdir(parents=True, exist_ok=True)
        bundle, qmap = demo_material(keep, a.size)
        print(f"demo material ({a.size}x{a.size} beetle, balanced, 256x256 map): "
              f"{time.perf_counter() - t:.1f} s to make")  # fmt: skip
        result.update(share(tmp, bundle, qmap, keep / "beetle.btf.zarr"))
        if a.share_only:
            print(json.dumps(result))
            return
        t = time.perf_counter()
        inputs = load_inputs(bundle, qmap)
        (tmp / "package").mkdir()
        doc = write_package_of(tmp / "package", inputs)
        result["package_s"] = round(time.perf_counter() - t, 3)
        result["package_bytes"] = sum(f.stat().st_size for f in (tmp / "package").rglob("*.bin"))
        result["gpu_bytes"] = doc["info"]["gpu_bytes_total"]
        print(f"render package: {result['package_s']:.2f} s to build, "
              f"{result['package_bytes'] / 2**20:.1f} MiB of textures and meshes")  # fmt: skip
        with ViewerServer(tmp / "package").start() as server, sync_playwright() as pw:
            browser = pw.chromium.launch(
                executable_path=a.chromium, headless=True, args=FLAGS + GL[a.gl]
            )
            viewport = {"width": SIZE[0], "height": SIZE[1]}
            loads, walls, stages = [], [], []
            page = None
            for _ in range(a.loads):
                if page is not None:
                    page.context.close()
                page = browser.new_context(viewport=viewport, device_scale_factor=1).new_page()
                t = time.perf_counter()
                page.goto(server.url)
                while not page.evaluate("window.btfquilt !== undefined"):
                    time.sleep(0.01)
                page.evaluate("window.btfquilt.ready")
                walls.append(time.perf_counter() - t)
                stats = page.evaluate("window.btfquilt.stats")
                loads.append(stats["firstFrameMs"] / 1000)
                stages.append(stats)
            assert page is not None
            gpu = page.evaluate("window.btfquilt.gpuInfo()")
            result["renderer"] = gpu["renderer"]
            result["load_to_first_frame_s"] = round(statistics.median(loads), 3)
            result["load_to_ready_wall_s"] = round(statistics.median(walls), 3)
            print(f"WebGL: {gpu['version']} on {gpu['renderer']}")
            keys = ("materialJsonMs", "shadersMs", "texturesMs", "programMs", "uploadMs",
                    "firstFrameMs")  # fmt: skip
            result["load_stages_ms"] = {
                k: round(statistics.median(st[k] for st in stages), 1) for k in keys
            }
            print("  stages, ms from navigation start: " + ", ".join(
                f"{k[:-2]} {v:.0f}" for k, v in result["load_stages_ms"].items()))  # fmt: skip
            print(
                f"page load to first frame: {result['load_to_first_frame_s']:.2f} s (median of "
                f"{a.loads}; navigation start to a finished frame; target <= 2 s)"
            )
            # The components the page decodes (site.py), so that both draw the same frame.
            mat = RenderMaterial.build(inputs.model, inputs.qmap, components=REALTIME_COMPONENTS)
            rows = []
            with Renderer(mat, SIZE) as desktop:
                for name, (mesh, cam, uv) in SCENES.items() if a.frames > 0 else ():
                    page.evaluate(
                        "s => window.btfquilt.setState(s)",
                        {"mesh": mesh, "panel": False, "uvScale": uv, "filter": "full",
                         "camera": {"eye": list(cam.eye), "target": list(cam.target),
                                    "fov": cam.fov_y},
                         "lights": [{"position": list(LIGHT.position),
                                     "intensity": LIGHT.intensity}]},
                    )  # fmt: skip
                    page.evaluate("n => window.btfquilt.timeFrames(n)", 3)  # warm-up
                    ms = statistics.median(
                        page.evaluate("n => window.btfquilt.timeFrames(n)", a.frames)
                    )
                    # What the page draws while the view moves (automatic resolution).
                    auto = page.evaluate("window.btfquilt.getState().autoScale")
                    moving = statistics.median(
                        page.evaluate("a => window.btfquilt.timeFrames(...a)", [a.frames, auto])
                    )
                    m = builtin(mesh)
                    times = []
                    for i in range(max(3, a.frames // 4) + 1):
                        t = time.perf_counter()
                        desktop.draw(m, cam, [LIGHT], uv_scale=uv, filter="full")
                        desktop.finish()
                        if i:  # the first draw uploads the mesh
                            times.append(time.perf_counter() - t)
                    desk = statistics.median(times) * 1000
                    rows.append({"scene": name, "browser_ms": round(ms, 2),
                                 "browser_fps": round(1000 / ms, 2),
                                 "desktop_ms": round(desk, 2), "moving_scale": auto,
                                 "moving_fps": round(1000 / moving, 2)})  # fmt: skip
            result.update(environment_frames(browser, server.url, a.frames))
            browser.close()
        result["frames"] = rows
        print(f"frames at {SIZE[0]}x{SIZE[1]}, filter full (median of {a.frames}):")
        for r in rows:
            print(
                f"  {r['scene']:24s} browser {r['browser_ms']:7.1f} ms = {r['browser_fps']:5.1f} "
                f"fps   desktop renderer {r['desktop_ms']:7.1f} ms   while moving "
                f"{r['moving_fps']:5.1f} fps at {r['moving_scale']:.0%} per side"
            )
    print(json.dumps(result))


if __name__ == "__main__":
    main()
