"""quilt-image's reader (16-bit, palette, alpha, low bit depths, float images) and the
match's weight in the price of the seam rule."""

import json
import struct
import zlib

import numpy as np
import pytest
from numpy.typing import NDArray
from PIL import Image

from btfquilt.cli import main
from btfquilt.errors import BtfquiltError
from btfquilt.quilting_map import QuiltingMap
from btfquilt.synth import quilt
from btfquilt.synth.image import load_image, quilt_image, seam_overlay
from btfquilt.synth.options import IMAGE_SSD_WEIGHT

# PNG colour types: grey, RGB, palette, grey + alpha, RGBA.
_COLOUR_TYPE = {1: 0, 3: 2, 2: 4, 4: 6}


def write_png(path, samples: np.ndarray, bit_depth: int = 16, palette=None) -> None:
    """A PNG written by hand (PIL writes no 16-bit colour): every row unfiltered, big-endian."""
    samples = np.asarray(samples)
    if samples.ndim == 2:
        samples = samples[..., None]
    h, w, c = samples.shape
    colour_type = 3 if palette is not None else _COLOUR_TYPE[c]
    if bit_depth == 16:
        rows = samples.astype(">u2").reshape(h, -1).view(np.uint8)
    elif bit_depth == 8:
        rows = samples.astype(np.uint8).reshape(h, -1)
    else:  # 1, 2 or 4 bits, one channel: packed into bytes, first pixel in the high bits
        bits = np.unpackbits(samples.astype(np.uint8)[..., None], axis=-1)[..., -bit_depth:]
        rows = np.packbits(bits.reshape(h, -1), axis=-1)
    raw = b"".join(b"\0" + row.tobytes() for row in rows)

    def chunk(kind: bytes, data: bytes) -> bytes:
        crc = zlib.crc32(kind + data) & 0xFFFFFFFF
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", crc)

    header = struct.pack(">IIBBBBB", w, h, bit_depth, colour_type, 0, 0, 0)
    body = chunk(b"IHDR", header)
    if palette is not None:
        body += chunk(b"PLTE", np.asarray(palette, dtype=np.uint8).tobytes())
    body += chunk(b"IDAT", zlib.compress(raw)) + chunk(b"IEND", b"")
    path.write_bytes(b"\x89PNG\r\n\x1a\n" + body)


@pytest.fixture(scope="module")
def ramp16() -> np.ndarray:
    """A 16-bit ramp over the whole range, 40 x 48: the 8-bit levels it should read as known."""
    return np.linspace(0, 65535, 40 * 48).round().astype(np.uint16).reshape(40, 48)


def expected8(v16: np.ndarray) -> np.ndarray:
    return np.round(v16.astype(np.float64) * 255 / 65535).astype(np.uint8)


def test_16_bit_grey_png_is_scaled_not_clipped(tmp_path, ramp16):
    write_png(tmp_path / "g16.png", ramp16)
    with Image.open(tmp_path / "g16.png") as im:
        assert im.mode.startswith("I")  # the mode whose RGB conversion clips to white
    got = load_image(tmp_path / "g16.png")
    assert got.shape == (40, 48, 3) and got.dtype == np.uint8
    assert np.array_equal(got[..., 0], expected8(ramp16))
    assert np.array_equal(got[..., 0], got[..., 2])


def test_16_bit_colour_pngs(tmp_path, ramp16):
    rgb = np.stack([ramp16, ramp16[::-1], np.full_like(ramp16, 257 * 100)], axis=-1)
    write_png(tmp_path / "c16.png", rgb)
    got = load_image(tmp_path / "c16.png")
    assert got.shape == (40, 48, 3)
    # PIL keeps the high byte of each sample: within one 8-bit level of the exact scaling.
    assert np.max(np.abs(got.astype(int) - expected8(rgb))) <= 1
    assert np.all(got[..., 2] == 100)
    alpha = np.where(np.arange(48) < 24, 65535, 0).astype(np.uint16) + np.zeros_like(ramp16)
    write_png(tmp_path / "a16.png", np.concatenate([rgb, alpha[..., None]], axis=-1))
    got = load_image(tmp_path / "a16.png")
    assert got.shape == (40, 48, 4)
    assert np.array_equal(got[..., 3], expected8(alpha))
    write_png(tmp_path / "la16.png", np.stack([ramp16, alpha], axis=-1))
    got = load_image(tmp_path / "la16.png")
    assert got.shape == (40, 48, 4)
    assert np.max(np.abs(got[..., 0].astype(int) - expected8(ramp16))) <= 1


