"""What ``btfquilt render`` and the demo draw: a bundle's material on a mesh, framed by a camera,
under point lights; stills and turntables.
"""

from __future__ import annotations

import os
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..btf import BTF
from ..compress.model import CompressedBTF
from ..errors import BtfquiltError
from ..synth.quilting_map import QuiltingMap
from .camera import Camera, PointLight, orbit_light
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
    "turntable_frames",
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
    in the bundle, else the identity map (the raw sample, tiled); the first ``components``
    texel components (None: all). With ``dense`` (the bundle's sample, a ``.btf.zarr``): that
    sample itself, uncompressed, on the same map (:meth:`RenderMaterial.dense`).

    A ``qmap`` must have been made from this bundle's material (its ``sample_hash``, as the
    bundle's own map is checked), unless ``any_sample``; it must index a sample of the
    bundle's size in any case."""
    from ..compress import bundle as bundle_io

    model = bundle_io.load_bundle(bundle)
    if qmap is None and hasattr(bundle_io, "load_quilting_map"):
        qmap = bundle_io.load_quilting_map(bundle, model=model)
    elif qmap is not None:
        where = qmap.meta.get("source") if isinstance(qmap, QuiltingMap) else qmap
        qmap = qmap if isinstance(qmap, QuiltingMap) else QuiltingMap.load(qmap)
        if not any_sample:
            check_map_sample(qmap, model, bundle, where)
    if dense is not None:
        return RenderMaterial.dense(open_dense(dense, model), qmap)
    return RenderMaterial.build(model, qmap, components=components)


def check_map_sample(
    qmap: QuiltingMap, model: CompressedBTF, bundle: str | os.PathLike[str], where: Any = None
) -> None:
    """Refuse ``qmap`` (read from ``where``) unless it was made from ``model``, the material of
    ``bundle``: its ``sample_hash``, as ``synthesize --into-bundle`` checks it."""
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
    from ..btf import open_btf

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


def default_lights(mesh: Mesh, irradiance: float = np.pi) -> list[PointLight]:
    """One light above and in front of the mesh, at 1.5 bounding radii, giving ``irradiance``
    at the centre (pi: a white Lambertian surface facing it shows radiance 1)."""
    lo, hi = mesh.bounds()
    centre = (lo + hi) / 2
    radius = float(np.linalg.norm(hi - lo) / 2)
    pos = centre + radius * np.array([0.6, 1.2, 0.6])
    d2 = float(np.sum((pos - centre) ** 2))
    return [PointLight(tuple(pos), irradiance * d2)]


def turntable_frames(
    renderer: Renderer,
    mesh: Mesh,
    camera: Camera,
    lights: Sequence[PointLight],
    frames: int,
    orbit: str = "light",
    **kw: Any,
) -> Iterator[NDArray[np.uint8]]:
    """``frames`` frames of one turn: the first light circles the mesh (``orbit='light'``) or
    the camera does (``'camera'``)."""
    lo, hi = mesh.bounds()
    centre = (lo + hi) / 2
    eye = np.asarray(camera.eye) - np.asarray(camera.target)
    for i in range(frames):
        t = i / frames
        if orbit == "light":
            p = np.asarray(lights[0].position) - centre
            radius = float(np.hypot(p[0], p[2]))
            pos = centre + orbit_light(t, radius, float(p[1]))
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


def save_png(image: NDArray[np.uint8], path: str | os.PathLike[str], force: bool = False) -> Path:
    """Write an sRGB image atomically."""
    from PIL import Image

    from .._atomic import atomic_file

    with atomic_file(path, force) as tmp:
        Image.fromarray(image).save(tmp, format="PNG")
    return Path(path)
