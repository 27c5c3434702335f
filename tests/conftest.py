import numpy as np
import pytest

from btfquilt.directions import uniform_hemisphere


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(1234)


@pytest.fixture(scope="session")
def small_dirs():
    """A small direction set for quick BTFs."""
    return uniform_hemisphere(7)


@pytest.fixture(scope="session")
def browser():
    """One headless Chromium for the session, driven by Playwright (see browser.py)."""
    from browser import CHROMIUM, CHROMIUM_ARGS
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p:
        b = p.chromium.launch(executable_path=CHROMIUM, headless=True, args=CHROMIUM_ARGS)
        yield b
        b.close()
