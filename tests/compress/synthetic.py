"""Synthetic stores for the tiled and cluster tests."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from btfquilt.btf import BTFWriter
from btfquilt.directions import ubo2003


def dense_bytes(size: int) -> int:
    """The dense size in bytes, as float32, of a size x size texel BTF at 81 x 81 directions."""
    return 81 * 81 * size * size * 3 * 4


def synthetic_store(path: Path, size: int) -> int:
    """A size x size texel BTF at the 81 x 81 UBO2003 directions (a cosine lobe per texel,
    view-dependent tint); returns its dense size in bytes as float32."""
    rng = np.random.default_rng(7)
    dirs = ubo2003()
    normal = rng.normal(0, 0.3, (size, size, 2))
    n = np.concatenate([normal, np.ones((size, size, 1))], axis=-1)
    n /= np.linalg.norm(n, axis=-1, keepdims=True)
    albedo = rng.uniform(0.1, 0.8, (size, size, 3))
    cos = np.clip(np.einsum("lc,hwc->lhw", dirs.vectors, n), 0, None)  # (L, H, W)
    with BTFWriter(path, dirs, dirs, (size, size)) as w:
        for v, d in enumerate(dirs.vectors):
            tint = np.array([1.0, 0.8 + 0.2 * d[2], 0.6 + 0.4 * d[2]])
            w.write_view(v, (cos[..., None] * albedo * tint).astype(np.float32))
    return dense_bytes(size)
