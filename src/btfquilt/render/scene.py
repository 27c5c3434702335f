"""What ``btfquilt render`` and the demo draw: a bundle's material on a mesh, framed by a camera,
under point lights; stills and turntables.
"""

from __future__ import annotations

import os
import warnings
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..btf import BTF, open_btf
from ..compress.bundle import open_bundle
from ..compress.model import CompressedBTF
from ..errors import BtfquiltError, BtfquiltWarning
from ..quilting_map import QuiltingMap
from .camera import Camera, PointLight, orbit_light, parse_light, unit_irradiance_intensity
from .material import REALTIME_COMPONENTS, RenderMaterial, dense_layout
from .mesh import Mesh
from .renderer import Renderer

__all__ = [
    "check_map_sample",
    "default_camera",
    "default_lights",
    "load_material",
    "open_dense",
    "recorded_dense",
    "scene_lights",
    "turntable_frames",
    "warn_identity_map",
]


def load_material(
    bundle: str | os.PathLike[str],
    qmap: str | os.PathLike[str] | QuiltingMap | None = None,
    components: int | None = REALTIME_COMPONENTS,
    dense: str | os.PathLike[str] | None = None,
    *,
    any_sample: bool = False,
) -> RenderMaterial:
    """The bundle's material with ``qmap`` (a ``.qmap.npz`` path or a map), else the map stored
    in the bundle, else the identity map (the raw sample, tiled, with a warning: there is no
    synthesized texture to show); the first ``components`` texel components (None: all).
    With ``dense`` (the bundle's sample, a ``.btf.zarr``): that sample itself, uncompressed, on
    the same map (:meth:`RenderMaterial.dense`).

    A ``qmap`` must have been made from this bundle's material (its ``sample_hash``, as the
    bundle's own map is checked), unless ``any_sample``; it must index a sample of the
    bundle's size in any case."""
    opened = open_bundle(bundle)
    model = opened.model
    if qmap is None:
        qmap = opened.quilting_map()
        if qmap is None:
            warn_identity_map(bundle, model.size)
    else:
        where = qmap.meta.get("source") if isinstance(qmap, QuiltingMap) else qmap
        qmap = qmap if isinstance(qmap, QuiltingMap) else QuiltingMap.load(qmap)
        if not any_sample:
            check_map_sample(qmap, model, bundle, where)
    if dense is not None:
        return RenderMaterial.dense(open_dense(dense, model), qmap)
    return RenderMaterial.build(model, qmap, components=components)


def warn_identity_map(bundle: str | os.PathLike[str], size: tuple[int, int]) -> None:
    """Warn (:class:`BtfquiltWarning`) that ``bundle`` is shown on the identity map: the raw
    sample of ``size`` tiled, since it holds no Quilting Map and none was given."""
    warnings.warn(
        f"{bundle} holds no Quilting Map: showing the raw {size[0]}x{size[1]} sample, tiled "
        f"(make one with `btfquilt synthesize {bundle}`)",
        BtfquiltWarning,
        stacklevel=3,
    )


def check_map_sample(
    qmap: QuiltingMap, model: CompressedBTF, bundle: str | os.PathLike[str], where: Any = None
) -> None:
    """Refuse ``qmap`` (read from ``where``) unless it was made from ``model``, the material of
    ``bundle``: its ``sample_hash``, as storing a map in the bundle checks it."""
    qmap.check_sample(
        np.asarray(model.coefficients),
        f"the material of {bundle}",
        path=where,
        hint="use --any-sample to use it anyway",
    )


def open_dense(store: str | os.PathLike[str], model: CompressedBTF) -> BTF:
    """The dense sample ``store`` of the compressed ``model``, checked to match it (size,
    direction counts and directions) and to fit the dense form's upload limit.

    Raises
    ------
    BtfquiltError
        Naming the store, the field and what the bundle expects.
    """
    btf = open_btf(store)
    _v, _l, h, w, _ = btf.shape
    if (h, w) != tuple(model.size):
        raise BtfquiltError(
            f"the sample is {h}x{w} texels, the bundle's is {model.size[0]}x{model.size[1]}",
            path=store,
            field="data",
        )
    for name, got, want in (
        ("views", btf.views, model.views),
        ("lights", btf.lights, model.lights),
    ):
        if len(got) != len(want):
            raise BtfquiltError(
                f"{len(got)} directions, the bundle has {len(want)} ({want.name})",
                path=store,
                field=name,
            )
        if got != want:
            raise BtfquiltError(
                f"the directions differ from the bundle's ({want.name})", path=store, field=name
            )
    dense_layout(btf.shape, path=store)
    return btf


