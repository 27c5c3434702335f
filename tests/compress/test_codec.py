import numpy as np
import pytest
from tolerances import FLOAT16_REL, HELDOUT_BELOW_CEILING_DB, assert_close

from btfquilt.btf import BTF, open_btf
from btfquilt.color import linear_to_srgb
from btfquilt.compress import CompressionConfig, compress, model_errors, preset
from btfquilt.compress.config import payload_bytes, texel_components_for_ratio
from btfquilt.compress.metrics import holdout_split, interpolation_errors
from btfquilt.errors import BtfquiltError


def test_paper_preset_recovers_a_function_inside_the_basis(smooth_btf: BTF) -> None:
    cfg = preset("paper").with_(light_order=3, regularization=0.0)
    m = compress(smooth_btf, cfg)
    rec = m.reconstruct().data
    scale = float(np.abs(smooth_btf.data).max())
    assert np.abs(rec - smooth_btf.data).max() < FLOAT16_REL * scale
    assert m.coefficients.dtype == np.float16


@pytest.fixture(scope="module")
def paper_psnr(pebbles16_24) -> float:
    """The PSNR of the paper's preset (no view or texel stage) on the 24-direction pebbles: what
    the stages are compared with, computed once."""
    btf = open_btf(pebbles16_24)
    return model_errors(compress(btf, preset("paper")), btf).psnr()


@pytest.mark.parametrize(
    "changes",
    [
        {},
        {"view_stage": "pca", "view_components": 8},
        {"texel_stage": "pca", "texel_components": 6},
        {"view_stage": "pca", "view_components": 8, "texel_stage": "pca",
         "texel_components": 6, "quantization": "uint8"},
        {"basis": "hsh", "transfer": "srgb", "quantization": "uint8"},
    ],
)  # fmt: skip
def test_each_stage_decodes_consistently(pebbles16_24, paper_psnr, changes) -> None:
    btf = open_btf(pebbles16_24)
    cfg = preset("paper").with_(**changes)
    m = compress(btf, cfg)
    # evaluate() at sample directions equals the per-view reconstruction.
    rng = np.random.default_rng(2)
    n = 64
    r, c = rng.integers(0, 16, n), rng.integers(0, 16, n)
    vi, li = rng.integers(0, len(btf.views), n), rng.integers(0, len(btf.lights), n)
    got = m.evaluate(r, c, btf.views.vectors[vi], btf.lights.vectors[li])
    ref = np.stack(
        [m.reconstruct_view(int(v))[l, rr, cc] for v, l, rr, cc in zip(vi, li, r, c, strict=True)]
    )
    assert_close(got, ref, "decode")
    # The error reported is the reconstruction's, as metrics.py defines PSNR; a projection
    # (PCA) or coarser codes only drop detail of the plain fit.
    psnr = model_errors(m, btf).psnr()
    assert_close(psnr, _psnr_by_definition(m, btf), "psnr_db")
    if {"view_stage", "texel_stage"} & set(changes):
        assert psnr < paper_psnr


def _psnr_by_definition(model, btf: BTF) -> float:
    """Linear RGB clipped to [0, 1], sRGB-encoded, ``10 log10(1 / MSE)`` over every sample."""

    def shown(x: np.ndarray) -> np.ndarray:
        return linear_to_srgb(np.clip(x, 0.0, 1.0)).astype(np.float64)

    mse = np.mean((shown(model.reconstruct().data) - shown(btf.load().data)) ** 2)
    return float(10 * np.log10(1.0 / mse))


def test_stages_trade_size_for_error(pebbles16_24, paper_psnr) -> None:
    btf = open_btf(pebbles16_24)
    base = preset("paper")
    full = paper_psnr
    few = base.with_(texel_stage="pca", texel_components=2, quantization="uint8")
    many = base.with_(texel_stage="pca", texel_components=40, quantization="uint8")
    p_few = model_errors(compress(btf, few), btf).psnr()
    p_many = model_errors(compress(btf, many), btf).psnr()
    assert p_few < p_many < full + 0.2
    assert payload_bytes(few, btf.shape) < payload_bytes(many, btf.shape)
    # sRGB-domain fitting lowers the error a viewer sees.
    assert model_errors(compress(btf, base.with_(transfer="srgb")), btf).psnr() > full


def test_continuous_view_interpolation(pebbles16) -> None:
    """Between view samples the decoder blends the 3 enclosing samples' values."""
    btf = open_btf(pebbles16)
    m = compress(btf, preset("paper"))
    v = btf.views
    mid = v.vectors[1] + v.vectors[7] + v.vectors[8]
    mid /= np.linalg.norm(mid)
    idx, w = v.enclosing(mid[None])
    light = btf.lights.vectors[[20]]
    got = m.evaluate([3], [4], mid[None], light)
    ref = sum(w[0, i] * m.reconstruct_view(int(idx[0, i]))[20, 3, 4] for i in range(3))
    assert_close(got[0], ref, "decode")


