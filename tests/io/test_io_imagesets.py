"""UBO2003 / ATRIUM and UTIA image sets: naming variants, colour, orientation, bad input."""

from __future__ import annotations

import io
import struct
import zipfile
import zlib
from pathlib import Path

import numpy as np
import pytest
from iowriters import (
    SMALL_DIRS,
    SRGB_TO_XYZ,
    angle_name,
    encode_image,
    exr_bytes,
    pattern,
    rgbe_decoded,
    srgb_decode,
    ubo2003_dirs,
    write_image_set,
    write_members,
)
from PIL import Image
from tolerances import assert_close

from btfquilt import io as bio
from btfquilt.directions import ubo2003
from btfquilt.errors import BtfquiltError

H, W = 7, 5
NV = NL = len(SMALL_DIRS)


@pytest.fixture
def px() -> np.ndarray:
    return pattern(NV, NL, H, W, seed=3)


@pytest.mark.parametrize(
    ("style", "ext", "subfolders", "as_zip"),
    [
        ("space", "png", False, True),  # UBO2003 as downloaded
        ("space", "bmp", False, False),
        ("underscore", "png", True, True),
        ("bare", "png", False, False),
        ("space", "png", True, False),  # per-view subfolders, Bonn style
    ],
)
def test_bonn_variants_round_trip(
    tmp_path: Path, px: np.ndarray, style: str, ext: str, subfolders: bool, as_zip: bool
) -> None:
    target = tmp_path / ("set.zip" if as_zip else "set")
    write_image_set(
        target, SMALL_DIRS, SMALL_DIRS, px, style=style, ext=ext, subfolders=subfolders,
        as_zip=as_zip, prefix="UBO_TEST/" if as_zip else "",
    )  # fmt: skip
    btf = bio.open(target)
    assert bio.detect(target) in ("ubo2003", "utia")
    assert btf.shape == (NV, NL, H, W, 3) and btf.is_lazy
    got = btf.read()
    assert_close(got, srgb_decode(px), "float32")  # sRGB decoded, exactly
    assert_close(got[:, :, 0, :, 0], 1.0, "float32")  # the marked row stays on top
    theta, phi = btf.views.degrees()
    assert (theta, phi) == ([0, 30, 30, 30], [0, 0, 120, 240])
    assert btf.lights == btf.views


def test_views_and_lights_sorted_by_theta_phi(tmp_path: Path) -> None:
    views, lights = [(30, 240), (0, 0), (30, 0)], [(15, 300), (15, 60), (0, 0)]
    px = pattern(3, 3, 2, 2)
    write_image_set(tmp_path / "s", views, lights, px)
    btf = bio.open(tmp_path / "s")
    assert btf.views.degrees() == ([0, 30, 30], [0, 0, 240])
    assert btf.lights.degrees() == ([0, 15, 15], [0, 60, 300])
    # view (30, 0) is the writer's third, light (15, 60) its second
    assert_close(btf.read(1, 1), srgb_decode(px[2, 1]), "float32")


def test_full_ubo2003_set_is_named_and_ordered(tmp_path: Path) -> None:
    dirs = ubo2003_dirs()
    members = {}
    tiny = np.zeros((1, 2, 3), np.uint8)
    for i, (tv, pv) in enumerate(dirs):
        for j, (tl, pl) in enumerate(dirs):
            tiny[0, 0] = (i, j, 7)
            members[angle_name(tl, pl, tv, pv, "space", "bmp")] = encode_image(tiny, "bmp")
    write_members(tmp_path / "full.zip", members, as_zip=True)
    btf = bio.open(tmp_path / "full.zip")
    assert btf.views.name == btf.lights.name == "ubo2003"
    assert btf.views == ubo2003()
    img = btf.read(40, slice(None), 0, 0)  # view 40, every light, texel (0, 0)
    assert_close(img[:, 0], srgb_decode(np.full(81, 40)), "float32")
    assert_close(img[:, 1], srgb_decode(np.arange(81)), "float32")


def test_jpeg_set(tmp_path: Path) -> None:
    smooth = np.zeros((NV, NL, 16, 16, 3), np.uint8)
    smooth[...] = np.linspace(40, 200, 16, dtype=np.uint8)[None, None, :, None, None]
    write_image_set(tmp_path / "j.zip", SMALL_DIRS, SMALL_DIRS, smooth, ext="jpg", as_zip=True)
    got = bio.open(tmp_path / "j.zip").read()
    assert_close(got, srgb_decode(smooth), "jpeg")  # JPEG is lossy
    assert np.all(np.diff(got[..., 8, 1], axis=2) > 0)  # brighter down the rows: not flipped


