"""UBO2014 .btf files: values, orientation, colour models, header variants, crops, bad input."""

from __future__ import annotations

import struct
from pathlib import Path

import numpy as np
import pytest
from iowriters import (
    RGB_TO_YUV,
    SMALL_DIRS,
    factor_exact,
    factor_svd,
    radians,
    ubo2014_bytes,
)
from tolerances import assert_close

from btfquilt import io as bio
from btfquilt.directions import ubo2014
from btfquilt.errors import BtfquiltError
from btfquilt.io.ubo2014 import open_ubo2014

NV = NL = len(SMALL_DIRS)
H, W = 6, 5


@pytest.fixture
def linear(rng: np.random.Generator) -> np.ndarray:
    """Linear RGB (V, L, H, W, 3), the top row marked by a large red value."""
    a = rng.uniform(0.02, 0.9, size=(NV, NL, H, W, 3))
    a[:, :, 0, :, 0] = 2.0
    return a


def write(path: Path, linear: np.ndarray, **kw: object) -> Path:
    u, sxv = factor_exact(linear)
    path.write_bytes(ubo2014_bytes(radians(SMALL_DIRS), radians(SMALL_DIRS), W, H, u, sxv, **kw))
    return path


def test_round_trip_values_and_orientation(tmp_path: Path, linear: np.ndarray) -> None:
    btf = open_ubo2014(write(tmp_path / "m.btf", linear))
    assert btf.is_lazy and btf.shape == (NV, NL, H, W, 3)
    got = btf.read()
    assert_close(got, linear, "float32")
    assert_close(got[:, :, 0, :, 0], 2.0, "float32")  # the top row stays on top
    assert np.all(got[:, :, 1:, :, 0] < 1.0)
    theta, phi = btf.views.degrees()
    assert_close(theta, [0.0, 30.0, 30.0, 30.0], "angles_deg")
    assert_close(phi, [0.0, 0.0, 120.0, 240.0], "angles_deg")
    assert btf.lights == btf.views
    assert btf.provenance["format"] == "ubo2014"
    assert btf.name == "m"


def test_light_index_is_view_times_lights_plus_light(tmp_path: Path) -> None:
    """U's row for (view v, light l) is v * L + l: each image gets a distinct constant."""
    vals = np.arange(NV * NL, dtype=float).reshape(NV, NL)
    img = np.broadcast_to(vals[:, :, None, None, None], (NV, NL, H, W, 3)).copy()
    btf = open_ubo2014(write(tmp_path / "m.btf", img))
    for v in range(NV):
        for n in range(NL):
            assert_close(btf.read(v, n)[0, 0, 0], v * NL + n, "float32")


@pytest.mark.parametrize("scalar", [2, 4, 8])
def test_truncated_svd_in_each_scalar_size(tmp_path: Path, rng, scalar: int) -> None:
    low = rng.uniform(0.1, 1.0, (NV * NL, 3)) @ rng.uniform(0.1, 1.0, (3, H * W))  # rank 3
    img = np.stack([low.reshape(NV, NL, H, W)] * 3, axis=-1) / 3
    u, sxv = factor_svd(img, k=3)
    p = tmp_path / "m.btf"
    p.write_bytes(
        ubo2014_bytes(radians(SMALL_DIRS), radians(SMALL_DIRS), W, H, u, sxv, scalar=scalar)
    )
    assert_close(open_ubo2014(p).read(), img, "dfmf_half" if scalar == 2 else "dfmf")


def _encode(rgb: np.ndarray, model: int, mean=None, matrix=None) -> np.ndarray:
    """Channel values of linear ``rgb`` (..., 3) in a colour model, from its definition."""
    eps = 1e-5
    yuv = rgb @ RGB_TO_YUV.T
    if model == 0:
        return rgb
    if model == 1:
        return yuv
    if model == 3:  # rgb = c @ M + mean
        return (rgb - mean) @ np.linalg.inv(matrix)
    if model == 4:  # YCoCg
        r, g, b = rgb[..., 0], rgb[..., 1], rgb[..., 2]
        return np.stack([r / 4 + g / 2 + b / 4, (r - b) / 2, -r / 4 + g / 2 - b / 4], axis=-1)
    y = yuv[..., 0]
    if model == 9:
        return np.stack([np.log(y + eps), yuv[..., 1], yuv[..., 2]], axis=-1)
    if model == 10:
        lu = np.sign(yuv[..., 1:]) * (np.log(np.abs(yuv[..., 1:])) - np.log(eps))
        return np.concatenate([np.log(y + eps)[..., None], lu], axis=-1)
    if model == 11:
        return np.stack([np.log(y + eps), yuv[..., 1] / (y + eps), yuv[..., 2] / (y + eps)], -1)
    if model == 12:
        return np.log(rgb + eps)
    raise ValueError(model)


