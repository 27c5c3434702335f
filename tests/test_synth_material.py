"""Synthesis of compressed BTFs: equation (1) and metric features, the map, its seams, the
preview, the map inside the material bundle."""

import json

import numpy as np
import pytest
from tolerances import HEMISPHERE_QUADRATURE, TOL, assert_close

from btfquilt.cli import main
from btfquilt.compress import compress, load_bundle, preset, save_bundle
from btfquilt.compress.basis import BASES, Basis
from btfquilt.compress.bundle import attach_quilting_map, load_quilting_map, open_bundle
from btfquilt.directions import ubo2003, uniform_hemisphere
from btfquilt.errors import BtfquiltError
from btfquilt.quilting_map import QuiltingMap, sample_hash
from btfquilt.sample import sample_material
from btfquilt.synth.btf_synthesis import btf_seam_ratio, preview, synthesize
from btfquilt.synth.features import _low_pass, btf_features, metric_features
from btfquilt.synth.quilt import random_tiling


@pytest.fixture(scope="module")
def model():
    """The pebbles material, 32x32 texels at the UBO2003 directions, compressed as the paper."""
    btf = sample_material("pebbles", 32, ubo2003(), supersample=1)
    return compress(btf, preset("paper"), progress=False)


@pytest.mark.parametrize("name", sorted(BASES))
def test_low_pass_is_the_l2_projection_on_the_hemisphere(name, rng):
    basis = Basis(name, 4)
    k = 4
    low = _low_pass(basis, k)
    # An independent quadrature to check against.
    q = uniform_hemisphere(20000).vectors
    y = np.asarray(basis(q))
    # For a function in the span of the first k functions, the features keep its L2 norm.
    x = np.zeros(basis.count)
    x[:k] = rng.normal(size=k)
    norm2 = np.mean((y @ x) ** 2) * 2 * np.pi
    assert abs(np.sum((low @ x) ** 2) - norm2) < HEMISPHERE_QUADRATURE * norm2
    # Higher coefficients only add their overlap with that span: a function orthogonal to it
    # on the hemisphere has no features.
    x = rng.normal(size=basis.count)
    fit = np.linalg.lstsq(y[:, :k], y @ x, rcond=None)[0]
    residual = np.concatenate([-fit, np.zeros(basis.count - k)]) + x
    assert np.linalg.norm(low @ residual) < TOL["low_pass"]["atol"] * np.linalg.norm(low @ x)


def test_low_pass_of_hemispherical_harmonics_is_their_first_coefficients():
    basis = Basis("hsh", 3)
    assert_close(_low_pass(basis, 4), np.eye(4, basis.count), "low_pass")


def test_features_weigh_the_top_view_most(model):
    f = btf_features(model, bands=2, max_theta_deg=30.0, channels=12)
    assert f.features.shape == (32, 32, 12) and f.features.dtype == np.float32
    theta = np.degrees(model.views.theta[f.views])
    assert theta.max() <= 30 + 1e-6 and len(f.views) == 19
    assert f.view_weights[0] == max(f.view_weights) and abs(sum(f.view_weights) - 1) < 1e-5
    assert 0.5 < f.kept_energy <= 1.0
    more = btf_features(model, bands=2, max_theta_deg=30.0, channels=40)
    assert more.kept_energy >= f.kept_energy


def test_synthesized_map_identifies_its_material_and_beats_random(model):
    qm, report = synthesize(model, (96, 96), patch=16, overlap=4, seed=1)
    assert qm.meta["sample_hash"] == sample_hash(np.asarray(model.coefficients))
    assert report["features"]["channels"] == 16 and report["seconds"] > 0
    quilted = btf_seam_ratio(model, qm)
    random = btf_seam_ratio(model, random_tiling((32, 32), (96, 96), 16, 4, seed=1))
    assert quilted < 0.8 * random


def test_preview_shows_three_rows_of_renders(model):
    qm, _ = synthesize(model, (64, 64), patch=16, overlap=4, seed=0)
    img = np.asarray(preview(model, qm))
    assert img.shape[0] >= 3 * 64 and img.shape[1] >= 3 * 64
    assert np.any(np.all(img == [255, 40, 40], axis=-1))  # the seams are drawn
    assert img.std() > 10


def test_metric_features_measure_what_the_seam_ratio_measures(model, rng):
    f = metric_features(model, channels=24)
    assert f.features.shape == (32, 32, 24) and 0.5 < f.kept_energy <= 1.0
    # Squared distances between texels: those of the reconstructed view/light samples (before
    # the clamp at zero), up to the discarded principal axes.
    values = np.concatenate(
        [model.reconstruct_view(v).transpose(1, 2, 0, 3).reshape(32 * 32, -1) for v in range(81)],
        axis=1,
    ).astype(np.float64)
    a, b = rng.integers(0, 32 * 32, (2, 500))
    truth = np.sum((values[a] - values[b]) ** 2, axis=1)
    x = f.features.reshape(32 * 32, -1).astype(np.float64)
    approx = np.sum((x[a] - x[b]) ** 2, axis=1)
    assert np.corrcoef(truth, approx)[0, 1] > 0.98
    assert np.all(approx <= truth * 1.05 + 1e-6)  # a projection only shortens distances
    again = metric_features(model, channels=24)
    assert again.features.tobytes() == f.features.tobytes()  # seeded: the same every run


