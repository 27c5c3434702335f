import json

import numpy as np
import pytest
import zarr
from tolerances import assert_close
from zarr.storage import LocalStore

from btfquilt.btf import (
    BTF,
    LIGHT_CHUNK,
    BTFWriter,
    describe_btf,
    describe_store,
    open_btf,
    store_bytes,
)
from btfquilt.directions import ubo2003, uniform_hemisphere
from btfquilt.errors import BtfquiltError


def make_btf(rng, nv=5, nl=4, h=24, w=20) -> BTF:
    data = rng.random((nv, nl, h, w, 3), dtype=np.float32)
    return BTF(
        data,
        uniform_hemisphere(nv),
        uniform_hemisphere(nl),
        "test",
        provenance={"made": "by the test"},
    )


@pytest.mark.parametrize("dtype", ["float32", "float16"])
def test_round_trip(tmp_path, rng, dtype):
    btf = make_btf(rng)
    path = btf.save(tmp_path / "a.btf.zarr", dtype=dtype)
    back = open_btf(path)
    assert back.is_lazy and back.shape == btf.shape and back.name == "test"
    assert back.views == btf.views and back.lights == btf.lights
    assert back.provenance == {"made": "by the test"}
    assert str(back.data.dtype) == dtype
    assert_close(back.load().data, btf.data, dtype)
    assert_close(back.view(2), btf.data[2], dtype)
    assert_close(back.light(3), btf.data[:, 3], dtype)
    assert_close(back.tile(4, 9, 2, 7), btf.data[:, :, 4:9, 2:7], dtype)
    assert back.read(1, 2).dtype == np.float32
    assert store_bytes(path) > 0


class CountingStore(LocalStore):
    """A LocalStore that counts the bytes it hands out."""

    bytes_read = 0

    async def get(self, key, prototype, byte_range=None):
        buf = await super().get(key, prototype, byte_range)
        if buf is not None and key.startswith("data/c"):
            CountingStore.bytes_read += len(buf)
        return buf


@pytest.mark.parametrize(
    ("select", "fraction"),
    [
        (lambda a: a[3], 1 / 4),  # one view of 4
        (lambda a: a[:, 2], 1 / 2),  # one light: its group, the first of 2
        (lambda a: a[:, :, 128:256, 0:128], 1 / 4),  # one tile of 2 x 2
    ],
)
def test_partial_reads_touch_only_their_chunks(tmp_path, rng, select, fraction):
    nv, nl, h = 4, 2 * LIGHT_CHUNK, 256
    data = rng.random((nv, nl, h, h, 3), dtype=np.float32)
    BTF(data, uniform_hemisphere(nv), uniform_hemisphere(nl)).save(tmp_path / "b.btf.zarr")
    arr = zarr.open_group(store=CountingStore(str(tmp_path / "b.btf.zarr")), mode="r")["data"]
    total = store_bytes(tmp_path / "b.btf.zarr" / "data" / "c")
    CountingStore.bytes_read = 0
    assert_close(select(arr), select(data), "float16")
    # The chunks asked for, plus the shard indexes (a few hundred bytes each).
    assert 0 < CountingStore.bytes_read < fraction * total * 1.05 + nv * 1024


def test_layout_one_shard_per_view(tmp_path, rng):
    path = make_btf(rng, nv=3).save(tmp_path / "c.btf.zarr")
    arr = open_btf(path).data
    assert arr.shards == (1, 4, 24, 20, 3)
    assert arr.chunks == (1, 4, 24, 20, 3)  # all 4 lights: fewer than LIGHT_CHUNK
    attrs = json.loads((path / "zarr.json").read_text())["attributes"]
    assert attrs["btfquilt"] == {"format": "btf", "version": 1}
    assert attrs["color_space"] == "linear-srgb"
    assert len(attrs["views"]["theta_deg"]) == 3


def test_existing_output_is_refused_without_force(tmp_path, rng):
    btf = make_btf(rng)
    path = btf.save(tmp_path / "d.btf.zarr")
    with pytest.raises(BtfquiltError, match="already exists"):
        btf.save(path)
    other = make_btf(np.random.default_rng(5))
    other.save(path, force=True, dtype="float32")
    np.testing.assert_array_equal(open_btf(path).load().data, other.data)
    assert [p.name for p in tmp_path.iterdir()] == ["d.btf.zarr"]


def test_failed_write_leaves_nothing(tmp_path, rng):
    btf = make_btf(rng)
    path = tmp_path / "e.btf.zarr"
    with pytest.raises(RuntimeError), BTFWriter(path, btf.views, btf.lights, btf.size) as w:
        w.write_view(0, btf.data[0])
        raise RuntimeError("interrupted")
    assert list(tmp_path.iterdir()) == []
    with pytest.raises(BtfquiltError, match=r"views \[1, 2, 3, 4\] were never written"):
        with BTFWriter(path, btf.views, btf.lights, btf.size) as w:
            w.write_view(0, btf.data[0])
    assert list(tmp_path.iterdir()) == []