@pytest.mark.parametrize("model", [0, 1, 3, 4, 9, 10, 11, 12])
def test_colour_models(tmp_path: Path, rng, linear: np.ndarray, model: int) -> None:
    mean = np.array([0.1, 0.2, 0.05])
    matrix = np.array([[0.9, 0.1, 0.0], [0.05, 1.1, 0.1], [0.0, -0.1, 0.8]])
    chans = _encode(linear, model, mean, matrix)
    btf = open_ubo2014(
        write(tmp_path / "m.btf", chans, color_model=model, mean=mean, matrix=matrix)
    )
    # BT.601's forward matrix and btflib's 5-digit inverse agree to about 1e-4.
    assert_close(btf.read(), linear, "bt601")


@pytest.mark.parametrize("model", [9, 11, 12])
def test_log_models_in_the_dark(tmp_path: Path, rng, model: int) -> None:
    """Near black the offset of the logarithm (1e-5) matters: U = (U/Y) * (Y + eps)."""
    dark = rng.uniform(1e-5, 1e-4, size=(NV, NL, H, W, 3))
    btf = open_ubo2014(write(tmp_path / "d.btf", _encode(dark, model), color_model=model))
    assert_close(btf.read(), dark, "log_dark")


def test_cosine_multiplied_in_when_not_in_the_file(tmp_path: Path, linear: np.ndarray) -> None:
    btf = open_ubo2014(write(tmp_path / "m.btf", linear, cosine=0))
    cos = np.cos(np.radians([t for t, _ in SMALL_DIRS]))
    assert_close(btf.read(), linear * cos[None, :, None, None, None], "float32")
    assert btf.provenance["cosine"] == "multiplied in on import"


@pytest.mark.parametrize("version", [1, 2, 3, 4])
def test_header_versions(tmp_path: Path, linear: np.ndarray, version: int) -> None:
    btf = open_ubo2014(write(tmp_path / "m.btf", linear, version=version))
    cos = np.cos(np.radians([0, 30, 30, 30]))[None, :, None, None, None]
    expect = linear if version > 1 else linear * cos  # version 1 has no flag: cosine not in
    assert_close(btf.read(), expect, "float32")


def test_later_header_version_skips_unknown_fields(tmp_path: Path, linear: np.ndarray) -> None:
    p = write(tmp_path / "m.btf", linear, version=5, later_fields=b"\x07" * 12)
    assert_close(open_ubo2014(p).read(), linear, "float32")


def test_rotations_and_no_r_signature(tmp_path: Path, linear: np.ndarray) -> None:
    rot = np.stack([np.eye(3)] * 5)
    a = open_ubo2014(write(tmp_path / "a.btf", linear, rotations=rot))
    b = open_ubo2014(write(tmp_path / "b.btf", linear, r_signature=False))
    np.testing.assert_array_equal(a.read(), b.read())
    assert a.provenance["rotations"] == 5 and b.provenance["signature"] == "!DFMF08FC"


def test_transposed_layout(tmp_path: Path, linear: np.ndarray) -> None:
    """btflib also reads U as pixels and S*V^T as directions."""
    u, sxv = factor_exact(linear)
    p = tmp_path / "t.btf"
    p.write_bytes(ubo2014_bytes(radians(SMALL_DIRS), radians(SMALL_DIRS), W, H, sxv, u))
    assert_close(open_ubo2014(p).read(), linear, "float32")


def test_ubo2014_direction_set_is_named(tmp_path: Path) -> None:
    d = ubo2014()
    angles = np.stack([d.theta, d.phi], axis=1)
    img = np.full((151, 1, 1, 2, 3), 0.5)
    u, sxv = factor_exact(img)
    p = tmp_path / "n.btf"
    p.write_bytes(ubo2014_bytes(angles, angles[:1], 2, 1, u, sxv))
    btf = open_ubo2014(p)
    assert btf.views.name == "ubo2014" and btf.views == d and len(btf.lights) == 1


def test_crop_reads_only_the_cropped_texels(tmp_path: Path, linear: np.ndarray) -> None:
    """Texels outside the crop hold NaN factors: reading them would fail."""
    u, sxv = factor_exact(linear)
    rows, cols = slice(1, 4), slice(2, 5)
    mask = np.ones((H, W), bool)
    mask[rows, cols] = False
    outside = mask[::-1].ravel()  # file pixels are bottom row first
    for s in sxv:
        s[outside] = np.nan
    p = tmp_path / "c.btf"
    p.write_bytes(ubo2014_bytes(radians(SMALL_DIRS), radians(SMALL_DIRS), W, H, u, sxv))
    btf = bio.crop(open_ubo2014(p), (1, 4, 2, 5))
    assert_close(btf.read(), linear[:, :, rows, cols], "float32")
    with pytest.raises(BtfquiltError, match="non-finite"):
        open_ubo2014(p).read(0, 0)


