import numpy as np
import pytest
from tolerances import PCA_SUBSPACE, assert_close

from btfquilt.compress import LocalBlocks, fit_pca
from btfquilt.compress.quantize import dequantize, quantize
from btfquilt.errors import BtfquiltError


def _data(n: int = 3000, d: int = 200, rank: int = 6) -> np.ndarray:
    rng = np.random.default_rng(3)
    basis = np.linalg.qr(rng.normal(size=(d, rank)))[0].T
    scales = np.geomspace(10, 1, rank)[:, None]
    x = rng.normal(size=(n, rank)) @ (scales * basis) + 0.01 * rng.normal(size=(n, d)) + 2.0
    return x.astype(np.float32)


def test_streaming_methods_fit_the_same_model() -> None:
    x = _data()
    exact = fit_pca(LocalBlocks(x, 512), 6, method="exact")
    sub = fit_pca(LocalBlocks(x, 700), 6, method="subspace", power_iters=4, seed=5)
    assert_close(exact.mean, x.mean(axis=0, dtype=np.float64), "pca_mean")
    cos = np.abs(np.sum(exact.components * sub.components, axis=1))
    assert np.all(1 - cos < PCA_SUBSPACE)
    ref = np.linalg.svd(x - x.mean(0), full_matrices=False)[2][:6]
    assert np.all(1 - np.abs(np.sum(ref * exact.components, axis=1)) < PCA_SUBSPACE)
    # Deterministic: same seed, same bytes.
    again = fit_pca(LocalBlocks(x, 700), 6, method="subspace", power_iters=4, seed=5)
    assert again.components.tobytes() == sub.components.tobytes()


def test_pca_bad_counts() -> None:
    x = _data(50, 10)
    with pytest.raises(BtfquiltError, match="components"):
        fit_pca(LocalBlocks(x), 11)
    with pytest.raises(BtfquiltError, match="components"):
        fit_pca(LocalBlocks(x), 0)


def test_quantization_round_trip() -> None:
    x = _data(400, 8)
    q = quantize(x, "uint8")
    back = dequantize(q.data, q.offset, q.scale)
    step = q.scale / 255
    assert np.all(np.abs(back - x) <= step / 2 + 1e-6)
    h = quantize(x, "float16")
    assert h.data.dtype == np.float16
    with pytest.raises(BtfquiltError, match="float16"):
        quantize(np.array([[1e6]], np.float32), "float16")
