"""``btfquilt import``: every format into the Zarr store, crops, resampling, atomic failures."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from iowriters import (
    SMALL_DIRS,
    factor_exact,
    pattern,
    radians,
    srgb_decode,
    ubo2014_bytes,
    write_image_set,
    write_table,
)
from tolerances import assert_close

from btfquilt import BTF
from btfquilt import io as bio
from btfquilt.btf import open_btf
from btfquilt.cli import main
from btfquilt.directions import DirectionSet, direction_set, ubo2003
from btfquilt.errors import BtfquiltError
from btfquilt.io._resample import weight_matrix

H, W = 6, 8
NV = NL = len(SMALL_DIRS)


def _ubo2014(path: Path, lin: np.ndarray) -> Path:
    u, sxv = factor_exact(lin)
    path.write_bytes(
        ubo2014_bytes(radians(SMALL_DIRS), radians(SMALL_DIRS), lin.shape[3], lin.shape[2], u, sxv)
    )
    return path


@pytest.fixture
def sources(tmp_path: Path, rng) -> dict[str, tuple[Path, np.ndarray]]:
    """One small source per format, with the linear values it must import to."""
    px = pattern(NV, NL, H, W, seed=11)
    out: dict[str, tuple[Path, np.ndarray]] = {}
    out["ubo2003"] = (
        write_image_set(tmp_path / "bonn.zip", SMALL_DIRS, SMALL_DIRS, px, as_zip=True),
        srgb_decode(px),
    )
    utia = tmp_path / "utia"
    write_image_set(utia, SMALL_DIRS, SMALL_DIRS, px, style="utia", subfolders=True)
    out["utia"] = (utia, srgb_decode(px))
    lin = rng.uniform(0.0, 1.5, size=(NV, NL, H, W, 3))
    out["ubo2014"] = (_ubo2014(tmp_path / "m_W8xH6.btf", lin), lin)
    rig = tmp_path / "rig"
    write_image_set(rig, SMALL_DIRS, SMALL_DIRS, px, style="bare")
    rows = [
        (f"tl{tl:03d}pl{pl:03d}tv{tv:03d}pv{pv:03d}.png", tl, pl, tv, pv)
        for tv, pv in SMALL_DIRS
        for tl, pl in SMALL_DIRS
    ]
    write_table(rig, rows)
    out["table"] = (rig, srgb_decode(px))
    return out


def _leftovers(folder: Path) -> list[str]:
    return [p.name for p in folder.iterdir() if p.name.startswith(".") or ".tmp" in p.name]


@pytest.mark.parametrize("fmt", ["ubo2003", "utia", "ubo2014", "table"])
def test_import_each_format(tmp_path: Path, sources, fmt: str, capsys) -> None:
    src, want = sources[fmt]
    out = tmp_path / f"{fmt}.btf.zarr"
    assert main(["import", str(src), "-o", str(out), "--json", "--dtype", "float32"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["format"] == fmt and summary["shape"] == [NV, NL, H, W, 3]
    btf = open_btf(out)
    assert_close(btf.read(), want, "float32")
    assert btf.provenance["format"] == fmt and btf.provenance["tool"] == "btfquilt import"
    assert_close(btf.views.degrees()[0], [0, 30, 30, 30], "angles_deg")
    assert main(["preview", str(out), "-o", str(tmp_path / f"{fmt}.png")]) == 0
    assert not _leftovers(tmp_path)


def test_float16_crop_and_force(tmp_path: Path, sources) -> None:
    src, want = sources["ubo2014"]
    out = tmp_path / "c.btf.zarr"
    assert main(["import", str(src), "-o", str(out), "--crop", "2:5,1:7"]) == 0
    btf = open_btf(out)
    assert btf.shape == (NV, NL, 3, 6, 3) and str(btf.data.dtype) == "float16"
    assert_close(btf.read(), want[:, :, 2:5, 1:7], "float16")
    assert btf.provenance["crop"] == [2, 5, 1, 7]
    assert main(["import", str(src), "-o", str(out)]) == 2  # exists: needs --force
    assert open_btf(out).shape[2:4] == (3, 6)
    assert main(["import", str(src), "-o", str(out), "--force"]) == 0
    assert open_btf(out).shape[2:4] == (H, W)


@pytest.mark.parametrize("crop", ["0:0,0:4", "0:7,0:4", "a:b,c:d", "1:3", "-1:3,0:2"])
def test_bad_crop(tmp_path: Path, sources, crop: str, capsys) -> None:
    out = tmp_path / "x.btf.zarr"
    assert main(["import", str(sources["ubo2014"][0]), "-o", str(out), f"--crop={crop}"]) == 2
    assert "--crop" in capsys.readouterr().err and not out.exists()


def test_resample_on_import(tmp_path: Path, sources) -> None:
    src, want = sources["ubo2014"]
    out = tmp_path / "r.btf.zarr"
    assert main(["import", str(src), "-o", str(out), "--directions", "uniform-9"]) == 0
    btf = open_btf(out)
    assert btf.shape == (9, 9, H, W, 3) and btf.views == direction_set("uniform-9")
    assert btf.provenance["resampled"]["views"] == "uniform-9"
    wv = weight_matrix(bio.open(src).views, btf.views)
    wl = weight_matrix(bio.open(src).lights, btf.lights)
    expect = np.einsum("av,bl,vlhwc->abhwc", wv, wl, want)
    assert_close(btf.read(), expect, "resampled_float16")


def test_resample_is_barycentric() -> None:
    src = ubo2003()
    value = np.arange(81, dtype=np.float32)[:, None] * 100 + np.arange(81)[None, :]
    data = np.broadcast_to(value[:, :, None, None, None], (81, 81, 1, 1, 3))
    btf = BTF(data.astype(np.float32), src, src)
    same = bio.resample(btf, src)
    assert_close(same.read(), btf.read(), "float32_rounded")  # exact at the measured set
    mid = DirectionSet.from_degrees("mid", [7.5, 15], [0, 60])  # pole-(15, 0) midpoint; dir 2
    got = bio.resample(btf, mid, src).read()[:, :, 0, 0, 0]
    assert_close(got[0], 0.5 * value[0] + 0.5 * value[1], "float32_rounded")
    assert_close(got[1], value[2], "float32_rounded")
    w = weight_matrix(src, direction_set("uniform-40"))
    assert_close(w.sum(axis=1), 1, "float64")
    assert np.all(w >= 0) and np.all((w > 0).sum(1) <= 3)


def test_lazy_open_reads_like_the_import(tmp_path: Path, sources) -> None:
    src, want = sources["ubo2003"]
    btf = bio.open(src)
    assert btf.is_lazy and btf.shape == (NV, NL, H, W, 3)
    assert_close(btf.view(2), want[2], "float32")
    assert_close(btf.light(1), want[:, 1], "float32")
    assert_close(btf.tile(1, 4, 2, 6), want[:, :, 1:4, 2:6], "float32")
    store = bio.import_btf(src, tmp_path / "s.btf.zarr", dtype="float32")
    cropped = bio.crop(bio.open(store.path), "1:4,2:6")  # a btfquilt store crops lazily too
    assert_close(cropped.read(), want[:, :, 1:4, 2:6], "float32")


def test_failures_leave_no_output(tmp_path: Path, sources, capsys) -> None:
    src, want = sources["ubo2014"]
    data = src.read_bytes()
    bad = {
        "truncated.btf": data[: len(data) - 7],
        "magic.btf": b"!XFMF08FCR" + data[10:],
    }
    nan = want.copy()
    nan[3, 2, 5, 7, 0] = np.nan  # the last view: the store is half written when it fails
    _ubo2014(tmp_path / "nan.btf", nan)
    for name, content in bad.items():
        (tmp_path / name).write_bytes(content)
    for name in [*bad, "nan.btf"]:
        out = tmp_path / f"{name}.btf.zarr"
        assert main(["import", str(tmp_path / name), "-o", str(out)]) == 2
        err = capsys.readouterr().err
        assert name in err and "error" in err and "Traceback" not in err
        assert not out.exists()
    assert not _leftovers(tmp_path)


def test_float16_overflow_suggests_float32(tmp_path: Path) -> None:
    lin = np.full((NV, NL, 2, 2, 3), 1e5)
    src = _ubo2014(tmp_path / "big.btf", lin)
    out = tmp_path / "big.btf.zarr"
    with pytest.raises(BtfquiltError, match="--dtype float32"):
        bio.import_btf(src, out)
    assert not out.exists()
    assert open_btf(bio.import_btf(src, out, dtype="float32").path).read().max() == 1e5


def test_output_must_not_replace_source(tmp_path: Path, sources, capsys) -> None:
    src, _ = sources["utia"]
    assert main(["import", str(src), "-o", str(src), "--force"]) == 2
    assert "replace the source" in capsys.readouterr().err and src.is_dir()


def test_unknown_format_and_unrecognised_file(tmp_path: Path, sources, capsys) -> None:
    assert main(["import", str(sources["utia"][0]), "-o", "x.btf.zarr", "--format", "nope"]) == 2
    assert "unknown format 'nope'" in capsys.readouterr().err
    junk = tmp_path / "junk.bin"
    junk.write_bytes(b"\x00\x01junk")
    assert main(["import", str(junk), "-o", str(tmp_path / "j.btf.zarr")]) == 2
    assert "unrecognised file" in capsys.readouterr().err
