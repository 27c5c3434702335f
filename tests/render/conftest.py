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
def qmap(models):
    """A tileable 32x32 Quilting Map of the sample with 8x8 patches."""
    from btfquilt.synth.material import synthesize

    qm, _ = synthesize(models["balanced"], (32, 32), patch=8, overlap=2, seed=3, tileable=True)
    return qm


@pytest.fixture(scope="session")
def materials(models, qmap):
    from btfquilt.render.material import RenderMaterial

    return {p: RenderMaterial.build(m, qmap) for p, m in models.items()}
