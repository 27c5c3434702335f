"""The exposure of a frame, set from the frame itself, and the checks that a frame shows something:
lights above the horizon of the visible surface, lit pixels on screen.

``auto_exposure`` draws a linear probe of the frame (radiance, before exposure and tone mapping)
and maps the 99th percentile of the lit pixels' luminance (the mean of R, G and B) to
``AUTO_EXPOSURE_LEVEL``, which the ACES curve and the sRGB encoding show at about 0.9 of white.
"""

from __future__ import annotations

import warnings
from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..errors import BtfquiltWarning
from .camera import Camera, PointLight
from .mesh import Mesh
from .reference import display
from .renderer import Renderer

__all__ = [
    "AUTO_EXPOSURE_LEVEL",
    "BLACK_LEVEL",
    "auto_exposure",
    "exposed",
    "exposure_for",
    "frame_exposure",
    "frame_warnings",
    "lights_below_horizon",
]

#: The linear level, before tone mapping, that the lit pixels' 99th percentile luminance is
#: exposed to: bright, with the highlights above it left to the tone curve.
AUTO_EXPOSURE_LEVEL = 0.9

#: The display value (0 to 1, after tone mapping and sRGB encoding) below which a pixel reads as
#: black: a frame whose lit pixels all stay below it is reported black.
BLACK_LEVEL = 4 / 255

#: The renderer's range of exposures.
_MAX_EXPOSURE = 1e12

#: Options of a frame that change its radiance (the probe takes these, not the display's).
_PROBE_OPTIONS = ("filter", "uv_scale", "model")


def _probe(
    renderer: Renderer, mesh: Mesh, camera: Camera, lights: Sequence[PointLight], **kw: Any
) -> tuple[int, NDArray[np.float32]]:
    """The pixels the mesh covers, and the luminance of those lit, of the frame in linear
    radiance."""
    probe_kw = {k: v for k, v in kw.items() if k in _PROBE_OPTIONS}
    data = renderer.render(mesh, camera, lights, output="linear", **probe_kw)
    covered = int(np.count_nonzero(data[..., 3] > 0))
    lum = data[..., :3].mean(axis=-1)
    return covered, lum[lum > 0]


def exposure_for(luminance: NDArray[np.floating[Any]]) -> float:
    """The exposure that maps the 99th percentile of ``luminance`` (linear, of lit pixels) to
    ``AUTO_EXPOSURE_LEVEL``; 1 where nothing is lit."""
    if luminance.size == 0:
        return 1.0
    p99 = max(float(np.percentile(luminance, 99)), 1e-6)
    return min(AUTO_EXPOSURE_LEVEL / p99, _MAX_EXPOSURE)


def auto_exposure(
    renderer: Renderer, mesh: Mesh, camera: Camera, lights: Sequence[PointLight], **kw: Any
) -> float:
    """The exposure of the frame ``renderer.render(mesh, camera, lights, **kw)`` set from a
    linear probe of it (:func:`exposure_for`); display options in ``kw`` are ignored."""
    return exposure_for(_probe(renderer, mesh, camera, lights, **kw)[1])


def lights_below_horizon(
    mesh: Mesh, camera: Camera, lights: Sequence[PointLight], model: Any = None
) -> list[int] | None:
    """The indices of the lights below the horizon of every vertex that faces the camera (so
    they light nothing that can be seen); None when no vertex faces the camera. Judged on the
    vertices and their normals, in world space (``model``: the mesh's model matrix)."""
    p = np.asarray(mesh.positions, dtype=np.float64)
    n = np.asarray(mesh.normals, dtype=np.float64)
    if model is not None:
        m = np.asarray(model, dtype=np.float64)
        p = p @ m[:3, :3].T + m[:3, 3]
        n = n @ np.linalg.inv(m[:3, :3])
    facing = np.einsum("ij,ij->i", n, np.asarray(camera.eye) - p) > 0
    if not facing.any():
        return None
    p, n = p[facing], n[facing]
    return [
        i
        for i, light in enumerate(lights)
        if not (np.einsum("ij,ij->i", n, np.asarray(light.position) - p) > 0).any()
    ]


def _xyz(v: Sequence[float]) -> str:
    return ",".join(f"{x:g}" for x in v)


def frame_warnings(
    mesh: Mesh,
    camera: Camera,
    lights: Sequence[PointLight],
    covered: int,
    lit: NDArray[np.floating[Any]],
    exposure: float,
    tonemap: str = "aces",
    model: Any = None,
) -> list[str]:
    """What is wrong with a frame that shows nothing, one line each: lights below the horizon of
    the visible surface, nothing of the mesh in view, or a black frame. ``covered`` and ``lit``
    are the probe's (the pixels the mesh covers, the luminance of those lit)."""
    out = []
    below = lights_below_horizon(mesh, camera, lights, model)
    if below is None or covered == 0:
        out.append(
            f"the camera at {_xyz(camera.eye)} sees no front face of the mesh {mesh.name!r}: "
            "it is behind the camera, outside the view, or seen from its back (y is up)"
        )
    else:
        for i in below:
            out.append(
                f"light {i + 1} at {_xyz(lights[i].position)} is below the horizon of all the "
                f"visible surface of {mesh.name!r}, so it lights nothing (y is up)"
            )
        shown = display(lit.max() if lit.size else 0.0, exposure, tonemap)
        if float(shown) < BLACK_LEVEL:
            out.append(
                "the frame is black: no light reaches the visible surface brightly enough "
                f"at exposure {exposure:.6g}; move a light, raise its intensity or the exposure"
            )
    return out


def frame_exposure(
    renderer: Renderer,
    mesh: Mesh,
    camera: Camera,
    lights: Sequence[PointLight],
    exposure: float | None = None,
    **kw: Any,
) -> float:
    """The exposure for the frame ``renderer.render(mesh, camera, lights, **kw)``: ``exposure``,
    or set from the frame (:func:`auto_exposure`) when None; warns (:class:`BtfquiltWarning`)
    of what :func:`frame_warnings` finds."""
    covered, lit = _probe(renderer, mesh, camera, lights, **kw)
    chosen = exposure_for(lit) if exposure is None else float(exposure)
    found = frame_warnings(
        mesh, camera, lights, covered, lit, chosen, kw.get("tonemap", "aces"), kw.get("model")
    )
    for line in found:
        warnings.warn(line, BtfquiltWarning, stacklevel=2)
    return chosen


def exposed(images: NDArray[np.floating[Any]], tonemap: str = "aces") -> NDArray[np.uint8]:
    """Linear images (..., 3) (of a BTF, not rendered) in 8-bit sRGB as a frame is shown: one
    exposure for all of them from their lit pixels (:func:`exposure_for`), then ``tonemap``."""
    rgb = np.asarray(images, dtype=np.float32)
    lum = rgb.mean(axis=-1)
    shown = display(rgb, exposure_for(lum[lum > 0]), tonemap)
    return np.round(shown * 255.0).astype(np.uint8)
