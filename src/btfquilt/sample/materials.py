"""Procedural material samples: periodic heightfields with spatially varying reflectance.

Each material is a function ``(size, rng) -> MaterialMaps``; sizes of features are in texels, so
a larger sample holds more of them, as a larger cut of a real material would. Heights are in
texels too, which sets the strength of parallax, masking and cast shadows.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ..errors import BtfquiltError, did_you_mean
from ._noise import bumps, dots, noise, smoothstep, voronoi

__all__ = ["MATERIALS", "Material", "MaterialMaps", "make_material"]

F64 = NDArray[np.float64]


@dataclass(frozen=True)
class MaterialMaps:
    """The maps of a material sample, all (H, W) or (H, W, 3), periodic.

    Attributes
    ----------
    height : ndarray (H, W)
        Surface height in texels.
    albedo : ndarray (H, W, 3)
        Lambertian albedo, linear RGB in [0, 1).
    roughness : ndarray (H, W)
        GGX alpha, in (0, 1].
    f0 : ndarray (H, W, 3)
        Specular reflectance at normal incidence (Schlick), where there is no film.
    film : ndarray (H, W)
        Thin-film thickness in nm; 0 where there is none.
    film_ior, substrate_ior : float
        Refractive indices of the film and of what lies under it.
    """

    height: F64
    albedo: F64
    roughness: F64
    f0: F64
    film: F64
    film_ior: float = 1.56
    substrate_ior: float = 1.9

    def __post_init__(self) -> None:
        n = self.height.shape
        for name, shape in (("albedo", (*n, 3)), ("roughness", n), ("f0", (*n, 3)), ("film", n)):
            a = getattr(self, name)
            if a.shape != shape:
                raise BtfquiltError(f"expected shape {shape}, got {a.shape}", field=name)
            if not np.all(np.isfinite(a)):
                raise BtfquiltError("non-finite values", field=name)
        if np.any((self.albedo < 0) | (self.albedo >= 1)):
            raise BtfquiltError("albedo must lie in [0, 1)", field="albedo")
        if np.any((self.roughness <= 0) | (self.roughness > 1)):
            raise BtfquiltError("GGX alpha must lie in (0, 1]", field="roughness")
        if np.any((self.f0 < 0) | (self.f0 > 1)) or np.any(self.film < 0):
            raise BtfquiltError("F0 must lie in [0, 1] and film thickness be >= 0", field="f0")

    def normals(self) -> F64:
        """Unit normals (H, W, 3) of the heightfield in the tangent frame (y up the image)."""
        h = self.height
        dh_dcol = (np.roll(h, -1, axis=1) - np.roll(h, 1, axis=1)) / 2
        dh_drow = (np.roll(h, -1, axis=0) - np.roll(h, 1, axis=0)) / 2
        n = np.stack([-dh_dcol, dh_drow, np.ones_like(h)], axis=-1)
        return n / np.linalg.norm(n, axis=-1, keepdims=True)


@dataclass(frozen=True)
class Material:
    name: str
    description: str
    make: Callable[[int, np.random.Generator], MaterialMaps]


def _mix(a: F64, b: F64, t: F64) -> F64:
    return a + (b - a) * t[..., None]


def _rgb(*c: float) -> F64:
    return np.array(c, dtype=np.float64)


def beetle(n: int, rng: np.random.Generator) -> MaterialMaps:
    """Jewel-beetle elytron: a metallic-green thin film with purple-red bands over a dark cuticle;
    fine longitudinal striae with rows of punctures in their grooves (the fine relief)."""
    lanes = max(2, round(n / 8))
    pitch = n / lanes
    meander = 0.08 * noise(n, rng, scale=24, stretch=(0.25, 1.0))  # in lanes
    x = np.arange(n)[None, :] / pitch + meander  # lane coordinate, grooves at integers
    stria = (0.5 - 0.5 * np.cos(2 * np.pi * x)) ** 2
    rows = np.arange(0.0, n, pitch / 1.6)
    seeds = np.array(
        [
            (r, (k - meander[int(r) % n, int(k * pitch) % n]) * pitch)
            for k in range(lanes)
            for r in rows
        ]
    )
    seeds += rng.uniform(-0.6, 0.6, seeds.shape) * [pitch / 4, 0.15]
    pits = bumps(n, seeds, radius=0.18 * pitch)
    height = (
        0.8 * stria + 0.5 * noise(n, rng, scale=24) - 1.0 * pits + 0.04 * noise(n, rng, scale=2)
    )
    bands = max(1, round(n / 32))
    band = smoothstep(0.5, 0.8, 0.5 + 0.5 * np.sin(2 * np.pi * (x - 0.5) * bands / lanes))
    # Green (335 nm) turns blue at grazing angles; the bands (262 nm) purple, then red and gold.
    film = 335.0 - 73.0 * band + 5.0 * noise(n, rng, scale=8) - 12.0 * pits
    albedo = _mix(
        np.broadcast_to(_rgb(0.010, 0.018, 0.010), (n, n, 3)),
        np.broadcast_to(_rgb(0.030, 0.008, 0.014), (n, n, 3)),
        band,
    )
    rough = np.clip(0.12 + 0.02 * noise(n, rng, scale=8) + 0.2 * pits, 0.05, 0.6)
    # A high-index layer under the film stands in for the cuticle's multilayer stack.
    return MaterialMaps(height, albedo, rough, np.full((n, n, 3), 0.04), film, 1.56, 2.4)


def pebbles(n: int, rng: np.random.Generator) -> MaterialMaps:
    """Rounded river pebbles of several stones, packed in dark sand: deep relief, hard shadows."""
    f1, f2, cell = voronoi(n, rng, spacing=13)
    border = (f2 - f1) / 2
    ncell = int(cell.max()) + 1
    tall = rng.uniform(3.0, 6.0, ncell)[cell]
    dome = np.sqrt(smoothstep(0.8, 6.5, border))
    height = tall * dome + 0.25 * noise(n, rng, scale=5) * dome + 0.3 * noise(n, rng, scale=1.5)
    stones = np.array(
        [
            [0.34, 0.33, 0.31],
            [0.46, 0.38, 0.28],
            [0.40, 0.24, 0.17],
            [0.11, 0.11, 0.12],
            [0.66, 0.63, 0.58],
            [0.28, 0.30, 0.27],
        ]
    )
    kind = rng.integers(0, len(stones), ncell)
    tint = rng.uniform(0.8, 1.15, (ncell, 3))
    stone = stones[kind][cell] * tint[cell]
    speckle = (
        1.0 + 0.12 * noise(n, rng, scale=1.5)[..., None] + 0.1 * noise(n, rng, scale=6)[..., None]
    )
    sand = _rgb(0.20, 0.17, 0.13) * (1.0 + 0.3 * noise(n, rng, scale=1)[..., None])
    albedo = np.clip(_mix(sand, stone * speckle, smoothstep(0.5, 1.5, border)), 0.01, 0.9)
    rough = _mix(
        np.full((n, n, 1), 0.85),
        rng.uniform(0.2, 0.55, ncell)[cell][..., None],
        smoothstep(0.5, 1.5, border),
    )[..., 0]
    return MaterialMaps(
        height, albedo, np.clip(rough, 0.05, 1.0), np.full((n, n, 3), 0.04), np.zeros((n, n))
    )


def weave(n: int, rng: np.random.Generator) -> MaterialMaps:
    """Plain-weave fabric: red warp and golden weft threads passing over and under each other,
    plied fibres on each thread."""
    k = max(2, 2 * round(n / 16))  # threads per side (even, so the weave wraps)
    period = n / k
    r, c = np.meshgrid(np.arange(n) + 0.0, np.arange(n) + 0.0, indexing="ij")
    u, v = c / period, r / period  # thread units: warp threads at integer u, weft at integer v
    ku, kv = np.floor(u + 0.5), np.floor(v + 0.5)
    du, dv = u - ku, v - kv
    half = 0.42
    lift = 0.55 * period / 2

    def thread(across: F64, along: F64, centre: F64) -> F64:
        profile = np.sqrt(np.clip(1 - (across / half) ** 2, 0, 1)) * 0.45 * period
        return np.where(np.abs(across) < half, centre + profile, -np.inf)

    warp = thread(du, v, lift * np.cos(np.pi * (v + ku)))
    weft = thread(dv, u, -lift * np.cos(np.pi * (u + kv)))
    on_warp = warp >= weft
    floor = np.full((n, n), -lift - 0.2 * period)
    top = np.maximum(np.maximum(warp, weft), floor)
    gap = np.isneginf(np.maximum(warp, weft))
    # Plied fibres: fine ridges slanted across each thread, and fibre noise along it.
    ply = np.where(
        on_warp, np.sin(2 * np.pi * (3 * v + 1.5 * du)), np.sin(2 * np.pi * (3 * u + 1.5 * dv))
    )
    fibre = np.where(
        on_warp, noise(n, rng, scale=1, stretch=(4, 1)), noise(n, rng, scale=1, stretch=(1, 4))
    )
    height = top + np.where(gap, 0.0, 0.12 * period * (0.15 * ply + 0.1 * fibre))
    warp_col = _rgb(0.42, 0.05, 0.045)
    weft_col = _rgb(0.62, 0.44, 0.17)
    shade = 1.0 + 0.12 * fibre[..., None] + 0.08 * noise(n, rng, scale=12)[..., None]
    albedo = np.where(on_warp[..., None], warp_col, weft_col) * shade
    albedo = np.where(gap[..., None], _rgb(0.03, 0.02, 0.02), albedo)
    rough = np.where(gap, 0.9, 0.42 + 0.05 * fibre)
    return MaterialMaps(
        height,
        np.clip(albedo, 0.0, 0.9),
        np.clip(rough, 0.05, 1.0),
        np.full((n, n, 3), 0.045),
        np.zeros((n, n)),
    )


def leather(n: int, rng: np.random.Generator) -> MaterialMaps:
    """Grained brown leather: pebbled cells split by creases, wrinkles, pores; worn glossy tops."""
    f1, f2, cell = voronoi(n, rng, spacing=7)
    border = (f2 - f1) / 2
    crease = 1.0 - smoothstep(0.0, 1.4, border)
    ncell = int(cell.max()) + 1
    cell_h = rng.uniform(0.0, 0.5, ncell)[cell]
    pores = dots(n, rng, density=1 / 25, radius=0.9)
    wrinkle = noise(n, rng, scale=24, beta=3.5)
    height = (
        1.3 * np.sqrt(smoothstep(0.0, 3.0, border))
        + cell_h
        + 0.9 * wrinkle
        - 0.35 * pores
        + 0.08 * noise(n, rng, scale=1)
    )
    tone = (
        1.0 + 0.15 * noise(n, rng, scale=10)[..., None] + 0.06 * noise(n, rng, scale=2)[..., None]
    )
    albedo = _rgb(0.23, 0.115, 0.05) * tone * (1.0 - 0.45 * crease[..., None])
    rough = 0.33 + 0.25 * crease + 0.05 * noise(n, rng, scale=6)
    return MaterialMaps(
        height,
        np.clip(albedo, 0.0, 0.9),
        np.clip(rough, 0.05, 1.0),
        np.full((n, n, 3), 0.04),
        np.zeros((n, n)),
    )


MATERIALS: dict[str, Material] = {
    m.name: m
    for m in (
        Material(
            "beetle", "iridescent jewel-beetle elytron with fine striae and punctures", beetle
        ),
        Material("pebbles", "river pebbles in sand: deep relief, hard cast shadows", pebbles),
        Material("weave", "plain-weave fabric of red and golden threads", weave),
        Material("leather", "grained brown leather with creases and pores", leather),
    )
}


def make_material(name: str, size: int, seed: int = 0) -> MaterialMaps:
    """The maps of the built-in material ``name`` at ``size`` x ``size`` texels."""
    if name not in MATERIALS:
        raise BtfquiltError(
            f"unknown material {name!r}; choose one of: {', '.join(MATERIALS)}"
            + did_you_mean(name, MATERIALS),
            field="material",
        )
    if not 8 <= size <= 4096:
        raise BtfquiltError(f"expected a size between 8 and 4096 texels, got {size}", field="size")
    return MATERIALS[name].make(size, np.random.default_rng(seed))
