import numpy as np
import pytest
from tolerances import FIT_REGULARIZED, TOL, assert_close

from btfquilt.compress import Basis, fit_matrix, fit_values
from btfquilt.directions import DirectionSet, ubo2003, uniform_hemisphere
from btfquilt.errors import BtfquiltError


@pytest.mark.parametrize("kind", ["sh", "hsh"])
def test_fit_recovers_a_known_expansion(kind: str) -> None:
    """Values made from known coefficients at scattered (non-quadrature) directions come back."""
    rng = np.random.default_rng(1)
    basis = Basis(kind, 4)
    lights = ubo2003()
    coef = rng.normal(size=(16, 5))
    values = basis(lights.vectors) @ coef
    assert_close(fit_values(values, basis, lights, 0.0), coef, "fit_exact")
    # The default regularization damps high degrees only mildly on content that decays with
    # degree, as reflectance does.
    smooth = coef / (1.0 + basis.degrees[:, None]) ** 2
    values = basis(lights.vectors) @ smooth
    got = fit_values(values, basis, lights, 1e-4)
    rel = np.linalg.norm(basis(lights.vectors) @ got - values) / np.linalg.norm(values)
    assert rel < FIT_REGULARIZED


def test_fit_beats_naive_projection() -> None:
    """Naive projection (sum of values times basis, equal-area weights) is biased on UBO2003."""
    basis = Basis("sh", 3)
    lights = ubo2003()
    f = 1.0 + lights.vectors[:, 2] ** 2  # inside SH order 3
    ls = fit_values(f, basis, lights, 0.0)
    naive = basis(lights.vectors).T @ f * (2 * np.pi / len(lights))
    err_ls = np.abs(basis(lights.vectors) @ ls - f).max()
    err_naive = np.abs(basis(lights.vectors) @ naive - f).max()
    assert err_ls < TOL["fit_exact"]["atol"] < err_naive


def test_underdetermined_and_rank_deficient() -> None:
    with pytest.raises(BtfquiltError, match="underdetermined"):
        fit_matrix(Basis("sh", 6), uniform_hemisphere(30))
    ring = DirectionSet.from_degrees("ring", [45.0] * 12, list(np.arange(12) * 30.0))
    with pytest.raises(BtfquiltError, match="rank-deficient"):
        fit_matrix(Basis("sh", 3), ring)
    with pytest.raises(BtfquiltError, match="regularization"):
        fit_matrix(Basis("sh", 2), ubo2003(), -1.0)
