"""Fixtures of the render tests: one headless GL context (EGL) for the session."""

import pytest

from btfquilt.render.context import shared_context


@pytest.fixture(scope="session")
def gl_ctx():
    """The shared standalone OpenGL context (EGL; Mesa llvmpipe without a GPU)."""
    return shared_context()


@pytest.fixture(scope="session")
def beetle16():
    """The built-in beetle, 16x16 texels at the 81 x 81 UBO2003 directions (dense, in memory)."""
    from btfquilt.directions import ubo2003
    from btfquilt.sample import sample_material

    return sample_material("beetle", 16, ubo2003(), progress=False, supersample=1)


@pytest.fixture(scope="session")
def models(beetle16):
    """The beetle compressed with the paper's preset (per view sample) and ``balanced``
    (texel PCA): the two decode forms of the shaders."""
    from btfquilt.compress import compress, preset

    return {p: compress(beetle16, preset(p), progress=False) for p in ("paper", "balanced")}


@pytest.fixture(scope="session")
def qmap():
    """A 32x32 patchwork of 8x8 blocks of the 16x16 sample at seeded offsets: patch boundaries
    and seams everywhere, independent of how the synthesis places patches."""
    import numpy as np

    from btfquilt.synth.quilting_map import QuiltingMap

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


@pytest.fixture(scope="session")
def dense_store(beetle16, tmp_path_factory):
    """The beetle's dense sample as a store, ``beetle.btf.zarr``."""
    return beetle16.save(tmp_path_factory.mktemp("dense") / "beetle.btf.zarr")