def test_target_ratio_sets_components(pebbles16) -> None:
    btf = open_btf(pebbles16)
    cfg = preset("paper").with_(texel_stage="pca", quantization="uint8", target_ratio=20.0)
    m = texel_components_for_ratio(cfg, btf.shape, 20.0)
    assert payload_bytes(cfg.with_(texel_components=m), btf.shape) <= np.prod(btf.shape) / 20
    assert payload_bytes(cfg.with_(texel_components=m + 1), btf.shape) > np.prod(btf.shape) / 20


def test_heldout_and_ceiling(pebbles16) -> None:
    btf = open_btf(pebbles16)
    fit, held = holdout_split(btf.lights)
    assert len(held) > 5 and len(set(fit) & set(held)) == 0
    ceiling = interpolation_errors(btf, fit, held).psnr()
    m = compress(btf, preset("paper"), light_index=fit.tolist())
    assert len(m.lights) == len(fit)
    held_psnr = model_errors(m, btf, held).psnr()
    # Between fitted lights the fit predicts nearly as well as interpolating the raw samples
    # does, and not better: that is the ceiling, the quality of keeping the raw data.
    assert ceiling - HELDOUT_BELOW_CEILING_DB < held_psnr < ceiling


def test_bad_input(smooth_btf: BTF) -> None:
    bad = smooth_btf.data.copy()
    bad[3, 4, 1, 1, 0] = np.nan
    with pytest.raises(BtfquiltError, match="non-finite"):
        BTF(bad, smooth_btf.views, smooth_btf.lights)
    with pytest.raises(BtfquiltError, match="underdetermined"):
        compress(smooth_btf, preset("paper").with_(light_order=10))
    with pytest.raises(BtfquiltError, match="light_order"):
        CompressionConfig(light_order=40)
    with pytest.raises(BtfquiltError, match="view_components"):
        compress(smooth_btf, preset("paper").with_(view_stage="pca", view_components=90))
    with pytest.raises(BtfquiltError, match="texel_components"):
        compress(smooth_btf, preset("paper").with_(texel_stage="pca", texel_components=500))
    with pytest.raises(BtfquiltError, match="preset"):
        preset("huge")


def test_nan_in_store_is_caught_while_reading(tmp_path, smooth_btf: BTF) -> None:
    from btfquilt.btf import BTFWriter

    path = tmp_path / "nan.btf.zarr"
    with BTFWriter(path, smooth_btf.views, smooth_btf.lights, smooth_btf.size) as w:
        for i in range(len(smooth_btf.views)):
            w.write_view(i, smooth_btf.data[i])
    import zarr

    arr = zarr.open_array(str(path / "data"), mode="r+")
    arr[5, 2, 0, 0, 1] = np.inf
    with pytest.raises(BtfquiltError, match="non-finite"):
        compress(open_btf(path), preset("paper"))


def test_compress_leaves_an_in_memory_btf_unchanged(pebbles16_24) -> None:
    btf = open_btf(pebbles16_24).load()
    before = btf.data.copy()
    cfg = preset("balanced").with_(
        light_order=4, view_components=12, target_ratio=None, texel_components=8
    )
    compress(btf, cfg)
    np.testing.assert_array_equal(btf.data, before)  # the sRGB transfer works on copies


@pytest.mark.parametrize("batch", [1, 7, 24])
def test_view_batches_project_every_view_once(pebbles16_24, monkeypatch, batch) -> None:
    """The streamed projection onto the view basis, a batch of views at a time (the last one
    short), equals projecting every view's light coefficients at once."""
    from btfquilt.compress import fit_matrix, memory
    from btfquilt.compress._arithmetic import fit_view, view_basis

    btf = open_btf(pebbles16_24)
    cfg = preset("balanced").with_(light_order=4)  # within the 24 lights
    p = fit_matrix(cfg.light_basis, btf.lights).astype(np.float32)
    u = view_basis(memory.view_gram(btf, p, None, "srgb", False), 12)
    every = np.stack([fit_view(btf, v, p, None, "srgb") for v in range(24)], axis=1)
    ref = np.einsum("vj,nvkc->njkc", u, every).reshape(len(every), -1)
    monkeypatch.setattr(memory, "VIEW_BATCH", batch)
    got = memory.texel_vectors(btf, p, None, "srgb", u, False)
    assert_close(got, ref, "float32_sums", scale=float(np.abs(ref).max()))