def recorded_dense(model: CompressedBTF) -> Path | None:
    """The store the bundle was compressed from (``provenance.input``), where it still exists."""
    src = model.provenance.get("input")
    if not isinstance(src, str) or not src:
        return None
    path = Path(src)
    return path if path.is_dir() else None


def default_camera(mesh: Mesh, azimuth: float = 30.0, elevation: float = 25.0) -> Camera:
    """A camera that frames the mesh's bounding sphere with a 40 degree field of view."""
    lo, hi = mesh.bounds()
    centre = (lo + hi) / 2
    radius = float(np.linalg.norm(hi - lo) / 2)
    distance = radius / np.sin(np.radians(20.0)) * 1.05
    return Camera.orbit(azimuth, elevation, distance, centre, near=distance / 50, far=distance * 4)


def default_lights(mesh: Mesh) -> list[PointLight]:
    """One white light above and in front of the mesh, at 1.5 bounding radii from its centre,
    delivering irradiance 1 there, as a light given without an intensity does."""
    lo, hi = mesh.bounds()
    centre = (lo + hi) / 2
    radius = float(np.linalg.norm(hi - lo) / 2)
    pos = tuple(centre + radius * np.array([0.6, 1.2, 0.6]))
    return [PointLight(pos, unit_irradiance_intensity(pos, centre))]


def scene_lights(mesh: Mesh, specs: Sequence[str] | None) -> list[PointLight]:
    """The lights of ``specs`` (``X,Y,Z[:INTENSITY][:R,G,B]``, :func:`parse_light`), those
    without an intensity delivering irradiance 1 at the centre of the mesh's bounding box;
    :func:`default_lights` when there are none."""
    if not specs:
        return default_lights(mesh)
    lo, hi = mesh.bounds()
    centre = tuple((lo + hi) / 2)
    return [parse_light(spec, centre) for spec in specs]


def turntable_frames(
    renderer: Renderer,
    mesh: Mesh,
    camera: Camera,
    lights: Sequence[PointLight],
    frames: int,
    orbit: str = "light",
    env_rotation: float = 0.0,
    **kw: Any,
) -> Iterator[NDArray[np.uint8]]:
    """``frames`` frames of one turn: the first light circles the mesh (``orbit='light'``), the
    camera does (``'camera'``) or the renderer's environment turns about +y (``'env'``, from
    ``env_rotation`` degrees), starting where it is, so the first frame is the still."""
    lo, hi = mesh.bounds()
    centre = (lo + hi) / 2
    eye = np.asarray(camera.eye) - np.asarray(camera.target)
    if orbit == "light" and not lights:
        raise BtfquiltError("the light orbits: give one (--light)", field="--orbit")
    if orbit == "env" and renderer.environment is None:
        raise BtfquiltError("the environment turns: give one (--env)", field="--orbit")
    p = np.asarray(lights[0].position) - centre if lights else np.zeros(3)
    start = np.arctan2(p[0], p[2]) / (2 * np.pi)  # orbit_light's turns of the light's azimuth
    for i in range(frames):
        t = i / frames
        if orbit == "env":
            renderer.set_environment(renderer.environment, env_rotation + 360.0 * t)
            yield renderer.render(mesh, camera, lights, **kw)
        elif orbit == "light":
            radius = float(np.hypot(p[0], p[2]))
            pos = centre + orbit_light(start + t, radius, float(p[1]))
            first = PointLight(tuple(pos), lights[0].intensity, lights[0].color)
            yield renderer.render(mesh, camera, [first, *lights[1:]], **kw)
        else:
            a = 2 * np.pi * t
            rot = np.array([[np.cos(a), 0, np.sin(a)], [0, 1, 0], [-np.sin(a), 0, np.cos(a)]])
            cam = Camera(
                tuple(np.asarray(camera.target) + rot @ eye),
                camera.target,
                camera.up,
                camera.fov_y,
                camera.near,
                camera.far,
            )
            yield renderer.render(mesh, cam, lights, **kw)