def test_palette_and_low_bit_depths(tmp_path):
    rng = np.random.default_rng(0)
    palette = rng.integers(0, 256, (16, 3))
    index = rng.integers(0, 16, (20, 24))
    write_png(tmp_path / "p.png", index, bit_depth=4, palette=palette)
    assert np.array_equal(load_image(tmp_path / "p.png"), palette[index])
    Image.fromarray(palette[index].astype(np.uint8)).quantize(16).save(tmp_path / "q.png")
    assert load_image(tmp_path / "q.png").shape == (20, 24, 3)
    levels = rng.integers(0, 4, (20, 24))
    write_png(tmp_path / "g2.png", levels, bit_depth=2)
    assert np.array_equal(load_image(tmp_path / "g2.png")[..., 1], levels * 85)
    write_png(tmp_path / "g1.png", levels % 2, bit_depth=1)
    assert np.array_equal(load_image(tmp_path / "g1.png")[..., 0], (levels % 2) * 255)


def test_alpha_is_kept_only_where_it_says_something(tmp_path):
    rgba = np.random.default_rng(1).integers(0, 256, (20, 24, 4)).astype(np.uint8)
    rgba[..., 3] = 255
    Image.fromarray(rgba).save(tmp_path / "opaque.png")
    assert np.array_equal(load_image(tmp_path / "opaque.png"), rgba[..., :3])
    rgba[:, :5, 3] = 0
    Image.fromarray(rgba).save(tmp_path / "cut.png")
    assert np.array_equal(load_image(tmp_path / "cut.png"), rgba)
    palette = Image.fromarray(rgba[..., :3]).quantize(8)
    palette.info["transparency"] = 0
    palette.save(tmp_path / "pt.png", transparency=0)
    got = load_image(tmp_path / "pt.png")
    assert got.shape == (20, 24, 4) and set(np.unique(got[..., 3])) <= {0, 255}


def test_16_bit_tiff_and_refused_samples(tmp_path, ramp16):
    Image.fromarray(ramp16).save(tmp_path / "g16.tif")
    assert np.array_equal(load_image(tmp_path / "g16.tif")[..., 0], expected8(ramp16))
    Image.fromarray(np.linspace(0, 1, 64, dtype=np.float32).reshape(8, 8)).save(tmp_path / "f.tif")
    with pytest.raises(BtfquiltError, match=r"f\.tif: 32-bit float samples, expected 8- or 16"):
        load_image(tmp_path / "f.tif")
    Image.fromarray(np.full((8, 8), 70000, dtype=np.int32), mode="I").save(tmp_path / "i.tif")
    with pytest.raises(BtfquiltError, match=r"i\.tif: integer samples from 70000 to 70000"):
        load_image(tmp_path / "i.tif")


def test_quilt_image_cli_on_a_16_bit_png(tmp_path, capsys):
    # A 16-bit grey texture of dark spots: read as white, it quilted to a blank output.
    yy, xx = np.mgrid[:48, :48]
    spots = 0.5 + 0.4 * np.sin(xx / 3.0) * np.cos(yy / 4.0)
    write_png(tmp_path / "in.png", (spots * 65535).round().astype(np.uint16))
    out = tmp_path / "out.png"
    code = main(["quilt-image", str(tmp_path / "in.png"), "-o", str(out), "--size", "64x64",
                 "--patch", "16", "--json"])  # fmt: skip
    assert code == 0
    assert json.loads(capsys.readouterr().out)["size"] == [64, 64]
    with Image.open(out) as im:
        pixels = np.asarray(im.convert("L")).astype(int)
    assert 20 < pixels.min() and pixels.max() < 240 and pixels.std() > 20
    Image.fromarray(spots.astype(np.float32)).save(tmp_path / "f.tif")
    code = main(["quilt-image", str(tmp_path / "f.tif"), "-o", str(tmp_path / "x.png")])
    err = capsys.readouterr().err
    assert code == 2 and "32-bit float samples" in err and len(err.strip().splitlines()) == 1


