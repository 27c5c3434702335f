"""The UBO2014 direction set (151 views x 151 lights) end to end: sample, import of a DFMF file,
compress, synthesize, render.

151 is over 9 lights and not a multiple of 9, the light count per inner chunk: a layout change
that breaks such stores (zarr's sharding validation once did) fails here. Kept small (8x8
texels); the stores are made once for the module.
"""

from __future__ import annotations

import importlib.util
import json
import sys
from pathlib import Path

import numpy as np
import pytest
from PIL import Image
from tolerances import assert_close

from btfquilt.btf import LIGHT_CHUNK, has_checksums, open_btf
from btfquilt.cli import main
from btfquilt.directions import ubo2014

pytestmark = pytest.mark.slow

N = 151
SIZE = 8
RANK = 8  # of the DFMF file's factors


def _iowriters():
    """tests/io/iowriters.py (its folder is not a package; "io" is the standard library's)."""
    if "iowriters" in sys.modules:
        return sys.modules["iowriters"]
    spec = importlib.util.spec_from_file_location(
        "iowriters", Path(__file__).parent / "io" / "iowriters.py"
    )
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules["iowriters"] = module
    spec.loader.exec_module(module)
    return module


def cli(capsys, *args) -> dict:
    code = main([*map(str, args), "--json"])
    out, err = capsys.readouterr()
    assert code == 0, err
    return json.loads(out)


@pytest.fixture(scope="module")
def folder(tmp_path_factory) -> Path:
    return tmp_path_factory.mktemp("ubo2014")


@pytest.fixture(scope="module")
def sampled(folder) -> Path:
    path = folder / "P.btf.zarr"
    argv = ["sample", "--material", "pebbles", "--size", str(SIZE), "--directions", "ubo2014"]
    assert main([*argv, "--supersample", "1", "-o", str(path)]) == 0
    return path


@pytest.fixture(scope="module")
def dfmf(sampled, folder) -> tuple[Path, np.ndarray]:
    """A DFMF file (Bonn's UBO2014 .btf) of the sample's values at rank 8, and those values."""
    w = _iowriters()
    values = open_btf(sampled).read().astype(np.float64)
    u, sxv = w.factor_svd(values, RANK)
    d = ubo2014()
    angles = np.stack([d.theta, d.phi], axis=1)
    path = folder / "pebbles.btf"
    path.write_bytes(w.ubo2014_bytes(angles, angles, SIZE, SIZE, u, sxv))
    # What the file holds: the rank-8 product, back in row 0 at the top.
    flat = np.stack([u[c] @ sxv[c].T for c in range(3)], axis=-1)
    return path, flat.reshape(N, N, SIZE, SIZE, 3)[:, :, ::-1]


@pytest.fixture(scope="module")
def imported(dfmf, folder) -> Path:
    path = folder / "I.btf.zarr"
    code = main(["import", str(dfmf[0]), "-o", str(path)])
    assert code == 0
    return path


def test_sampling_stores_151_lights_a_shard_a_view(capsys, sampled):
    btf = open_btf(sampled)
    assert btf.shape == (N, N, SIZE, SIZE, 3)
    assert btf.views.name == btf.lights.name == "ubo2014"
    assert btf.views == ubo2014() and btf.lights == ubo2014()
    assert tuple(btf.data.chunks) == (1, LIGHT_CHUNK, SIZE, SIZE, 3)
    assert tuple(btf.data.shards) == (1, 153, SIZE, SIZE, 3)  # 151 rounded up to 17 x 9
    assert has_checksums(btf)
    assert sorted(int(p.name) for p in (sampled / "data" / "c").iterdir()) == list(range(N))
    assert np.all(btf.view(N - 1)[N - 1] >= 0)  # the last light of the last view reads
    report = cli(capsys, "info", "--verify", sampled)
    assert report["shards"] == N and report["verdict"].startswith("ok:")


def test_a_dfmf_file_with_151_directions_imports(capsys, dfmf, imported):
    btf = open_btf(imported)
    assert btf.shape == (N, N, SIZE, SIZE, 3)
    assert btf.views == ubo2014() and btf.lights == ubo2014()
    assert btf.views.name == "ubo2014"
    assert btf.provenance["format"] == "ubo2014"
    got, expected = btf.read(), dfmf[1]
    scale = float(np.abs(expected).max())
    assert_close(got, expected, "dfmf_float16", scale=scale)
    assert got.std() > 0.01 * scale


def test_both_compress_and_the_import_synthesizes_and_renders(capsys, sampled, imported, folder):
    paper = folder / "P.btfc"
    report = cli(capsys, "compress", sampled, "-o", paper, "--preset", "paper", "--no-holdout")
    assert report["shape"] == [N, N, SIZE, SIZE, 3] and report["psnr"] > 25

    bundle = folder / "I.btfc"
    report = cli(capsys, "compress", imported, "-o", bundle)  # balanced, held-out lights too
    assert report["shape"] == [N, N, SIZE, SIZE, 3]
    assert report["psnr"] > 20 and report["heldout_lights"] > 0

    report = cli(capsys, "synthesize", bundle, "--size", "16", "--patch", "8")
    assert report["size"] == [16, 16] and report["features"]["views"] == N

    png = folder / "I.png"
    report = cli(capsys, "render", bundle, "-o", png, "--size", "48x32")
    assert report["material"]["output"] == [16, 16]
    img = np.asarray(Image.open(png))
    assert img.shape == (32, 48, 3) and img.std() > 2