def test_failed_overwrite_keeps_the_old_output(tmp_path, rng):
    btf = make_btf(rng)
    path = btf.save(tmp_path / "f.btf.zarr", dtype="float32")
    with pytest.raises(RuntimeError), BTFWriter(path, btf.views, btf.lights, btf.size, force=True):
        raise RuntimeError("interrupted")
    np.testing.assert_array_equal(open_btf(path).load().data, btf.data)
    assert [p.name for p in tmp_path.iterdir()] == ["f.btf.zarr"]


def test_writer_refuses_bad_blocks(tmp_path, rng):
    btf = make_btf(rng)
    bad = btf.data[0].copy()
    bad[0, 0, 0, 0] = np.nan
    with BTFWriter(tmp_path / "g.btf.zarr", btf.views, btf.lights, btf.size) as w:
        with pytest.raises(BtfquiltError, match="view 0: non-finite"):
            w.write_view(0, bad)
        with pytest.raises(BtfquiltError, match="overflow float16"):
            w.write_view(0, btf.data[0] * 1e5)
        with pytest.raises(BtfquiltError, match=r"expected shape \(4, 24, 20, 3\)"):
            w.write_view(0, btf.data[0, :, :5])
        for i in range(5):
            w.write_view(i, btf.data[i])


def test_in_memory_validation(rng):
    views = uniform_hemisphere(3)
    with pytest.raises(BtfquiltError, match=r"expected shape \(view, light, row, col, 3\)"):
        BTF(np.zeros((3, 3, 4, 4), np.float32), views, views)
    with pytest.raises(BtfquiltError, match="views: 3 views in the data but 81 in the table"):
        BTF(np.zeros((3, 3, 4, 4, 3), np.float32), ubo2003(), views)
    with pytest.raises(BtfquiltError, match="expected dtype float16 or float32"):
        BTF(np.zeros((3, 3, 4, 4, 3), np.int32), views, views)
    with pytest.raises(BtfquiltError, match="non-finite"):
        BTF(np.full((3, 3, 4, 4, 3), np.inf, np.float32), views, views)
    with pytest.raises(BtfquiltError, match="colour space"):
        BTF(np.zeros((3, 3, 4, 4, 3), np.float32), views, views, color_space="xyz")


def _edit_attrs(path, edit):
    meta = path / "zarr.json"
    doc = json.loads(meta.read_text())
    edit(doc["attributes"])
    meta.write_text(json.dumps(doc))


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (lambda a: a.pop("btfquilt"), "btfquilt: not a btfquilt BTF store"),
        (lambda a: a["btfquilt"].update(version=2), "version 2 is newer"),
        (lambda a: a["btfquilt"].update(version="1"), "integer format version"),
        (lambda a: a.pop("views"), "views: expected a table"),
        (lambda a: a["lights"].update(theta_deg=[0, 10, 20, 95]), r"lights: .*\[0, 90\]"),
        (lambda a: a["lights"].update(theta_deg=["a", 1, 2, 3]), "lights: not a numeric"),
        (
            lambda a: a["views"].update(theta_deg=[0, 1], phi_deg=[0, 1]),
            "views: 5 views in the data",
        ),
        (lambda a: a.update(color_space="aces"), "color_space"),
        (lambda a: a.update(provenance=[1]), "provenance: expected an object"),
    ],
)
def test_bad_stores_are_refused_with_the_field_named(tmp_path, rng, edit, message):
    path = make_btf(rng).save(tmp_path / "h.btf.zarr")
    _edit_attrs(path, edit)
    with pytest.raises(BtfquiltError, match=message) as e:
        open_btf(path)
    assert str(path) in str(e.value)


def test_info_reads_the_statistics_its_writer_recorded(tmp_path, rng):
    path = make_btf(rng).save(tmp_path / "s.btf.zarr")
    described = describe_store(path)
    assert described == describe_btf(open_btf(path))  # the views, read
    assert described["max"] == float(open_btf(path).load().data.max())
    _edit_attrs(path, lambda a: a["stats"].update(min=1e9))
    with pytest.raises(BtfquiltError, match=r"stats: expected .*min <= mean <= max") as e:
        describe_store(path)
    assert str(path) in str(e.value)


def test_missing_and_foreign_paths(tmp_path):
    with pytest.raises(BtfquiltError, match="no such file"):
        open_btf(tmp_path / "nothing.btf.zarr")
    (tmp_path / "plain").mkdir()
    with pytest.raises(BtfquiltError, match="plain"):
        open_btf(tmp_path / "plain")


def test_non_finite_values_on_disk_are_caught_on_read(tmp_path, rng):
    path = make_btf(rng).save(tmp_path / "i.btf.zarr", dtype="float32")
    arr = zarr.open_group(store=str(path), mode="r+")["data"]
    arr[2, 1, 3, 4, 0] = np.nan
    btf = open_btf(path)
    btf.view(0)  # other views read fine
    with pytest.raises(BtfquiltError, match=r"non-finite values .* in view 2"):
        btf.view(2)
