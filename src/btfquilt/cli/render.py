"""The ``render`` command: a material bundle on a mesh, headless GL, a still and a turntable."""

from __future__ import annotations

import argparse
import time
from typing import Any

from ..errors import BtfquiltError
from ._args import NONNEGATIVE, add_any_sample, add_environment, bounded, size

#: The renderer's default texel components (``render.material.REALTIME_COMPONENTS``), stated
#: here so that building the parser loads no renderer; a test holds the two equal.
REALTIME_COMPONENTS = 15

_WORLD = (
    "World axes: y is up (right-handed; the default camera looks from +z, turned 30 degrees "
    "towards +x and 25 up). The built-in meshes are centred on the origin, about 2 units "
    "across: the plane lies in y = 0 facing +y (x and z from -1 to 1), the sphere has radius 1, "
    "the torus knot winds about the z axis. A light without an intensity delivers irradiance 1 "
    "at the mesh's centre, the BTF's measured scale, wherever it is placed."
)


_EXPOSURE = bounded(float, 0, 1e12, above=True)


def _exposure(text: str) -> float | None:
    """``auto`` (None: set from the frame) or a number in (0, 1e12]."""
    if text.strip().lower() == "auto":
        return None
    try:
        return float(_EXPOSURE(text))
    except argparse.ArgumentTypeError:
        raise argparse.ArgumentTypeError(
            f"expected auto or a number > 0 and <= 1e12, got {text!r}"
        ) from None


def check_environment(a: argparse.Namespace) -> None:
    """Environment options without --env are refused (they would do nothing)."""
    if a.env is None:
        for flag, given in (
            ("--env-rotation", a.env_rotation != 0.0),
            ("--env-intensity", a.env_intensity != 1.0),
            ("--background", a.background),
        ):
            if given:
                raise BtfquiltError("has no effect without an environment (--env)", field=flag)


def add_render(sub: Any) -> None:
    p = sub.add_parser(
        "render",
        help="render a material bundle on a mesh (headless GL)",
        description="Render a material bundle on a mesh (headless GL). " + _WORLD,
    )
    p.add_argument("bundle", help="a compressed material bundle, NAME.btfc")
    p.add_argument("-o", "--output", required=True, help="output PNG")
    p.add_argument("--qmap", help="a Quilting Map, NAME.qmap.npz (default: the bundle's own)")
    p.add_argument("--mesh", default="torus-knot", help="plane, sphere, torus-knot or a file")
    p.add_argument(
        "--light",
        action="append",
        help="point light X,Y,Z[:INTENSITY][:R,G,B], world coordinates, y is up (repeatable, "
        "up to 4); without INTENSITY it gives irradiance 1 at the mesh's centre (default: one "
        "light above, in front)",
    )
    p.add_argument(
        "--camera",
        help="orbit:AZ,EL,DIST (degrees: azimuth about +y from +z towards +x, elevation above "
        "y = 0) or eye=X,Y,Z;target=X,Y,Z;fov=DEG, world coordinates, y is up (default: the "
        "mesh framed from azimuth 30, elevation 25)",
    )
    p.add_argument("--size", type=size, default=(768, 1024), help="WxH (default 1024x768)")
    p.add_argument(
        "--uv-scale", type=bounded(float, 0, 1e6, above=True), default=1.0,
        help="texture repeats (default 1)",
    )  # fmt: skip
    p.add_argument(
        "--exposure",
        type=_exposure,
        default=None,
        metavar="auto|X",
        help="linear multiplier before tone mapping; auto (default) sets it from the frame, "
        "the lit pixels' 99th percentile luminance mapped to 0.9 (one for the whole turntable)",
    )
    p.add_argument("--tonemap", choices=("clip", "reinhard", "aces"), default="aces")
    p.add_argument("--filter", choices=("nearest", "bilinear", "full"), default="full")
    p.add_argument("--overlay", choices=("none", "quilting-map", "seams"), default="none")
    p.add_argument(
        "--components",
        type=NONNEGATIVE,
        default=REALTIME_COMPONENTS,
        help=f"texel components decoded (default {REALTIME_COMPONENTS}; 0: all)",
    )
    p.add_argument(
        "--dense",
        metavar="STORE",
        help="render the dense sample NAME.btf.zarr itself (uncompressed) through the same map",
    )
    add_environment(
        p,
        "light by an environment as well: studio, sky, white (built in, each giving irradiance "
        "1 facing up) or an equirectangular .hdr / .exr map (linear radiance, its centre "
        "looking along +z); point lights are then optional",
    )
    p.add_argument("--turntable", help="also write a turntable video, NAME.mp4")
    add_any_sample(p)
    p.add_argument(
        "--orbit",
        choices=("light", "camera", "env"),
        default="light",
        help="what turns in the turntable: the first light, the camera or the environment",
    )
    p.add_argument(
        "--frames", type=bounded(int, 1, 100000), default=90, help="turntable frames (default 90)"
    )
    p.add_argument("--fps", type=bounded(float, 0, 1000, above=True), default=30.0)
    p.add_argument("--force", action="store_true", help="overwrite existing outputs")
    p.add_argument("--json", action="store_true", help="print the summary as one JSON object")
    p.set_defaults(run=_render)


