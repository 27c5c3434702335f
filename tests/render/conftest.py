"""Fixtures of the render tests: a patchwork map, the beetle's render materials on it (the GL
context, the beetle, its models and its dense store are the suite's, in tests/conftest.py)."""

import pytest


@pytest.fixture(scope="session")
def qmap():
    """A 32x32 patchwork of 8x8 blocks of the 16x16 sample at seeded offsets: patch boundaries
    and seams everywhere, independent of how the synthesis places patches."""
    import numpy as np

    from btfquilt.quilting_map import QuiltingMap

    rng = np.random.default_rng(3)
    idx = np.empty((32, 32, 2), np.uint16)
    ids = np.empty((32, 32), np.uint32)
    r, c = np.meshgrid(np.arange(8), np.arange(8), indexing="ij")
    for n, (br, bc) in enumerate(np.ndindex(4, 4)):
        r0, c0 = rng.integers(0, 9, 2)
        idx[br * 8 : br * 8 + 8, bc * 8 : bc * 8 + 8] = np.stack([r0 + r, c0 + c], axis=-1)
        ids[br * 8 : br * 8 + 8, bc * 8 : bc * 8 + 8] = n
    return QuiltingMap(idx, ids, {"sample_shape": [16, 16], "patch": 8, "overlap": 0})


@pytest.fixture(scope="session")
def materials(models, qmap, beetle16):
    """The two compressed forms on the map, and the dense sample itself on it."""
    from btfquilt.render.material import RenderMaterial

    out = {p: RenderMaterial.build(m, qmap) for p, m in models.items()}
    out["dense"] = RenderMaterial.dense(beetle16, qmap)
    return out