def test_lazy_indexing_matches_numpy(tmp_path: Path, linear: np.ndarray) -> None:
    data = open_ubo2014(write(tmp_path / "m.btf", linear)).data
    ref = linear.astype(np.float32)
    for key in [
        (1, 2),
        (slice(None), 3, slice(1, 5, 2), -1),
        ([0, 3], slice(1, 3), slice(0, 2), slice(None, None, -1), 1),
        (Ellipsis, 2),
        (2, Ellipsis, slice(0, 1)),
    ]:
        assert_close(data[key], ref[key], "float32")


# -- bad input ------------------------------------------------------------------------------------


def _good(tmp_path: Path, linear: np.ndarray, **kw: object) -> bytes:
    return write(tmp_path / "good.btf", linear, **kw).read_bytes()


def _fails(tmp_path: Path, data: bytes, match: str) -> BtfquiltError:
    p = tmp_path / "bad.btf"
    p.write_bytes(data)
    with pytest.raises(BtfquiltError, match=match) as e:
        open_ubo2014(p).read()
    assert str(p) in str(e.value)
    return e.value


def test_wrong_magic(tmp_path: Path, linear: np.ndarray) -> None:
    _fails(tmp_path, b"!XFMF08FCR" + _good(tmp_path, linear)[10:], "wrong magic")
    _fails(tmp_path, b"!FMF12FCER" + b"\0" * 64, "FMF")


@pytest.mark.parametrize("keep", [0.02, 0.3, 0.6, 0.999])
def test_truncated(tmp_path: Path, linear: np.ndarray, keep: float) -> None:
    data = _good(tmp_path, linear)
    _fails(tmp_path, data[: int(len(data) * keep)], "truncated")


def test_trailing_bytes(tmp_path: Path, linear: np.ndarray) -> None:
    _fails(tmp_path, _good(tmp_path, linear) + b"\0" * 8, "after the last matrix")


def test_header_size_mismatch(tmp_path: Path, linear: np.ndarray) -> None:
    e = _fails(tmp_path, _good(tmp_path, linear, size_delta=4), "header says it is")
    assert e.field == "header.size"


def test_view_light_count_mismatch(tmp_path: Path, linear: np.ndarray) -> None:
    u, sxv = factor_exact(linear)
    ll = [radians(SMALL_DIRS)] * (NV - 1) + [radians(SMALL_DIRS[:3])]
    data = ubo2014_bytes(radians(SMALL_DIRS), radians(SMALL_DIRS), W, H, u, sxv, light_lists=ll)
    _fails(tmp_path, data, "view 3 has 3 lights but view 0 has 4")
    other = radians(SMALL_DIRS) + 0.01
    ll = [radians(SMALL_DIRS)] * (NV - 1) + [other]
    data = ubo2014_bytes(radians(SMALL_DIRS), radians(SMALL_DIRS), W, H, u, sxv, light_lists=ll)
    _fails(tmp_path, data, "other light directions")


def test_matrix_rows_do_not_match_directions(tmp_path: Path, linear: np.ndarray) -> None:
    u, sxv = factor_exact(linear[:, :3])  # 12 rows for 4 x 4 directions
    data = ubo2014_bytes(radians(SMALL_DIRS), radians(SMALL_DIRS), W, H, u, sxv)
    _fails(tmp_path, data, r"expected 16 rows \(views x lights = 4 x 4\)")


def test_nan_in_data(tmp_path: Path, linear: np.ndarray) -> None:
    bad = linear.copy()
    bad[2, 1, 3, 3, 1] = np.nan
    _fails(tmp_path, write(tmp_path / "n.btf", bad).read_bytes(), "non-finite")


def test_unknown_colour_model_and_scalar_size(tmp_path: Path, linear: np.ndarray) -> None:
    _fails(tmp_path, _good(tmp_path, linear, color_model=7), "colour model 7")
    data = bytearray(_good(tmp_path, linear))
    u, _ = factor_exact(linear)
    k = u[0].shape[1]
    # The first channel's block starts with its scalar size; find it by its (K, rows, cols).
    at = bytes(data).index(struct.pack("<3I", k, NV * NL, H * W)) - 1
    data[at] = 3
    _fails(tmp_path, bytes(data), "scalar size 3")


def test_direction_out_of_range(tmp_path: Path, linear: np.ndarray) -> None:
    u, sxv = factor_exact(linear)
    views = radians(SMALL_DIRS)
    views[1, 0] = 2.0  # theta beyond pi/2
    _fails(tmp_path, ubo2014_bytes(views, radians(SMALL_DIRS), W, H, u, sxv), "theta")
