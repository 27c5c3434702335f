"""The virtual gonioreflectometer: renders a material sample at every (view, light) pair.

For each view direction an orthographic camera looks at the flat patch; each image is rectified
onto the reference plane (the mean height), as measured BTFs are, so that a texel's row and column
name a point of that plane and what is seen there shifts with the view (parallax) or is hidden
by taller parts (masking). Each light is distant, of unit irradiance normal to its direction and
of small angular radius; cast shadows come from marching the heightfield towards it.
"""

from __future__ import annotations

import os
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .._progress import progress_bar
from .._remote import StoreURL
from ..btf import BTF, BTFWriter
from ..directions import DirectionSet
from . import _kernels
from .materials import MaterialMaps, make_material
from .thinfilm import film_table

__all__ = ["Gonioreflectometer", "sample_material"]

F32 = NDArray[np.float32]


class Gonioreflectometer:
    """Renders BTF images of one material sample.

    Parameters
    ----------
    maps : MaterialMaps
    supersample : int
        Rays per pixel along each axis (``supersample ** 2`` in all), for antialiased masking.
    light_radius_deg : float
        Angular radius of the light: the width of penumbrae.
    """

    def __init__(self, maps: MaterialMaps, supersample: int = 2, light_radius_deg: float = 1.5):
        self.maps = maps
        self.height = np.ascontiguousarray(maps.height, dtype=np.float64)
        self.h_ref = float(self.height.mean())
        self.attrs = np.ascontiguousarray(
            np.concatenate(
                [
                    maps.normals(),
                    maps.albedo,
                    maps.roughness[..., None],
                    maps.f0,
                    maps.film[..., None],
                ],
                axis=-1,
            ),
            dtype=np.float64,
        )
        assert self.attrs.shape[-1] == _kernels.N_ATTR
        o = (np.arange(supersample) + 0.5) / supersample - 0.5
        self.offsets = np.stack(np.meshgrid(o, o, indexing="ij"), -1).reshape(-1, 2)
        self.tan_radius = float(np.tan(np.radians(light_radius_deg)))
        film = maps.film > 0
        if film.any():
            t0 = float(maps.film[film].min())
            t1 = max(float(maps.film[film].max()), t0 + 1.0)
            self.film_lut = film_table(
                t0, t1, film_ior=maps.film_ior, substrate_ior=maps.substrate_ior
            ).astype(np.float64)
            self.film_t0, self.film_dt = t0, (t1 - t0) / (len(self.film_lut) - 1)
            # Where there is a film, F0 is its reflectance at normal incidence.
            at_normal = self.film_lut[:, -1, :]
            ft = (maps.film[film] - t0) / self.film_dt
            f0 = np.stack(
                [np.interp(ft, np.arange(len(at_normal)), at_normal[:, c]) for c in range(3)],
                axis=-1,
            )
            self.attrs[film, 7:10] = f0
        else:
            self.film_lut, self.film_t0, self.film_dt = np.zeros((2, 2, 3)), 0.0, 1.0
        self._shadow_cache: tuple[DirectionSet, NDArray[np.float64]] | None = None

    @property
    def size(self) -> tuple[int, int]:
        h, w = self.height.shape
        return h, w

    def shadows(self, lights: DirectionSet) -> NDArray[np.float64]:
        """Light visibility at every texel centre: (L, H, W) in [0, 1]."""
        if self._shadow_cache is not None and self._shadow_cache[0] is lights:
            return self._shadow_cache[1]
        out = np.empty((len(lights), *self.size))
        for k, light in enumerate(lights.vectors):
            _kernels.shadow(self.height, light, self.tan_radius, out[k])
        self._shadow_cache = (lights, out)
        return out

    def hits(self, view: NDArray[np.float64]) -> NDArray[np.float64]:
        """Where each camera ray of ``view`` meets the surface: (H, W, S, 2) of (row, col)."""
        out = np.empty((*self.size, len(self.offsets), 2))
        _kernels.march(self.height, np.asarray(view, np.float64), self.h_ref, self.offsets, out)
        return out

    def render_view(self, view: NDArray[np.float64], lights: DirectionSet) -> F32:
        """Images seen from ``view`` (a unit vector) under each light: (L, H, W, 3)."""
        v = np.asarray(view, dtype=np.float64)
        out = np.empty((len(lights), *self.size, 3), dtype=np.float32)
        _kernels.shade(
            self.attrs,
            self.hits(v),
            v,
            lights.vectors,
            self.shadows(lights),
            self.film_lut,
            self.film_t0,
            self.film_dt,
            out,
        )
        return out

    def iter_views(
        self, views: DirectionSet, lights: DirectionSet, progress: bool | None = None
    ) -> Iterator[tuple[int, F32]]:
        """(index, (L, H, W, 3)) for each view in turn, with a progress bar."""
        self.shadows(lights)
        for i in progress_bar(range(len(views)), desc="sample", unit="view", enabled=progress):
            yield i, self.render_view(views.vectors[i], lights)

    def render(
        self,
        views: DirectionSet,
        lights: DirectionSet,
        name: str = "sample",
        provenance: dict[str, Any] | None = None,
        progress: bool | None = None,
    ) -> BTF:
        """The whole BTF in memory."""
        data = np.empty((len(views), len(lights), *self.size, 3), dtype=np.float32)
        for i, block in self.iter_views(views, lights, progress):
            data[i] = block
        return BTF(data, views, lights, name, provenance=provenance or {})

    def render_to(
        self,
        path: str | os.PathLike[str],
        views: DirectionSet,
        lights: DirectionSet,
        *,
        name: str = "sample",
        provenance: dict[str, Any] | None = None,
        dtype: str = "float16",
        force: bool = False,
        progress: bool | None = None,
    ) -> Path | StoreURL:
        """Render straight into a ``.btf.zarr`` store (a path or a URL), one view at a time
        (memory: one view)."""
        with BTFWriter(
            path,
            views,
            lights,
            self.size,
            name=name,
            provenance=provenance,
            dtype=dtype,
            force=force,
        ) as w:
            for i, block in self.iter_views(views, lights, progress):
                w.write_view(i, block)
        return w.path


def sample_material(
    material: str,
    size: int,
    views: DirectionSet,
    lights: DirectionSet | None = None,
    *,
    seed: int = 0,
    supersample: int = 2,
    light_radius_deg: float = 1.5,
    out: str | os.PathLike[str] | None = None,
    dtype: str = "float16",
    force: bool = False,
    progress: bool | None = None,
) -> BTF:
    """Sample the built-in ``material`` at ``size`` x ``size`` texels.

    With ``out`` the BTF is streamed to that store and returned opened lazily from it; otherwise
    it is returned in memory. ``lights`` defaults to ``views``.
    """
    from .. import __version__
    from ..btf import open_btf

    lights = views if lights is None else lights
    maps = make_material(material, size, seed)
    gonio = Gonioreflectometer(maps, supersample=supersample, light_radius_deg=light_radius_deg)
    provenance = {
        "tool": f"btfquilt {__version__}",
        "source": "virtual gonioreflectometer",
        "material": material,
        "size": size,
        "seed": seed,
        "supersample": supersample,
        "light_radius_deg": light_radius_deg,
    }
    if out is None:
        return gonio.render(views, lights, material, provenance, progress)
    gonio.render_to(
        out,
        views,
        lights,
        name=material,
        provenance=provenance,
        dtype=dtype,
        force=force,
        progress=progress,
    )
    return open_btf(out)