def test_atrium_hdr(tmp_path: Path, rng) -> None:
    lin = rng.uniform(0.001, 40.0, size=(NV, NL, H, W, 3))
    lin[:, :, 0] = 100.0
    write_image_set(tmp_path / "a.zip", SMALL_DIRS, SMALL_DIRS, lin, ext="hdr", as_zip=True)
    btf = bio.open(tmp_path / "a.zip")
    assert bio.detect(tmp_path / "a.zip") == "ubo2003"
    expect = np.stack([[rgbe_decoded(lin[i, j]) for j in range(NL)] for i in range(NV)])
    assert_close(btf.read(), expect, "float32_rounded")
    # RGBE's step is 1/256 of the pixel's largest component's power of two.
    err = np.abs(btf.read() - lin)
    assert np.all(err <= lin.max(axis=-1, keepdims=True) / 128)


def _utia_exr_set(tmp_path: Path, lin: np.ndarray, channels: str) -> Path:
    root = tmp_path / "utia"
    xyz = lin @ SRGB_TO_XYZ.T
    for i, (tv, pv) in enumerate(SMALL_DIRS):
        for j, (tl, pl) in enumerate(SMALL_DIRS):
            planes = {c: xyz[i, j, ..., k] for k, c in enumerate(channels)}
            name = f"tv{tv:03d}_pv{pv:03d}/" + angle_name(tl, pl, tv, pv, "utia", "exr")
            write_members(root, {name: exr_bytes(planes, tmp_path)}, as_zip=False)
    return root


@pytest.mark.parametrize("channels", ["XYZ", "RGB"])  # UTIA stores XYZ, in R, G, B or X, Y, Z
def test_utia_exr_xyz_to_linear_srgb(tmp_path: Path, rng, channels: str) -> None:
    lin = rng.uniform(0.05, 2.0, size=(NV, NL, H, W, 3))
    lin[:, :, 0, :, :] = [4.0, 0.1, 0.1]
    root = _utia_exr_set(tmp_path, lin, channels)
    assert bio.detect(root) == "utia"
    got = bio.open(root).read()
    assert_close(got, lin, "half_xyz")  # half floats
    assert np.all(got[:, :, 0, :, 0] > 3.9)


def test_utia_png(tmp_path: Path, px: np.ndarray) -> None:
    root = tmp_path / "u"
    write_image_set(root, SMALL_DIRS, SMALL_DIRS, px, style="utia", subfolders=True)
    assert bio.detect(root) == "utia"
    btf = bio.open(root)
    assert_close(btf.read(), srgb_decode(px), "float32")
    assert btf.provenance["format"] == "utia"


def test_grey_and_palette_images_become_rgb(tmp_path: Path) -> None:
    members = {}
    for j, (tl, pl) in enumerate(SMALL_DIRS[:2]):
        grey = np.full((3, 4), 50 * (j + 1), np.uint8)
        b = io.BytesIO()
        Image.fromarray(grey, "L").save(b, "PNG")
        members[angle_name(tl, pl, 0, 0, "space", "png")] = b.getvalue()
    write_members(tmp_path / "g", members, as_zip=False)
    got = bio.open(tmp_path / "g").read(0)
    assert_close(got[1], srgb_decode(np.full((3, 4, 3), 100)), "float32")


# -- bad input ------------------------------------------------------------------------------------


def _fails(target: Path, match: str) -> BtfquiltError:
    with pytest.raises(BtfquiltError, match=match) as e:
        bio.open(target).read()
    return e.value


def test_missing_image(tmp_path: Path, px: np.ndarray) -> None:
    write_image_set(tmp_path / "s", SMALL_DIRS, SMALL_DIRS, px)
    (tmp_path / "s" / angle_name(30, 120, 30, 240, "space", "png")).unlink()
    e = _fails(tmp_path / "s", "missing 1 of 16 images")
    assert "view 30/240 light 30/120" in str(e) and str(tmp_path / "s") in str(e)


def test_duplicate_image(tmp_path: Path, px: np.ndarray) -> None:
    dup = {angle_name(0, 0, 30, 0, "underscore", "png"): encode_image(px[0, 0], "png")}
    write_image_set(tmp_path / "s.zip", SMALL_DIRS, SMALL_DIRS, px, as_zip=True, files=dup)
    _fails(tmp_path / "s.zip", "duplicate image for view theta=30, phi=0 and light theta=0")


def test_image_in_the_wrong_view_folder(tmp_path: Path, px: np.ndarray) -> None:
    write_image_set(tmp_path / "s", SMALL_DIRS, SMALL_DIRS, px, style="utia", subfolders=True)
    src = tmp_path / "s" / "tv030_pv000" / angle_name(0, 0, 30, 0, "utia", "png")
    src.rename(tmp_path / "s" / "tv000_pv000" / src.name)
    _fails(tmp_path / "s", "lies in the folder of view theta=0")