def test_paper_features_remain_available(model):
    _, report = synthesize(model, (48, 48), patch=16, seed=0, features="paper")
    assert report["features"]["kind"] == "paper" and report["features"]["views"] == 19
    with pytest.raises(BtfquiltError, match="features"):
        synthesize(model, (48, 48), patch=16, features="rgb")


@pytest.fixture()
def bundle(model, tmp_path):
    return save_bundle(model, tmp_path / "pebbles.btfc")


def test_quilting_map_round_trips_through_the_bundle(model, bundle):
    assert load_quilting_map(bundle) is None
    qm, _ = synthesize(model, (40, 56), patch=16, seed=3)
    file = attach_quilting_map(bundle, qm)
    assert file == bundle / "quilting_map.bin" and file.stat().st_size == 40 * 56 * 2 * 2
    entry = json.loads((bundle / "manifest.json").read_text())["quilting_map"]
    assert entry["shape"] == [40, 56, 2] and entry["size"] == [40, 56]
    assert entry["sample_size"] == [32, 32] and entry["dtype"] == "uint16"
    assert "texture" not in entry
    assert entry["sample_hash"] == qm.meta["sample_hash"]
    assert {k: entry[k] for k in ("patch", "overlap", "seed", "rule", "tileable")} == {
        "patch": 16, "overlap": qm.meta["overlap"], "seed": 3, "rule": "seam", "tileable": False,
    }  # fmt: skip
    # Row then column, little-endian uint16: what the shader reads.
    raw = np.frombuffer(file.read_bytes(), dtype="<u2").reshape(40, 56, 2)
    np.testing.assert_array_equal(raw, qm.indices)
    back = load_quilting_map(bundle)
    assert back is not None and back.size == (40, 56)
    np.testing.assert_array_equal(back.indices, qm.indices)
    opened = open_bundle(bundle).quilting_map()
    assert opened is not None and opened.meta == back.meta
    np.testing.assert_array_equal(opened.indices, qm.indices)
    assert back.meta["sample_hash"] == qm.meta["sample_hash"] and back.meta["patch"] == 16
    load_bundle(bundle)  # the material itself still loads


def test_bundle_refuses_a_second_map_without_force(model, bundle):
    first, _ = synthesize(model, (40, 40), patch=16, seed=0)
    attach_quilting_map(bundle, first)
    second, _ = synthesize(model, (48, 48), patch=16, seed=1)
    with pytest.raises(BtfquiltError, match="already holds"):
        attach_quilting_map(bundle, second)
    back = load_quilting_map(bundle)
    assert back is not None and back.size == (40, 40)  # untouched
    attach_quilting_map(bundle, second, force=True)
    back = load_quilting_map(bundle)
    assert back is not None and back.size == (48, 48)
    assert not list(bundle.parent.glob(".*tmp"))  # no temporary left behind


def test_bundle_refuses_a_map_of_another_sample(model, bundle):
    qm, _ = synthesize(model, (40, 40), patch=16, seed=0)
    other = QuiltingMap(qm.indices, qm.patch_ids, {**qm.meta, "sample_hash": "0" * 16})
    with pytest.raises(BtfquiltError, match="sample_hash"):
        attach_quilting_map(bundle, other)
    small = random_tiling((20, 20), (40, 40), 16, 4)
    with pytest.raises(BtfquiltError, match="sample_size"):
        attach_quilting_map(bundle, small)
    assert load_quilting_map(bundle) is None and not (bundle / "quilting_map.bin").exists()
    # A map whose recorded sample is not the bundle's, or whose file changed, is refused on load.
    attach_quilting_map(bundle, qm)
    path = bundle / "manifest.json"
    man = json.loads(path.read_text())
    man["quilting_map"]["sample_hash"] = "0" * 16
    path.write_text(json.dumps(man))
    with pytest.raises(BtfquiltError, match="sample_hash"):
        load_quilting_map(bundle)
    attach_quilting_map(bundle, qm, force=True)
    data = bytearray((bundle / "quilting_map.bin").read_bytes())
    data[0] ^= 1
    (bundle / "quilting_map.bin").write_bytes(bytes(data))
    with pytest.raises(BtfquiltError, match="SHA-256"):
        load_quilting_map(bundle)


def test_synthesize_cli_writes_into_the_bundle(bundle, capsys):
    args = ["synthesize", str(bundle), "--size", "40", "--patch", "16"]
    assert main([*args, "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["output"].endswith("quilting_map.bin") and summary["in_bundle"]
    assert summary["seam_ratio"] < summary["seam_ratio_random"]
    qm = load_quilting_map(bundle)
    assert qm is not None and qm.size == (40, 40)
    assert main(args) == 2 and "already holds" in capsys.readouterr().err
    assert main([*args, "--size", "48", "--force"]) == 0
    qm = load_quilting_map(bundle)
    assert qm is not None and qm.size == (48, 48)
    assert main(["synthesize", str(bundle)]) == 2 and "-o NAME.qmap.npz" in capsys.readouterr().err