def test_rgba_quilts_with_its_alpha_and_seams_draw_opaque():
    rng = np.random.default_rng(2)
    rgba = rng.integers(0, 256, (40, 40, 4)).astype(np.uint8)
    rgba[..., 3] = np.where(rng.random((40, 40)) < 0.5, 0, 255)
    out, qm = quilt_image(rgba, (56, 56), 16, seed=0)
    assert out.shape == (56, 56, 4)
    drawn = seam_overlay(out, qm)
    assert np.all(drawn[qm.seam_mask()] == [255, 40, 40, 255])


def test_ssd_weight_adds_the_match_to_the_seam_price(tmp_path):
    rng = np.random.default_rng(3)
    sample = rng.random((40, 40, 2)).astype(np.float32)
    # A weight that swamps the seam places the best match, as a short list of one does.
    heavy = quilt(sample, (64, 64), 16, 4, ssd_weight=1e9, seed=1, progress=False)
    best = quilt(sample, (64, 64), 16, 4, candidates=1, seed=1, progress=False)
    assert np.array_equal(heavy.indices, best.indices)
    assert heavy.meta["ssd_weight"] == 1e9 and best.meta["ssd_weight"] == 0.0
    with pytest.raises(BtfquiltError, match="ssd_weight: expected ssd_weight >= 0"):
        quilt(sample, (64, 64), 16, ssd_weight=float("nan"))
    image = (sample[..., 0] * 255).astype(np.uint8)
    _, qm = quilt_image(np.repeat(image[..., None], 3, axis=-1), (48, 48), 16)
    assert qm.meta["ssd_weight"] == IMAGE_SSD_WEIGHT
    Image.fromarray(image).save(tmp_path / "in.png")
    args = ["quilt-image", str(tmp_path / "in.png"), "-o", str(tmp_path / "o.png"), "--patch"]
    assert main([*args, "16", "--ssd-weight", "0", "--map", str(tmp_path / "m.qmap.npz")]) == 0
    assert QuiltingMap.load(tmp_path / "m.qmap.npz").meta["ssd_weight"] == 0.0


def test_plain_images_quilt_with_their_own_defaults(tmp_path):
    from btfquilt.synth.options import IMAGE_MARGIN, IMAGE_USAGE_WEIGHT, image_overlap

    rng = np.random.default_rng(4)
    image = rng.integers(0, 256, (48, 48, 3)).astype(np.uint8)
    _, qm = quilt_image(image, (80, 80), 24)
    assert qm.meta["overlap"] == image_overlap(24) == 4
    assert qm.meta["ssd_weight"] == IMAGE_SSD_WEIGHT
    assert qm.meta["usage_weight"] == IMAGE_USAGE_WEIGHT
    assert qm.meta["margin"] == (24 if IMAGE_MARGIN else 0)
    _, given = quilt_image(image, (80, 80), 24, 9, usage_weight=0.0)
    assert given.meta["overlap"] == 9 and given.meta["usage_weight"] == 0.0


def test_usage_weight_spreads_the_patches_over_the_sample():
    """Pricing the use of the sample leaves fewer of its texels unused and none used as often."""
    rng = np.random.default_rng(5)
    sample = rng.random((48, 48, 1)).astype(np.float32)

    def uses(qm: QuiltingMap) -> NDArray[np.intp]:
        flat = qm.indices[..., 0].astype(np.intp) * 48 + qm.indices[..., 1]
        return np.bincount(flat.ravel(), minlength=48 * 48)

    kw = dict(seed=2, ssd_weight=0.1, progress=False)
    plain = quilt(sample, (160, 160), 16, 4, **kw)
    spread = quilt(sample, (160, 160), 16, 4, usage_weight=0.5, **kw)
    assert np.mean(uses(spread) > 0) > np.mean(uses(plain) > 0) + 0.05
    assert uses(spread).max() < 0.8 * uses(plain).max()
    assert spread.meta["usage_weight"] == 0.5 and plain.meta["usage_weight"] == 0.0
    with pytest.raises(BtfquiltError, match="usage_weight: expected usage_weight >= 0"):
        quilt(sample, (64, 64), 16, usage_weight=float("nan"))
