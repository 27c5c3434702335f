import numpy as np
import pytest
from scipy.special import sph_harm_y
from tolerances import assert_close

from btfquilt.compress import Basis, hsh_eval, sh_eval, sh_index
from btfquilt.errors import BtfquiltError


def _sphere_quadrature(n: int, hemisphere: bool) -> tuple[np.ndarray, np.ndarray]:
    x, w = np.polynomial.legendre.leggauss(n)
    if hemisphere:
        z, w = (x + 1) / 2, w / 2
    else:
        z = x
    nphi = 2 * n
    phi = np.arange(nphi) * 2 * np.pi / nphi
    zz, pp = np.meshgrid(z, phi, indexing="ij")
    s = np.sqrt(1 - zz**2)
    dirs = np.stack([s * np.cos(pp), s * np.sin(pp), zz], -1).reshape(-1, 3)
    weights = np.outer(w, np.full(nphi, 2 * np.pi / nphi)).reshape(-1)
    return dirs, weights


def test_sh_known_values() -> None:
    x, y, z = 0.48, -0.6, 0.64
    y_ = sh_eval(np.array([[x, y, z]]), 3)[0]
    c1 = np.sqrt(3 / (4 * np.pi))
    assert_close(y_[0], 0.5 / np.sqrt(np.pi), "basis")
    # No Condon-Shortley phase: the degree-1 functions are +c y, +c z, +c x.
    assert_close(y_[1:4], [c1 * y, c1 * z, c1 * x], "basis")
    c2 = 0.5 * np.sqrt(15 / np.pi)
    assert_close(
        y_[4:9],
        [c2 * x * y, c2 * y * z, 0.25 * np.sqrt(5 / np.pi) * (3 * z * z - 1), c2 * x * z,
         0.5 * c2 * (x * x - y * y)],
        "basis",
    )  # fmt: skip


def test_sh_matches_scipy_without_condon_shortley() -> None:
    rng = np.random.default_rng(0)
    d = rng.normal(size=(50, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    y = sh_eval(d, 9)
    theta, phi = np.arccos(d[:, 2]), np.arctan2(d[:, 1], d[:, 0])
    for l in range(9):
        for m in range(-l, l + 1):
            c = sph_harm_y(l, abs(m), theta, phi)  # complex, with the Condon-Shortley phase
            if m == 0:
                ref = c.real
            else:
                ref = np.sqrt(2) * (-1) ** m * (c.real if m > 0 else c.imag)
            assert_close(y[:, sh_index(l, m)], ref, "basis_scipy")


@pytest.mark.parametrize("order", [1, 4, 8])
def test_sh_orthonormal_on_sphere(order: int) -> None:
    dirs, w = _sphere_quadrature(order + 2, hemisphere=False)
    y = sh_eval(dirs, order)
    assert_close((y * w[:, None]).T @ y, np.eye(order**2), "orthonormal")


@pytest.mark.parametrize("order", [1, 4, 8])
def test_hsh_orthonormal_on_hemisphere(order: int) -> None:
    dirs, w = _sphere_quadrature(order + 4, hemisphere=True)
    h = hsh_eval(dirs, order)
    assert_close((h * w[:, None]).T @ h, np.eye(order**2), "orthonormal")


def test_hsh_known_values() -> None:
    # H_0^0 = 1/sqrt(2 pi); H_1^0 = sqrt(3/(2 pi)) (2 cos(theta) - 1).
    z = 0.3
    d = np.array([[np.sqrt(1 - z * z), 0.0, z]])
    h = hsh_eval(d, 2)[0]
    assert_close(h[0], 1 / np.sqrt(2 * np.pi), "basis")
    assert_close(h[2], np.sqrt(3 / (2 * np.pi)) * (2 * z - 1), "basis")
    # H_1^1 = sqrt(3/(2 pi)) * 2 sqrt(z (1 - z)) cos(phi), phi = 0 here.
    assert_close(h[3], np.sqrt(3 / (2 * np.pi)) * 2 * np.sqrt(z * (1 - z)), "basis")


def test_sh_index_and_counts() -> None:
    assert [sh_index(l, m) for l in range(3) for m in range(-l, l + 1)] == list(range(9))
    assert Basis("hsh", 5).count == 25
    with pytest.raises(BtfquiltError, match="light_order"):
        Basis("sh", 0)
    with pytest.raises(BtfquiltError, match="basis"):
        Basis("wavelet", 3)
    with pytest.raises(BtfquiltError):
        sh_eval(np.array([[0.0, 0.0, 0.0]]), 2)
