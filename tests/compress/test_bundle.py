import json
import shutil

import numpy as np
import pytest

from btfquilt.btf import open_btf
from btfquilt.compress import compress, load_bundle, preset, save_bundle
from btfquilt.compress.bundle import open_bundle
from btfquilt.errors import BtfquiltError


@pytest.fixture(scope="module")
def bundle(pebbles16, tmp_path_factory):
    btf = open_btf(pebbles16)
    cfg = preset("small").with_(target_ratio=None)
    cfg = cfg.with_(texel_components=12)
    from dataclasses import replace

    model = compress(btf, replace(cfg, target_ratio=None))
    path = tmp_path_factory.mktemp("bundles") / "pebbles.btfc"
    save_bundle(model, path)
    return model, path


def test_round_trip_is_exact(bundle) -> None:
    model, path = bundle
    back = load_bundle(path)
    mapped = np.asarray(back.coefficients).base  # memory-mapped from the bundle, not read in
    assert isinstance(mapped, np.memmap)
    for v in (0, 40, 80):
        np.testing.assert_array_equal(back.reconstruct_view(v), model.reconstruct_view(v))
    man = json.loads((path / "manifest.json").read_text())
    assert man["format"] == "btfquilt-material" and man["version"] == 1
    assert man["arrays"]["coefficients"]["shape"] == [3, 16, 16, 4]  # 12 components, 4 a layer
    assert not any("texture" in a for a in man["arrays"].values())
    assert (path / "coefficients.bin").stat().st_size == 3 * 16 * 16 * 4


def test_loads_texture_descriptors_of_older_writers(bundle, tmp_path) -> None:
    dst = _copy(bundle[1], tmp_path)
    man = json.loads((dst / "manifest.json").read_text())
    man["arrays"]["coefficients"]["texture"] = {
        "target": "TEXTURE_2D_ARRAY", "internal_format": "RGBA8", "width": 16, "height": 16,
        "depth": 3,
    }  # fmt: skip
    (dst / "manifest.json").write_text(json.dumps(man))
    np.testing.assert_array_equal(load_bundle(dst).coefficients, bundle[0].coefficients)


def test_open_bundle_reads_the_manifest_once(bundle, tmp_path) -> None:
    model, path = bundle
    opened = open_bundle(path)
    np.testing.assert_array_equal(opened.model.coefficients, model.coefficients)
    assert opened.extra == {} and opened.quilting_map() is None
    dst = tmp_path / "extra.btfc"
    save_bundle(model, dst, extra={"metrics": {"psnr": 30.0}})
    assert open_bundle(dst).extra == {"metrics": {"psnr": 30.0}}


def test_refuses_overwrite(bundle) -> None:
    model, path = bundle
    with pytest.raises(BtfquiltError, match="already exists"):
        save_bundle(model, path)


def _copy(path, tmp_path):
    dst = tmp_path / "copy.btfc"
    shutil.copytree(path, dst)
    return dst


def test_truncated_file(bundle, tmp_path) -> None:
    dst = _copy(bundle[1], tmp_path)
    f = dst / "components.bin"
    f.write_bytes(f.read_bytes()[:-10])
    with pytest.raises(BtfquiltError, match="truncated"):
        load_bundle(dst)


def test_corrupted_file(bundle, tmp_path) -> None:
    dst = _copy(bundle[1], tmp_path)
    f = dst / "coefficients.bin"
    b = bytearray(f.read_bytes())
    b[100] ^= 0xFF
    f.write_bytes(bytes(b))
    with pytest.raises(BtfquiltError, match="SHA-256"):
        load_bundle(dst)
    load_bundle(dst, verify=False)  # sizes still fine


@pytest.mark.parametrize(
    ("edit", "match"),
    [
        (lambda m: m.update(version=2), "newer"),
        (lambda m: m.update(format="other"), "format"),
        (lambda m: m["arrays"]["mean"].update(file="../../etc/passwd"), "plain file name"),
        (lambda m: m["arrays"]["components"].update(dtype="object"), "dtype"),
        (lambda m: m["config"].update(light_order=99), "light_order"),
        (lambda m: m["arrays"].pop("view_factor"), "view_factor"),
    ],
)
def test_bad_manifest(bundle, tmp_path, edit, match) -> None:
    dst = _copy(bundle[1], tmp_path)
    man = json.loads((dst / "manifest.json").read_text())
    edit(man)
    (dst / "manifest.json").write_text(json.dumps(man))
    with pytest.raises(BtfquiltError, match=match):
        load_bundle(dst)


def test_not_json(bundle, tmp_path) -> None:
    dst = _copy(bundle[1], tmp_path)
    (dst / "manifest.json").write_text("{not json")
    with pytest.raises(BtfquiltError, match="JSON"):
        load_bundle(dst)
