"""Benchmark of environment lighting (issue: environment lighting): the coefficient path's error
against the dense BTF lit by the same environment (``reference.environment_ground_truth``, which
shares no code with it), per built-in material and preset, and what the table costs.

Per material (``--size`` texels at the UBO2003 directions) and preset (``paper``: per view, SH
order 4, linear; ``balanced``: texel PCA, HSH order 6, sRGB transfer), the plane seen from
(azimuth 20, elevation 50) under each built-in environment turned by 30 degrees: the relative
RMS error of GL's frame against the dense reference at every third covered pixel, and for
``balanced`` against the same model lit exactly (its decode at each pixel of the map above the
surface). Then the table's own errors on the paper model of the first material: the light
coefficients read through the (theta, phi, psi) grid against their exact sums, per grid, and
the sums over the map at 128x64 pixels against 512x256. Table build time and size per preset.

    python benchmarks/bench_environment.py [--size 64] [--materials pebbles,weave,leather,beetle]
"""

from __future__ import annotations

import argparse
import json
import time
from typing import Any

import numpy as np

from btfquilt.compress import compress, preset
from btfquilt.directions import ubo2003
from btfquilt.render import reference
from btfquilt.render.camera import Camera
from btfquilt.render.context import create_context, gl_info
from btfquilt.render.environment import (
    BUILTIN_ENVIRONMENTS,
    EnvironmentTable,
    builtin_environment,
    hemisphere_coefficients,
)
from btfquilt.render.material import REALTIME_COMPONENTS, RenderMaterial
from btfquilt.render.mesh import plane
from btfquilt.render.reference import Taps, _env_lookup
from btfquilt.render.renderer import Renderer
from btfquilt.sample import sample_material

CAMERA = Camera.orbit(20.0, 50.0, 2.6)


def rel(a: Any, b: Any) -> float:
    return round(float(np.sqrt(np.mean((a - b) ** 2) / np.mean(b**2))), 4)


def plane_points(r: Renderer) -> tuple[Any, ...]:
    st = r.render(plane(), CAMERA, [], output="st", filter="nearest")
    view = r.render(plane(), CAMERA, [], output="view", filter="nearest")
    angles = r.render(plane(), CAMERA, [], output="env", filter="nearest")
    gl = r.render(plane(), CAMERA, [], output="linear", filter="nearest")
    cov = view[..., 3] > 0
    return tuple(x[cov][::3] for x in (st[..., :2], view[..., :3], angles[..., :3], gl[..., :3]))


def model_lit_exactly(mat: RenderMaterial, env: Any, st: Any, view: Any, angles: Any) -> Any:
    data = Taps.at(mat, st, np.full(len(st), -5.0), "nearest").data(mat)
    return reference.evaluate_env_exactly(mat, data, view, env, angles)


def table_errors(mat: RenderMaterial, env: Any) -> dict[str, Any]:
    """The paper model's light coefficients through the table against their exact sums, at
    200 random frames, per grid; and the map's 128x64 sums against 512x256."""
    model = mat.model
    assert model is not None
    rng = np.random.default_rng(0)
    a = np.stack(
        [np.arccos(rng.uniform(-1, 1, 200)), rng.uniform(0, 2 * np.pi, 200),
         rng.uniform(0, 2 * np.pi, 200)], axis=1)  # fmt: skip
    exact = hemisphere_coefficients(env, model.basis, a)[:, :-1]
    k, layers = model.basis.count, mat.defines["VIEW_LAYERS"]
    out: dict[str, Any] = {}
    for grid in ((8, 16, 8), (16, 32, 16), (24, 64, 24)):  # phi samples divide the 128 columns
        table = EnvironmentTable.build(env, mat, grid=grid)
        got = _env_lookup(table, np.broadcast_to(np.arange(layers), (200, layers)), a)
        got = got.reshape(200, -1)[:, : 3 * k].reshape(200, k, 3)
        out["x".join(map(str, grid))] = {"rel_rms": rel(got, exact), "bytes": table.info["bytes"]}
    fine = hemisphere_coefficients(env, model.basis, a, pixels=(512, 256))[:, :-1]
    out["pixels_128x64_vs_512x256"] = rel(exact, fine)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--size", type=int, default=64)
    ap.add_argument("--materials", default="pebbles,weave,leather,beetle")
    a = ap.parse_args()
    ctx = create_context()
    res: dict[str, Any] = {"device": gl_info(ctx)["renderer"], "size": a.size, "errors": {}}
    envs = {name: builtin_environment(name) for name in BUILTIN_ENVIRONMENTS}
    first = None
    for material in a.materials.split(","):
        btf = sample_material(material, a.size, ubo2003(), progress=False)
        for name in ("paper", "balanced"):
            model = compress(btf, preset(name), progress=False)
            mat = RenderMaterial.build(model, components=REALTIME_COMPONENTS)
            first = first or (mat if name == "paper" else None)
            row: dict[str, Any] = {}
            with Renderer(mat, (64, 64), ctx) as r:
                for env_name, env in envs.items():
                    t = time.perf_counter()
                    table = EnvironmentTable.build(env, mat)
                    build = time.perf_counter() - t
                    r.set_environment(table, 30.0)
                    st, view, angles, gl = plane_points(r)
                    truth = reference.environment_ground_truth(btf, None, st, view, env, angles)
                    row[env_name] = {"vs_dense": rel(gl, truth)}
                    if name == "balanced":
                        exact = model_lit_exactly(mat, env, st, view, angles)
                        row[env_name]["vs_model"] = rel(gl, exact)
                        row[env_name]["model_vs_dense"] = rel(exact, truth)
                row["table_s"] = round(build, 2)
                row["table_bytes"] = table.info["bytes"]
            res["errors"][f"{material}/{name}"] = row
            shown = "; ".join(
                f"{e} " + ", ".join(f"{k} {v:.3f}" for k, v in row[e].items()) for e in envs
            )
            print(f"{material:8s} {name:9s} {shown}; table {row['table_s']} s, "
                  f"{row['table_bytes'] / 2**20:.1f} MiB", flush=True)  # fmt: skip
    assert first is not None
    res["table"] = table_errors(first, envs["studio"])
    print("table grid (theta, phi, psi): light coefficients' relative RMS error, bytes: "
          + "; ".join(f"{g} {v['rel_rms']:.4f} {v['bytes']}" for g, v in res["table"].items()
                      if isinstance(v, dict)))  # fmt: skip
    print(f"map pixels 128x64 against 512x256: {res['table']['pixels_128x64_vs_512x256']:.4f}")
    print(json.dumps({"benchmark": "environment", **res}))


if __name__ == "__main__":
    main()