def _render(a: argparse.Namespace) -> dict[str, Any]:
    from .._atomic import FILE, check_name, check_output, check_outputs
    from .._png import save_png
    from ..render.camera import parse_camera
    from ..render.context import gl_info
    from ..render.exposure import frame_exposure
    from ..render.mesh import get_mesh
    from ..render.renderer import Renderer
    from ..render.scene import default_camera, load_material, scene_lights, turntable_frames
    from ..render.video import write_video

    check_environment(a)
    inputs = [a.bundle, a.qmap, a.dense, a.mesh, a.env]  # files; built-in names are none
    check_outputs(inputs, {"-o": a.output, "--turntable": a.turntable})
    check_output(a.output, a.force, FILE)
    check_name(a.output, "png", "-o")
    if a.turntable:
        check_output(a.turntable, a.force, FILE)
        check_name(a.turntable, "mp4", "--turntable")
    if a.frames < 1:
        raise BtfquiltError(f"expected at least 1 frame, got {a.frames}", field="frames")
    mesh = get_mesh(a.mesh)
    camera = parse_camera(a.camera) if a.camera else default_camera(mesh)
    lights = scene_lights(mesh, a.light) if a.light or not a.env else []
    if a.turntable and a.orbit == "light" and not lights:
        raise BtfquiltError("the light orbits: give one (--light)", field="--orbit")
    if a.turntable and a.orbit == "env" and not a.env:
        raise BtfquiltError("the environment turns: give one (--env)", field="--orbit")
    material = load_material(
        a.bundle, a.qmap, a.components or None, a.dense, any_sample=a.any_sample
    )
    table = None
    if a.env:
        from ..render.environment import EnvironmentTable, resolve_environment

        table = EnvironmentTable.build(
            resolve_environment(a.env), material, intensity=a.env_intensity
        )
    kw: dict[str, Any] = {
        "tonemap": a.tonemap,
        "filter": a.filter,
        "overlay": a.overlay,
        "uv_scale": a.uv_scale,
    }
    t = time.perf_counter()
    with Renderer(material, (a.size[1], a.size[0])) as r:  # size gives (rows, cols)
        r.set_environment(table, a.env_rotation)
        kw["exposure"] = frame_exposure(r, mesh, camera, lights, a.exposure, **kw)
        if a.background:
            kw["background"] = "environment"
        save_png(r.render(mesh, camera, lights, **kw), a.output, a.force)
        result: dict[str, Any] = {"output": a.output, "seconds": 0.0}
        if a.turntable:
            frames = turntable_frames(
                r, mesh, camera, lights, a.frames, a.orbit, a.env_rotation, **kw
            )
            write_video(frames, a.turntable, a.fps, a.force, total=a.frames)
            result["turntable"] = a.turntable
        result["seconds"] = round(time.perf_counter() - t, 3)
        result["gl"] = gl_info(r.ctx)["renderer"]
    result["exposure"] = _round(kw["exposure"])
    result["camera"] = {
        "eye": [_round(x) for x in camera.eye],
        "target": [_round(x) for x in camera.target],
        "fov": camera.fov_y,
    }
    result["lights"] = [
        {
            "position": [_round(x) for x in light.position],
            "intensity": _round(light.intensity),
            "color": list(light.color),
        }
        for light in lights
    ]
    if table is not None:
        result["environment"] = {**table.info, "rotation_deg": a.env_rotation}
    result["material"] = material.info
    return result


def _round(x: float) -> float:
    """Six significant digits: what a report shows and a command line takes back."""
    return float(f"{x:.6g}")
