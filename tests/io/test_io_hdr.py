"""The Radiance HDR decoder: flat and run-length scanlines, orientations, exposure, XYZE."""

from __future__ import annotations

import numpy as np
import pytest
from iowriters import SRGB_TO_XYZ, hdr_bytes, rgbe_decoded
from tolerances import assert_close

from btfquilt.errors import BtfquiltError
from btfquilt.io._hdr import decode_hdr
from btfquilt.io._images import open_image


@pytest.fixture
def picture(rng: np.random.Generator) -> np.ndarray:
    """(12, 20, 3) with long runs (RLE's case) and noise, a bright top-left marker."""
    p = np.repeat(rng.uniform(0.01, 5.0, size=(12, 4, 3)), 5, axis=1)
    p[6:] = rng.uniform(0.0, 50.0, size=(6, 20, 3))
    p[0, 0] = 1000.0
    p[3, 2:6] = 0.0  # black pixels: exponent 0
    return p


@pytest.mark.parametrize("rle", [True, False])
@pytest.mark.parametrize("orientation", ["-Y +X", "+Y +X", "-Y -X", "+Y -X", "+X -Y", "-X +Y"])
def test_decode(picture: np.ndarray, rle: bool, orientation: str) -> None:
    data = hdr_bytes(picture, rle=rle, orientation=orientation)
    got, xyz = decode_hdr(data, "t.hdr")
    assert not xyz and got.shape == picture.shape and got.dtype == np.float32
    assert_close(got, rgbe_decoded(picture), "float32_rounded")
    assert got[0, 0, 0] > 900  # the marker stays top left
    assert open_image(data, "t.hdr").size == (12, 20)


def test_exposure_divided_out(picture: np.ndarray) -> None:
    got, _ = decode_hdr(hdr_bytes(picture, exposure=4.0), "t.hdr")
    assert_close(got, rgbe_decoded(picture * 4.0) / 4.0, "float32_rounded")


def test_xyze_becomes_linear_srgb(picture: np.ndarray) -> None:
    xyz = picture @ SRGB_TO_XYZ.T
    img = open_image(hdr_bytes(xyz, xyze=True), "t.hdr")
    got = img.decode()
    assert_close(got, rgbe_decoded(xyz) @ np.linalg.inv(SRGB_TO_XYZ).T, "xyz_to_srgb")


def test_old_style_run_markers() -> None:
    head = b"#?RADIANCE\nFORMAT=32-bit_rle_rgbe\n\n-Y 1 +X 6\n"
    px = bytes([128, 64, 32, 129]) + bytes([1, 1, 1, 4]) + bytes([10, 20, 30, 128])
    got, _ = decode_hdr(head + px, "t.hdr")
    first = (np.array([128, 64, 32]) + 0.5) * 2.0 ** (129 - 136)
    assert_close(got[0, :5], np.tile(first, (5, 1)), "float32_rounded")
    assert_close(got[0, 5], (np.array([10, 20, 30]) + 0.5) / 256, "float32_rounded")


@pytest.mark.parametrize(
    ("data", "match"),
    [
        (b"P6\n", "signature"),
        (b"#?RADIANCE\nFORMAT=32-bit_rle_rgbe\n", "no end of header"),
        (b"#?RADIANCE\nFORMAT=48-bit_rgb\n\n-Y 2 +X 2\n", "FORMAT"),
        (b"#?RADIANCE\nEXPOSURE=-1\n\n-Y 2 +X 2\n", "EXPOSURE"),
        (b"#?RADIANCE\n\n-Y 2 -Y 2\n", "resolution"),
        (b"#?RADIANCE\n\n-Y 0 +X 2\n", "size 0"),
        (b"#?RADIANCE\n\n-Y 2 +X 2\n" + b"\x05" * 9, "truncated"),
        (b"#?RADIANCE\n\n-Y 1 +X 8\n\x02\x02\x00\x08" + b"\x85\x01" * 3, "overruns"),
        (b"#?RADIANCE\n\n-Y 1 +X 8\n\x02\x02\x00\x08" + b"\x00", "literal"),
        (b"#?RADIANCE\n\n-Y 1 +X 2\n\x01\x01\x01\x01" + b"\x00" * 4, "starts a scanline"),
    ],
)
def test_bad_files(data: bytes, match: str) -> None:
    with pytest.raises(BtfquiltError, match=match) as e:
        decode_hdr(data, "bad.hdr")
    assert "bad.hdr" in str(e.value)
