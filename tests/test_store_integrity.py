"""Corrupt stores are never read as valid: each damage is one line naming the file, exit 2.

A store of this version checksums every inner chunk (CRC-32C) and has a shard for every view,
so a missing, empty, truncated or bit-flipped shard is an error, as is a member that is not a
regular file (a symbolic link to a device, a FIFO, a folder) and metadata that is deeply nested,
truncated or declares what cannot be read. Stores written by older versions (no checksums, no
shards for all-zero views) still open and compress.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import zarr
import zarr.codecs

from btfquilt import btf as btf_module
from btfquilt.btf import describe_btf, describe_store, has_checksums, open_btf, verify_btf
from btfquilt.cli import main
from btfquilt.compress import compress, preset
from btfquilt.errors import BtfquiltError

VIEW = 5
SHARD = f"data/c/{VIEW}/0/0/0/0"
META = "data/zarr.json"


@pytest.fixture
def store(pebbles8_store, tmp_path) -> Path:
    """A copy of the sample (24 views) for one test to damage."""
    return Path(shutil.copytree(pebbles8_store, tmp_path / "S.btf.zarr"))


def run(capsys, *args):
    code = main([str(a) for a in args])
    out, err = capsys.readouterr()
    return code, out, err


# -- damage ------------------------------------------------------------------------------------


def _truncate(f: Path) -> None:
    f.write_bytes(f.read_bytes()[: f.stat().st_size // 2])


def _flip(f: Path) -> None:
    b = bytearray(f.read_bytes())
    i = len(b) // 2
    b[i] ^= 0xFF
    b[i + 1] ^= 0x5A
    f.write_bytes(bytes(b))


def _folder(f: Path) -> None:
    f.unlink()
    f.mkdir()


def _dev_zero(f: Path) -> None:
    f.unlink()
    f.symlink_to("/dev/zero")


def _edit(f: Path, edit) -> None:
    doc = json.loads(f.read_text())
    edit(doc)
    f.write_text(json.dumps(doc))


def _inner(doc):
    return doc["codecs"][0]["configuration"]


def _long_table(doc) -> None:
    doc["attributes"]["lights"].update(theta_deg=[10.0] * 70_000, phi_deg=[0.0] * 70_000)


def _nested(f: Path) -> None:
    """The document with 100000 nested lists inside (json.dumps itself would recurse)."""
    text = f.read_text()
    deep = "[" * 100_000 + "]" * 100_000
    f.write_text(text.replace('"attributes": {', f'"attributes": {{"deep": {deep}, ', 1))


SHARD_DAMAGE = {
    "shard deleted": lambda f: f.unlink(),
    "shard emptied": lambda f: f.write_bytes(b""),
    "shard a folder": _folder,
    "shard truncated": _truncate,
    "shard with 2 bytes flipped": _flip,
    "shard a symlink to /dev/zero": _dev_zero,
}

META_DAMAGE = {
    "group zarr.json nested 100000 deep": ("zarr.json", _nested),
    "zarr.json nested 100000 deep": (META, _nested),
    "unknown codec": (META, lambda f: _edit(f, lambda d: _inner(d)["codecs"][1].update(name="x"))),
    "object dtype": (META, lambda f: _edit(f, lambda d: d.update(data_type="object"))),
    "negative shape": (META, lambda f: _edit(f, lambda d: d["shape"].__setitem__(2, -8))),
    "huge shape": (META, lambda f: _edit(f, lambda d: d.update(shape=[24, 24, 10**12, 8, 3]))),
    "huge view": (META, lambda f: _edit(f, lambda d: d.update(shape=[24, 24, 60000, 60000, 3]))),
    "shape against the tables": (META, lambda f: _edit(f, lambda d: d["shape"].__setitem__(0, 9))),
    "too many views": (META, lambda f: _edit(f, lambda d: d["shape"].__setitem__(0, 70_000))),
    "too many directions in a table": ("zarr.json", lambda f: _edit(f, _long_table)),
    "bad inner chunks": (META, lambda f: _edit(f, lambda d: _inner(d).update(chunk_shape=[1]))),
    "truncated zarr.json": (META, _truncate),
    "truncated group zarr.json": ("zarr.json", _truncate),
    "zarr.json a symlink to /dev/zero": (META, _dev_zero),
}

FIELDS = {
    "unknown codec": "codecs",
    "object dtype": "data_type",
    "negative shape": "shape",
    "huge shape": "shape",
    "huge view": "shape",
    "shape against the tables": "views",
    "too many views": "shape",
    "too many directions in a table": "lights",
    "bad inner chunks": "codecs",
}


def _one_line_naming(err: str, name: Path) -> str:
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert str(name) in lines[0], lines[0]
    assert "Traceback" not in err
    return lines[0]


def _commands(store: Path, out: Path) -> list[list[str]]:
    return [
        ["info", "--verify", str(store)],
        ["compress", str(store), "-o", str(out / "m.btfc"), "--no-holdout", "--preset", "paper"],
    ]


@pytest.mark.parametrize("damage", list(SHARD_DAMAGE), ids=list(SHARD_DAMAGE))
def test_a_damaged_shard_is_one_line_naming_it(capsys, store, tmp_path, damage):
    SHARD_DAMAGE[damage](store / SHARD)
    out = tmp_path / "out"
    out.mkdir()
    for argv in _commands(store, out):
        code, stdout, err = run(capsys, *argv)
        assert code == 2, (argv, stdout, err)
        line = _one_line_naming(err, store / SHARD)
        assert f"view {VIEW}" in line
        assert stdout == ""
        assert list(out.iterdir()) == []


@pytest.mark.parametrize("damage", list(META_DAMAGE), ids=list(META_DAMAGE))
def test_damaged_metadata_is_one_line_naming_the_file(capsys, store, tmp_path, damage):
    member, fn = META_DAMAGE[damage]
    fn(store / member)
    out = tmp_path / "out"
    out.mkdir()
    for argv in _commands(store, out):
        code, stdout, err = run(capsys, *argv)
        assert code == 2, (argv, stdout, err)
        where = store if FIELDS.get(damage) in ("views", "lights") else store / member
        line = _one_line_naming(err, where)
        if damage in FIELDS:
            assert f": {FIELDS[damage]}: " in line, line
        assert stdout == ""
        assert list(out.iterdir()) == []


def test_a_missing_shard_is_not_read_as_zeros_by_preview(capsys, store, tmp_path):
    v = int(np.argmin(open_btf(store).views.theta))  # the overhead view, always shown
    shard = store / f"data/c/{v}/0/0/0/0"
    shard.unlink()
    code, stdout, err = run(capsys, "preview", store, "-o", tmp_path / "p.png")
    assert code == 2
    assert stdout == ""
    _one_line_naming(err, shard)
    assert not (tmp_path / "p.png").exists()


@pytest.mark.parametrize("member", [SHARD, META], ids=["shard", "zarr.json"])
def test_a_fifo_is_refused_without_hanging(store, tmp_path, member):
    (store / member).unlink()
    os.mkfifo(store / member)
    out = tmp_path / "out"
    out.mkdir()
    for argv in _commands(store, out):
        r = subprocess.run(
            [sys.executable, "-m", "btfquilt", *argv],
            capture_output=True,
            text=True,
            timeout=60,
        )
        assert r.returncode == 2, r.stderr
        line = _one_line_naming(r.stderr, store / member)
        assert "FIFO" in line
        assert r.stdout == ""
        assert list(out.iterdir()) == []


def test_the_intact_sample_passes_both_commands(capsys, store, tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    for argv in _commands(store, out):
        code, _, err = run(capsys, *argv)
        assert code == 0, (argv, err)
    assert (out / "m.btfc").exists()


def test_verify_reads_every_shard_and_gives_a_verdict(capsys, store):
    code, out, err = run(capsys, "info", "--verify", store, "--json")
    assert code == 0, err
    result = json.loads(out)
    assert result["shards"] == 24
    assert result["absent_shards"] == 0
    assert result["checksums"] is True
    assert result["verdict"].startswith("ok: 24 shards")


def test_verify_names_a_shard_of_non_finite_values(capsys, store):
    arr = zarr.open_array(store=str(store), path="data", mode="r+")
    arr[VIEW, 3, 2, 1, 0] = np.inf
    code, _, err = run(capsys, "info", "--verify", store)
    assert code == 2
    assert "non-finite" in _one_line_naming(err, store / SHARD)


def test_checksums_and_every_shard_are_written(tmp_path, small_dirs):
    data = np.zeros((len(small_dirs), len(small_dirs), 4, 4, 3), np.float32)
    data[1:] = 0.25  # view 0 all zeros: its shard is still written
    b = btf_module.BTF(data, small_dirs, small_dirs)
    path = b.save(tmp_path / "z.btf.zarr")
    assert (path / "data/c/0/0/0/0/0").is_file()
    opened = open_btf(path)
    assert has_checksums(opened)
    assert not has_checksums(b)
    np.testing.assert_array_equal(opened.view(0), 0)


# -- stores of older versions --------------------------------------------------------------------


def _old_store(sample: Path, path: Path, zero_view: int | None = None) -> Path:
    """The sample as written before checksums: chunks of one light, shards of a view, zstd, no
    CRC-32C, and no shard for an all-zero view (Zarr's default write_empty_chunks=False)."""
    src = zarr.open_group(store=str(sample), mode="r")
    data = np.asarray(src["data"][:])
    if zero_view is not None:
        data[zero_view] = 0
    _, nl, h, w, _ = data.shape
    group = zarr.open_group(store=str(path), mode="w", zarr_format=3)
    group.attrs.update({k: v for k, v in src.attrs.items() if k != "stats"})  # since version 1
    arr = group.create_array(
        "data",
        shape=data.shape,
        dtype=data.dtype,
        chunks=(1, 1, h, w, 3),
        shards=(1, nl, h, w, 3),
        compressors=zarr.codecs.BloscCodec(cname="zstd", clevel=1, shuffle="shuffle"),
        fill_value=0.0,
    )
    arr[:] = data
    return path


def test_an_older_store_still_opens_verifies_and_compresses(capsys, pebbles8_store, tmp_path):
    old = _old_store(pebbles8_store, tmp_path / "old.btf.zarr", zero_view=3)
    assert not (old / "data/c/3/0/0/0/0").exists()  # as older versions wrote it
    btf = open_btf(old)
    assert not has_checksums(btf)
    np.testing.assert_array_equal(btf.view(3), 0)
    np.testing.assert_array_equal(btf.view(4), open_btf(pebbles8_store).view(4))
    result = verify_btf(btf, progress=False)
    assert (result["shards"], result["absent_shards"], result["checksums"]) == (23, 1, False)
    assert "without checksums" in result["verdict"]
    assert describe_store(old) == describe_btf(btf)  # no statistics recorded: the views read
    model = compress(btf, preset("paper"))  # reads every view, the absent one as zeros
    assert model.size == btf.size
    # The command, on an older store without an all-zero view (whose PSNR of inf the report
    # cannot hold).
    old = _old_store(pebbles8_store, tmp_path / "old2.btf.zarr")
    out = tmp_path / "out"
    out.mkdir()
    for argv in _commands(old, out):
        code, _, err = run(capsys, *argv)
        assert code == 0, (argv, err)
    assert (out / "m.btfc").exists()


def test_an_older_store_still_refuses_a_shard_that_is_not_a_file(capsys, pebbles8_store, tmp_path):
    old = _old_store(pebbles8_store, tmp_path / "old.btf.zarr", zero_view=3)
    shard = old / SHARD
    _dev_zero(shard)
    code, _, err = run(capsys, "info", "--verify", old)
    assert code == 2
    assert "symbolic link" in _one_line_naming(err, shard)


def test_a_store_with_checksums_requires_every_shard(store):
    (store / SHARD).unlink()
    btf = open_btf(store)  # opening reads no shard
    btf.view(VIEW - 1)
    with pytest.raises(BtfquiltError, match=f"the shard of view {VIEW} is missing"):
        btf.view(VIEW)
    with pytest.raises(BtfquiltError, match=f"view {VIEW} is missing"):
        btf.tile(0, 4, 0, 4)