def test_mixed_sizes(tmp_path: Path, px: np.ndarray) -> None:
    odd = {angle_name(30, 0, 30, 120, "space", "png"): encode_image(px[0, 0, :4], "png")}
    write_image_set(tmp_path / "s.zip", SMALL_DIRS, SMALL_DIRS, px, as_zip=True, files=odd)
    e = _fails(tmp_path / "s.zip", "image of 5x4 pixels, but .* has 5x7")
    assert "tl030 pl000 tv030 pv120.png" in str(e)


def test_unreadable_image(tmp_path: Path, px: np.ndarray) -> None:
    name = angle_name(30, 120, 0, 0, "space", "png")
    good = encode_image(px[0, 2], "png")
    for data, match in [
        (b"not an image at all", "not a readable"),
        (good[:60], "unreadable|not a"),
    ]:
        write_image_set(
            tmp_path / "s.zip", SMALL_DIRS, SMALL_DIRS, px, as_zip=True, files={name: data}
        )
        e = _fails(tmp_path / "s.zip", match)
        assert name in str(e)


def _png_claiming(width: int, height: int) -> bytes:
    """A small PNG whose header (IHDR, CRC fixed) claims another size."""
    data = bytearray(encode_image(np.zeros((2, 2, 3), np.uint8), "png"))
    at = data.index(b"IHDR")
    data[at + 4 : at + 12] = struct.pack(">II", width, height)
    data[at + 17 : at + 21] = struct.pack(">I", zlib.crc32(bytes(data[at : at + 17])))
    return bytes(data)


@pytest.mark.parametrize(
    "data",
    [
        _png_claiming(9000, 9000),  # over MAX_PIXELS, under Pillow's own limit
        _png_claiming(30000, 30000),  # over Pillow's limit: its DecompressionBombError
        b"#?RADIANCE\nFORMAT=32-bit_rle_rgbe\n\n-Y 20000 +X 20000\n",
    ],
)
def test_huge_images_refused_from_their_header(tmp_path: Path, data: bytes) -> None:
    name = angle_name(0, 0, 0, 0, "space", "png")
    write_members(tmp_path / "s", {name: data}, as_zip=False)
    e = _fails(tmp_path / "s", "pixels|bomb")
    assert name in str(e)


def test_nan_in_exr(tmp_path: Path, rng) -> None:
    lin = rng.uniform(0.05, 2.0, size=(NV, NL, H, W, 3))
    lin[1, 2, 3, 4, 1] = np.nan
    _fails(_utia_exr_set(tmp_path, lin, "XYZ"), "non-finite")


def test_no_images(tmp_path: Path) -> None:
    (tmp_path / "e").mkdir()
    (tmp_path / "e" / "readme.txt").write_text("hello")
    _fails(tmp_path / "e", "no angle-named images")


def test_zip_path_escape(tmp_path: Path, px: np.ndarray) -> None:
    for bad in ("../evil.png", "/abs/tl000 pl000 tv000 pv000.png", "C:/x.png", "a/../../b.png"):
        p = tmp_path / "esc.zip"
        with zipfile.ZipFile(p, "w") as z:
            z.writestr(bad, b"x")
        e = _fails(p, "escaping the archive")
        assert str(p) in str(e)


def test_zip_bomb(tmp_path: Path, px: np.ndarray) -> None:
    bomb = tmp_path / "bomb.zip"
    with zipfile.ZipFile(bomb, "w", zipfile.ZIP_DEFLATED) as z:
        z.writestr(angle_name(0, 0, 0, 0, "space", "png"), b"\0" * (8 << 20))
    _fails(bomb, "zip bomb")
    # Many members whose declared sizes add up: the archive as a whole is refused.
    many = tmp_path / "many.zip"
    with zipfile.ZipFile(many, "w", zipfile.ZIP_DEFLATED) as z:
        for i in range(80):
            z.writestr(f"f{i}.bin", b"\0" * (1 << 20))
    _fails(many, "zip bomb")


def test_zip_member_lying_about_its_size(tmp_path: Path, px: np.ndarray) -> None:
    p = write_image_set(tmp_path / "s.zip", SMALL_DIRS, SMALL_DIRS, px, as_zip=True)
    data = bytearray(p.read_bytes())
    # Corrupt the deflated stream of the first member (its CRC no longer matches).
    at = data.index(b"PK\x03\x04") + 30 + len(angle_name(0, 0, 0, 0, "space", "png")) + 40
    data[at : at + 8] = b"\xff" * 8
    p.write_bytes(bytes(data))
    _fails(p, "corrupt member|unreadable|not a readable")


def test_not_a_zip(tmp_path: Path) -> None:
    p = tmp_path / "x.zip"
    p.write_bytes(b"PK\x03\x04 truncated")
    _fails(p, "not a readable zip")
