"""Periodic procedural building blocks: every map wraps around, so samples tile and march."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

F64 = NDArray[np.float64]


def noise(
    n: int,
    rng: np.random.Generator,
    scale: float,
    beta: float = 3.0,
    stretch: tuple[float, float] = (1.0, 1.0),
) -> F64:
    """Periodic fractal noise on an n x n grid, zero mean and unit standard deviation.

    Filtered white noise: amplitude (1 + (f * scale)^2)^(-beta / 2) at spatial frequency f
    (cycles per texel), so features are about ``scale`` texels and finer detail falls off with
    ``beta``. ``stretch`` (rows, cols) lengthens the features along an axis (fibres, grooves).
    """
    white = rng.standard_normal((n, n))
    fr = np.fft.fftfreq(n)[:, None] * scale * stretch[0]
    fc = np.fft.rfftfreq(n)[None, :] * scale * stretch[1]
    amp = (1.0 + fr * fr + fc * fc) ** (-beta / 2)
    amp[0, 0] = 0.0
    out = np.fft.irfft2(np.fft.rfft2(white) * amp, s=(n, n))
    return out / (out.std() + 1e-12)


def voronoi(n: int, rng: np.random.Generator, spacing: float) -> tuple[F64, F64, NDArray[np.intp]]:
    """Periodic Voronoi cells about ``spacing`` texels apart (jittered grid of seeds).

    Returns (f1, f2, cell): the distances to the nearest and second nearest seed and the index of
    the nearest, each (n, n). (f2 - f1) / 2 approximates the distance to the cell's border.
    """
    k = max(2, round(n / spacing))
    g = np.stack(np.meshgrid(np.arange(k), np.arange(k), indexing="ij"), -1).reshape(-1, 2) + 0.5
    seeds = (g + rng.uniform(-0.4, 0.4, g.shape)) * (n / k) % n
    from scipy.spatial import cKDTree  # here: listing the materials does not load SciPy

    tree = cKDTree(seeds, boxsize=n)
    pix = np.stack(np.meshgrid(np.arange(n), np.arange(n), indexing="ij"), -1).reshape(-1, 2) + 0.0
    dist, idx = tree.query(pix, k=2)
    return dist[:, 0].reshape(n, n), dist[:, 1].reshape(n, n), idx[:, 0].reshape(n, n)


def bumps(n: int, seeds: F64, radius: float) -> F64:
    """Periodic round bumps of ``radius`` texels centred at ``seeds`` (m, 2) of (row, col):
    a profile in [0, 1] of shape (n, n)."""
    from scipy.spatial import cKDTree

    tree = cKDTree(np.mod(seeds, n), boxsize=n)
    pix = np.stack(np.meshgrid(np.arange(n), np.arange(n), indexing="ij"), -1).reshape(-1, 2) + 0.0
    d, _ = tree.query(pix, k=1)
    x = np.clip(1.0 - (d.reshape(n, n) / radius) ** 2, 0.0, 1.0)
    return x * x


def dots(n: int, rng: np.random.Generator, density: float, radius: float) -> F64:
    """:func:`bumps` at random places, ``density`` of them per texel squared."""
    return bumps(n, rng.uniform(0, n, (max(1, rng.poisson(density * n * n)), 2)), radius)


def smoothstep(e0: float, e1: float, x: F64) -> F64:
    t = np.clip((x - e0) / (e1 - e0), 0.0, 1.0)
    return t * t * (3.0 - 2.0 * t)
