"""The tiled (Dask) path: the same model as the in-memory path, locally and on a real cluster
whose workers have less memory than the dense input."""

import json
import logging

import numpy as np
import pytest
from tolerances import TILED_VS_MEMORY, TILED_VS_MEMORY_8BIT, assert_close

from btfquilt.btf import BTF, open_btf
from btfquilt.cli import main
from btfquilt.compress import compress, model_errors, preset
from btfquilt.compress._arithmetic import tiles_for, view_sample
from btfquilt.compress.tiled import compress_tiled
from btfquilt.errors import BtfquiltError

STAGES = {"view_stage": "pca", "view_components": 8, "texel_stage": "pca",
          "texel_components": 10, "quantization": "uint8"}  # fmt: skip


def _close(a, b) -> None:
    """Same model up to summation order: 8-bit codes may flip by one step where a value lies on
    a rounding boundary; the reconstructions agree in RMS (within the 8-bit step for codes)."""
    ca, cb = np.asarray(a.coefficients), np.asarray(b.coefficients)
    tol = TILED_VS_MEMORY
    if ca.dtype == np.uint8:
        diff = np.abs(ca.astype(int) - cb.astype(int))
        assert diff.max() <= 1 and diff.mean() < 1e-2
        tol = TILED_VS_MEMORY_8BIT
    ra, rb = a.reconstruct().data, b.reconstruct().data
    scale = float(np.abs(ra).max())
    assert np.sqrt(np.mean((ra - rb) ** 2)) <= tol * scale


def test_tiles_cover_the_texture_once(smooth_btf: BTF) -> None:
    tiles = tiles_for(smooth_btf, 4)
    seen = np.zeros(smooth_btf.size, int)
    for r0, r1, c0, c1 in tiles:
        seen[r0:r1, c0:c1] += 1
    assert np.all(seen == 1) and len(tiles) == 3 * 3
    picked = view_sample(tiles)
    assert len({i for i, _ in picked}) == len(picked) and [s for _, s in picked] == [1] * 9
    with pytest.raises(BtfquiltError, match="tile"):
        tiles_for(smooth_btf, 0)


def test_view_sample_takes_every_column() -> None:
    """The view statistics' stride shares no factor with the tile width: the texels taken shift
    from row to row, so every column of the tile is sampled (a stride of 4 took every 4th)."""
    tiles = [(r, r + 128, c, c + 128) for r in (0, 128) for c in (0, 128)]
    [(i, stride)] = view_sample(tiles)
    assert i == 0 and stride == 3  # 16384 texels // 4096 = 4 -> 3
    cols = np.arange(128 * 128)[::stride] % 128
    assert len(cols) >= 4096 and set(cols.tolist()) == set(range(128))
    assert view_sample([(0, 200, 0, 75)]) == [(0, 2)]  # 15000 // 4096 = 3, a factor of 75


def test_tiled_matches_in_memory(pebbles16_24) -> None:
    btf = open_btf(pebbles16_24)
    cfg = preset("paper").with_(light_order=3, **STAGES)
    ref = compress(btf, cfg)
    got = compress_tiled(btf, cfg, tile=8)  # 4 tiles, on 2 threads
    assert got.coefficients.dtype == ref.coefficients.dtype
    _close(got, ref)
    again = compress_tiled(btf, cfg, tile=8)
    assert again.coefficients.tobytes() == got.coefficients.tobytes()  # deterministic


def test_tiled_cli(pebbles16_24, tmp_path, capsys) -> None:
    btf = open_btf(pebbles16_24)
    fit = list(range(0, 24, 2))
    cfg = preset("paper").with_(light_order=3)
    memory = compress(btf, cfg)
    _close(compress_tiled(btf, cfg, light_index=fit), compress(btf, cfg, light_index=fit))
    out = tmp_path / "t.btfc"
    args = ["compress", str(pebbles16_24), "-o", str(out), "--preset", "paper", "--light-order",
            "3", "--no-holdout", "--json", "--scheduler", "threads", "--tile", "8"]  # fmt: skip
    assert main(args) == 0
    tiled = json.loads(capsys.readouterr().out)
    assert_close(tiled["psnr"], model_errors(memory, btf).psnr(), "psnr_db")
    bad = tmp_path / "x.btfc"
    assert main([*args[:3], str(bad), *args[4:-4], "--scheduler", "nonsense://x"]) == 2
    assert "--scheduler" in capsys.readouterr().err and not bad.exists()


@pytest.mark.slow
def test_local_cluster_with_less_memory_than_the_input(store80, pebbles16_24) -> None:
    """The 80 x 80 store (conftest): 504 MB dense as float32, more than a worker's memory."""
    distributed = pytest.importorskip("distributed")
    path, dense_bytes = store80
    limit = 460 * 2**20  # a worker holds up to 280 MiB with btfquilt's kernels compiled
    assert limit < dense_bytes
    btf = open_btf(path)
    cfg = preset("paper").with_(light_order=3, **STAGES)
    logging.getLogger("distributed").setLevel(logging.ERROR)
    with (
        distributed.LocalCluster(
            n_workers=2, threads_per_worker=1, memory_limit=limit, processes=True,
            dashboard_address=":0", silence_logs=logging.ERROR,  # any free port: 8787 may be taken
        ) as cluster,
        distributed.Client(cluster) as client,
    ):  # fmt: skip
        before = set(client.scheduler_info()["workers"])
        got = compress_tiled(btf, cfg, client=client, tile=40)
        # No worker went over its limit: the nanny would have restarted it (new address).
        assert set(client.scheduler_info()["workers"]) == before
    _close(got, compress(btf, cfg))
    with pytest.raises(BtfquiltError, match="store"):  # a store loaded into memory (a small one)
        compress_tiled(open_btf(pebbles16_24).load(), cfg, client=object())
