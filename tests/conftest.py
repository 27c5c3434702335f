"""Fixtures shared by the whole suite: materials sampled and compressed once a run, one GL
context and one browser; and numba's compiled kernels loaded before the first test."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest
from kernels import load_cached_kernels

from btfquilt.directions import uniform_hemisphere

# The threads of numba's parallel kernels (OpenMP) sleep while they wait for work instead of
# spinning: the suite runs a process per core (pytest-xdist), each with its threads, and
# spinning ones would take the cores the others need.
os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")


def _one_blas_thread() -> None:
    """One BLAS thread in this worker and in the commands its tests start (OPENBLAS_NUM_THREADS,
    unless set already). NumPy's OpenBLAS threads every call above a small size; with every core
    taken by a worker of the suite, each such call waits until its whole thread team is scheduled
    (see btfquilt._blas), which made in-process compression tests take twice as long."""
    from threadpoolctl import ThreadpoolController

    threads = int(os.environ.setdefault("OPENBLAS_NUM_THREADS", "1"))
    ThreadpoolController().limit(limits=threads, user_api="blas")  # NumPy is loaded already


def pytest_sessionstart(session: pytest.Session) -> None:
    """Load btfquilt's compiled kernels from numba's cache in each process that runs tests (not
    in pytest-xdist's controller, which runs none), so that no one test is billed for it; in
    pytest-xdist's workers, one BLAS thread each."""
    config = session.config
    if not hasattr(config, "workerinput") and config.getoption("numprocesses", None):
        return
    if hasattr(config, "workerinput"):
        _one_blas_thread()
    load_cached_kernels()


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    """The slow tests first: pytest-xdist hands out files in this order, so the worker that takes
    a slow one is not the last to finish."""
    items.sort(key=lambda item: item.get_closest_marker("slow") is None)


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(1234)


@pytest.fixture(scope="session")
def small_dirs():
    """A small direction set for quick BTFs."""
    return uniform_hemisphere(7)


# -- materials, made once a run -------------------------------------------------------------------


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
def dense_store(beetle16, tmp_path_factory):
    """The beetle's dense sample as a store, ``beetle.btf.zarr``."""
    return beetle16.save(tmp_path_factory.mktemp("dense") / "beetle.btf.zarr")


def _cli(*args: object) -> None:
    from btfquilt.cli import main

    assert main([str(a) for a in args]) == 0, args


#: The command line's sample of pebbles at 24 x 24 equal-area directions, without supersampling.
PEBBLES = ["sample", "--material", "pebbles", "--directions", "uniform-24", "--supersample", "1"]


@pytest.fixture(scope="session")
def pebbles8_store(tmp_path_factory) -> Path:
    """Pebbles, 8x8 texels at 24 x 24 directions, sampled by the command line: ``S.btf.zarr``
    (tests that change it work on a copy)."""
    path = tmp_path_factory.mktemp("pebbles8") / "S.btf.zarr"
    _cli(*PEBBLES, "--size", "8", "-o", path)
    return path


@pytest.fixture(scope="session")
def pebbles16_paper(tmp_path_factory) -> Path:
    """A folder made by the command line: ``S.btf.zarr`` (pebbles, 16x16 texels at 24 x 24
    directions) and ``v.btfc`` (compressed with the paper's preset, no held-out lights); tests
    copy what they use."""
    d = tmp_path_factory.mktemp("pebbles16")
    _cli(*PEBBLES, "--size", "16", "-o", d / "S.btf.zarr")
    _cli("compress", d / "S.btf.zarr", "-o", d / "v.btfc", "--preset", "paper", "--no-holdout")
    return d


# -- headless GL and browser ------------------------------------------------------------------


@pytest.fixture(scope="session")
def gl_ctx():
    """The shared standalone OpenGL context (EGL; Mesa llvmpipe without a GPU). Every test that
    uses it, directly or through a fixture, must leave its error flag clear."""
    from btfquilt.render.context import shared_context

    return shared_context()


@pytest.fixture(autouse=True)
def _gl_error_flag_clear(request: pytest.FixtureRequest):
    """Around every test that uses the shared GL context: no error recorded before or after."""
    if "gl_ctx" not in request.fixturenames:
        yield
        return
    ctx = request.getfixturevalue("gl_ctx")
    assert ctx.error == "GL_NO_ERROR", "an OpenGL error before the test (left by a fixture)"
    yield
    assert ctx.error == "GL_NO_ERROR", "an OpenGL error left by the test"


@pytest.fixture(scope="session")
def browser():
    """One headless Chromium for the session, driven by Playwright (see browser.py)."""
    from browser import CHROMIUM, CHROMIUM_ARGS
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p:
        b = p.chromium.launch(executable_path=CHROMIUM, headless=True, args=CHROMIUM_ARGS)
        yield b
        b.close()
