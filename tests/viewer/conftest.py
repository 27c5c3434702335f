"""Fixtures of the viewer tests: one small material (bundle + Quilting Map) and its render
package, one viewer server, one headless Chromium (Debian's, through Playwright) and one page,
all for the session."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from .kit import PSNR, Page, open_page


@dataclass
class Material:
    bundle: Path
    qmap_path: Path
    model: Any
    qmap: Any
    btf: Any  # the dense sample
    dense: Path  # its store


@pytest.fixture(scope="session")
def material(beetle16, models, dense_store, tmp_path_factory) -> Material:
    """The built-in beetle, 16x16 texels at the UBO2003 directions (the dense store),
    compressed with ``balanced`` (texel PCA) into a bundle, and a tileable 32x32 Quilting Map
    of 8x8 patches."""
    from btfquilt.compress import save_bundle
    from btfquilt.synth.btf_synthesis import synthesize

    out = tmp_path_factory.mktemp("material")
    btf, model = beetle16, models["balanced"]
    metrics = {"psnr": PSNR, "input_bytes_dense_8bit": int(np.prod(btf.shape))}
    save_bundle(model, out / "beetle.btfc", extra={"metrics": metrics})
    qm, _ = synthesize(model, (32, 32), patch=8, overlap=2, seed=3, tileable=True)
    qm.save(out / "beetle.qmap.npz")
    return Material(out / "beetle.btfc", out / "beetle.qmap.npz", model, qm, btf, dense_store)


@pytest.fixture(scope="session")
def package(material, tmp_path_factory) -> Path:
    from btfquilt.viewer.site import load_inputs, write_package_of

    out = tmp_path_factory.mktemp("package")
    write_package_of(out, load_inputs(material.bundle, material.qmap_path, dense=material.dense))
    return out


@pytest.fixture(scope="session")
def server(package):
    from btfquilt.viewer.server import ViewerServer

    with ViewerServer(package).start() as s:
        yield s


@pytest.fixture(scope="session")
def viewer(browser, server) -> Page:
    """The viewer page on the session's server (tests set the state they need)."""
    p = open_page(browser, server.url)
    yield p
    p.page.context.close()
