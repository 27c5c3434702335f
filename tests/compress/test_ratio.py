"""One compression ratio: ``compress --json``, the bundle's arrays, the viewer's information and
the rate-distortion points give the same number for one bundle, and it is stated where shown."""

from __future__ import annotations

import contextlib
import io
import json
import shutil

import numpy as np
import pytest

from btfquilt.cli import main
from btfquilt.compress.bundle import attach_quilting_map, open_bundle
from btfquilt.compress.config import RATIO_DEFINITION, compression_ratio, payload_bytes


@pytest.fixture(scope="module")
def compressed(dense_store, tmp_path_factory):
    """The beetle's store compressed by the command line with ``balanced``, and its report."""
    out = tmp_path_factory.mktemp("ratio") / "b.btfc"
    return out, _compress(dense_store, out, "balanced")


def _compress(store, out, preset):
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        code = main(["compress", str(store), "-o", str(out), "--preset", preset, "--no-holdout",
                     "--json"])  # fmt: skip
    assert code == 0
    return json.loads(buf.getvalue())


def test_the_ratio_is_dense_8bit_bytes_over_the_arrays_of_the_bundle(compressed):
    bundle, report = compressed
    opened = open_bundle(bundle)
    arrays = sum(a["byte_length"] for a in opened.manifest["arrays"].values())
    shape = report["shape"]
    assert report["payload_bytes"] == arrays == payload_bytes(opened.model.config, shape)
    assert report["input_bytes_dense_8bit"] == int(np.prod(shape))
    assert report["ratio"] == compression_ratio(shape, arrays)
    assert report["ratio"] == round(int(np.prod(shape)) / arrays, 2)
    assert report["ratio_definition"] == RATIO_DEFINITION
    assert report["output_bytes"] > arrays  # the folder holds the manifest besides


def test_the_viewer_shows_the_same_ratio_with_a_map_in_the_bundle(compressed, tmp_path):
    from btfquilt.synth.btf_synthesis import synthesize
    from btfquilt.viewer.site import load_inputs

    bundle, report = compressed
    copy = tmp_path / "b.btfc"
    shutil.copytree(bundle, copy)
    model = open_bundle(copy).model
    qm, _ = synthesize(model, (32, 32), patch=8, overlap=2, seed=1, progress=False)
    attach_quilting_map(copy, qm, model=model)
    info = load_inputs(copy, dense=False).info
    assert info["ratio"] == report["ratio"]
    assert info["payload_bytes"] == report["payload_bytes"]
    assert info["ratio_definition"] == RATIO_DEFINITION


def test_a_rate_distortion_preset_point_is_the_bundle_s_ratio(beetle16, compressed):
    from btfquilt.compress.evaluate import rate_distortion

    _, report = compressed
    points, _ = rate_distortion(
        beetle16, orders=(2,), budgets=(), ratios=(), view_components=(2,), presets=("balanced",),
        progress=False,
    )  # fmt: skip
    (point,) = [p for p in points if p["method"] == "preset balanced"]
    assert point["ratio"] == report["ratio"]


def test_compress_help_states_the_definition(capsys):
    with pytest.raises(SystemExit):
        main(["compress", "--help"])
    assert RATIO_DEFINITION in " ".join(capsys.readouterr().out.split())
