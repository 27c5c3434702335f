"""A generic image folder with a CSV or JSON direction table."""

from __future__ import annotations

import json
import tempfile
from pathlib import Path

import numpy as np
import pytest
from iowriters import encode_image, exr_bytes, pattern, srgb_decode, write_members, write_table
from tolerances import assert_close

from btfquilt import io as bio
from btfquilt.errors import BtfquiltError

VIEWS = [(0.0, 0.0), (40.0, 90.0), (65.5, 200.0)]
LIGHTS = [(10.0, 45.0), (0.0, 0.0)]


def _rig(tmp_path: Path, kind: str = "csv", as_zip: bool = False) -> tuple[Path, np.ndarray]:
    px = pattern(len(VIEWS), len(LIGHTS), 4, 6, seed=5)
    rows, members = [], {}
    for i, (tv, pv) in enumerate(VIEWS):
        for j, (tl, pl) in enumerate(LIGHTS):
            name = f"shots/img_{i * 10 + j:04d}.png"
            members[name] = encode_image(px[i, j], "png")
            rows.append((name, tl, pl, tv, pv))
    root = tmp_path / "rig"
    root.mkdir()
    write_table(root, rows[::-1], kind)  # in the table's order: last view first
    if as_zip:
        members[f"directions.{kind}"] = (root / f"directions.{kind}").read_bytes()
        return write_members(tmp_path / "rig.zip", members, as_zip=True), px
    write_members(root, members, as_zip=False)
    return root, px


@pytest.mark.parametrize(("kind", "as_zip"), [("csv", False), ("json", False), ("csv", True)])
def test_round_trip_in_table_order(tmp_path: Path, kind: str, as_zip: bool) -> None:
    target, px = _rig(tmp_path, kind, as_zip)
    assert bio.detect(target) == "table"
    btf = bio.open(target)
    # The table lists the last view and light first: that is their order in the BTF.
    assert btf.views.degrees() == ([65.5, 40.0, 0.0], [200.0, 90.0, 0.0])
    assert btf.lights.degrees() == ([0.0, 10.0], [0.0, 45.0])
    want = srgb_decode(px[::-1, ::-1])
    assert_close(btf.read(), want, "float32")
    assert_close(btf.read()[:, :, 0, :, 0], 1.0, "float32")  # top row on top


def test_table_file_as_argument(tmp_path: Path) -> None:
    root, _ = _rig(tmp_path)
    assert bio.detect(root / "directions.csv") == "table"
    btf = bio.open(root / "directions.csv")
    assert btf.shape == (3, 2, 4, 6, 3) and btf.name == "rig"


def test_exr_images_linear(tmp_path: Path, rng) -> None:
    lin = rng.uniform(0.0, 3.0, size=(2, 1, 3, 4, 3)).astype(np.float16).astype(np.float64)
    rows, members = [], {}
    for i, tv in enumerate((0, 50)):
        name = f"v{i}.exr"
        members[name] = exr_bytes({c: lin[i, 0, ..., k] for k, c in enumerate("RGB")}, tmp_path)
        rows.append((name, 0, 0, tv, 0))
    write_members(tmp_path, members, as_zip=False)
    write_table(tmp_path, rows, "json", name="shots")
    assert_close(bio.open(tmp_path / "shots.json").read(), lin, "float32_rounded")


def _bad(tmp_path: Path, text: str, match: str, kind: str = "csv") -> None:
    root, _ = _rig(Path(tempfile.mkdtemp(dir=tmp_path)), kind)
    (root / f"directions.{kind}").write_text(text)
    with pytest.raises(BtfquiltError, match=match) as e:
        bio.open(root).read()
    assert "directions" in str(e.value)


def test_missing_column(tmp_path: Path) -> None:
    _bad(tmp_path, "file,theta_l,phi_l,theta_v\nshots/img_0000.png,0,0,0\n", "phi_v")


def test_bad_number_names_row_and_field(tmp_path: Path) -> None:
    _bad(
        tmp_path,
        "file,theta_l,phi_l,theta_v,phi_v\nshots/img_0000.png,0,abc,0,0\n",
        r"phi_l: row 2: expected a number",
    )


def test_theta_out_of_range(tmp_path: Path) -> None:
    _bad(tmp_path, "file,theta_l,phi_l,theta_v,phi_v\nshots/img_0000.png,95,0,0,0\n", "theta 95")


def test_not_a_full_product(tmp_path: Path) -> None:
    text = "file,theta_l,phi_l,theta_v,phi_v\nshots/img_0000.png,0,0,0,0\n"
    text += "shots/img_0001.png,10,45,40,90\n"
    _bad(tmp_path, text, "missing 2 of 4 images")


def test_duplicates(tmp_path: Path) -> None:
    head = "file,theta_l,phi_l,theta_v,phi_v\n"
    _bad(tmp_path, head + "shots/img_0000.png,0,0,0,0\nshots/img_0000.png,0,0,40,90\n", "twice")
    _bad(tmp_path, head + "shots/img_0000.png,0,0,0,0\nshots/img_0001.png,0,0,0,0\n", "both")


def test_missing_image_and_escaping_path(tmp_path: Path) -> None:
    head = "file,theta_l,phi_l,theta_v,phi_v\n"
    _bad(tmp_path, head + "shots/nope.png,0,0,0,0\n", "no image 'shots/nope.png'")
    root, _ = _rig(tmp_path)
    (root / "directions.csv").write_text(head + "../outside.png,0,0,0,0\n")
    with pytest.raises(BtfquiltError, match="escaping"):
        bio.open(root)


def test_bad_json(tmp_path: Path) -> None:
    _bad(tmp_path, "{not json", "not valid JSON", kind="json")
    _bad(tmp_path, json.dumps({"images": 3}), "expected a list", kind="json")


def test_several_tables(tmp_path: Path) -> None:
    root, _ = _rig(tmp_path)
    (root / "directions.csv").rename(root / "a.csv")
    (root / "b.csv").write_text("x")
    with pytest.raises(BtfquiltError, match="several tables"):
        bio.open(root, "table")
