"""Small BTFs for the compression tests: 16x16 texels, built once per session; and the large
synthetic store of the tiled and cluster tests, built once per run."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from once import made_once

from btfquilt.btf import BTF
from btfquilt.directions import ubo2003

from .synthetic import dense_bytes, synthetic_store


@pytest.fixture(scope="session")
def pebbles16(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The built-in pebbles material, 16x16 texels at the 81 x 81 UBO2003 directions, on disk."""
    from btfquilt.sample import sample_material

    out = tmp_path_factory.mktemp("btf") / "pebbles16.btf.zarr"
    sample_material("pebbles", 16, ubo2003(), out=out, progress=False, supersample=1)
    return out


@pytest.fixture(scope="session")
def pebbles16_24(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The same material at 24 x 24 equal-area directions, on disk: for what does not depend
    on the layout of the direction set, at a tenth of the data."""
    from btfquilt.directions import uniform_hemisphere
    from btfquilt.sample import sample_material

    out = tmp_path_factory.mktemp("btf") / "pebbles16-24.btf.zarr"
    sample_material("pebbles", 16, uniform_hemisphere(24), out=out, progress=False, supersample=1)
    return out


@pytest.fixture(scope="session")
def smooth_btf() -> BTF:
    """A synthetic BTF (12x10 texels) whose light dependence is a degree-2 polynomial of the
    light vector, with view-dependent, texel-dependent colours: exactly in SH order 3."""
    rng = np.random.default_rng(7)
    d = ubo2003()
    v = d.vectors
    tex = rng.random((12, 10, 3)) * 0.5 + 0.1
    lx, ly, lz = d.vectors[:, 0], d.vectors[:, 1], d.vectors[:, 2]
    light = np.stack([0.3 + 0.2 * lz, 0.1 * lx * lz, 0.05 * (lx * lx - ly * ly)], axis=1)  # (L, 3)
    view = 1.0 + 0.3 * v[:, 2:3]  # (V, 1)
    data = (
        view[:, None, None, None, :]
        * (light.sum(axis=1)[None, :, None, None, None] * tex[None, None] + 0.02)
    ).astype(np.float32)
    return BTF(data, d, d, "smooth")


#: The edge of :func:`store80`: 81 x 81 x 80 x 80 texels, 504 MB dense as float32.
STORE80 = 80


@pytest.fixture(scope="session")
def store80(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, int]:
    """The synthetic 80 x 80 texel store (:func:`~.synthetic.synthetic_store`) at the 81 x 81
    UBO2003 directions, more than a worker's memory limit of the tiled and cluster tests, and
    its dense size in bytes as float32. Written once in the whole run (once.py: pytest-xdist's
    workers share it); for reading only."""
    path = made_once(tmp_path_factory, "s80.btf.zarr", lambda p: synthetic_store(p, STORE80))
    return path, dense_bytes(STORE80)
