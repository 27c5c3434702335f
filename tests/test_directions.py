import numpy as np
import pytest
from tolerances import assert_close

from btfquilt.directions import (
    DirectionSet,
    direction_set,
    from_theta_phi,
    hemisphere_to_square,
    square_to_hemisphere,
    to_theta_phi,
    ubo2003,
    ubo2014,
    uniform_hemisphere,
)
from btfquilt.errors import BtfquiltError


def rings(d: DirectionSet) -> dict[float, int]:
    t, counts = np.unique(np.round(np.degrees(d.theta), 6), return_counts=True)
    return dict(zip(t.tolist(), counts.tolist(), strict=True))


def test_ubo2003_rings():
    d = ubo2003()
    assert len(d) == 81
    assert rings(d) == {0.0: 1, 15.0: 6, 30.0: 12, 45.0: 18, 60.0: 20, 75.0: 24}
    theta, phi = d.degrees()
    # Ring at 45 degrees: 18 azimuths 20 degrees apart from 0.
    assert phi[1 + 6 + 12 : 1 + 6 + 12 + 18] == [20.0 * k for k in range(18)]
    assert theta[0] == 0.0


def test_ubo2014_rings():
    d = ubo2014()
    assert len(d) == 151
    assert rings(d) == {
        0.0: 1,
        11.0: 6,
        23.5: 12,
        30.0: 12,
        37.5: 12,
        45.0: 18,
        52.5: 18,
        60.0: 24,
        67.5: 24,
        75.0: 24,
    }


@pytest.mark.parametrize("n", [1, 2, 50, 1000])
def test_uniform_hemisphere_is_spread_evenly(n):
    d = uniform_hemisphere(n)
    assert len(d) == n
    assert np.all(d.vectors[:, 2] > 0)
    if n >= 50:
        # Equal area: the mean of z over the hemisphere is 1/2; the nearest-neighbour angles are
        # all within a factor of two of each other.
        assert abs(d.vectors[:, 2].mean() - 0.5) < 1 / n
        cos = d.vectors @ d.vectors.T
        np.fill_diagonal(cos, -1)
        nn = np.arccos(cos.max(axis=1))
        assert nn.max() / nn.min() < 2.0


def test_theta_phi_round_trip(rng):
    theta = rng.uniform(0, np.pi / 2, 200)
    phi = rng.uniform(0, 2 * np.pi, 200)
    v = from_theta_phi(theta, phi)
    assert_close(np.linalg.norm(v, axis=1), 1, "float64")
    t2, p2 = to_theta_phi(v)
    assert_close(t2, theta, "directions")
    assert_close(p2, phi, "directions")


def test_convention_axes():
    # theta from +z, phi from +x towards +y.
    assert_close(from_theta_phi(np.pi / 2, 0), [1, 0, 0], "one_rounding")
    assert_close(from_theta_phi(np.pi / 2, np.pi / 2), [0, 1, 0], "one_rounding")
    assert_close(from_theta_phi(0, 1.0), [0, 0, 1], "one_rounding")
    assert to_theta_phi([0, 0, 1])[1] == 0.0


def test_square_parameterization_round_trip_and_equal_area(rng):
    d = uniform_hemisphere(3000).vectors
    uv = hemisphere_to_square(d)
    assert uv.min() >= 0 and uv.max() <= 1
    assert_close(square_to_hemisphere(uv), d, "geometry")
    g = rng.random((500, 2))
    assert_close(hemisphere_to_square(square_to_hemisphere(g)), g, "geometry")
    # Equal area: equal-area directions fill the four quadrants of the square evenly.
    counts = np.histogram2d(uv[:, 0], uv[:, 1], bins=2, range=[[0, 1], [0, 1]])[0]
    assert_close(counts / len(d), 0.25, "quadrant_share")
    assert_close(hemisphere_to_square([[0, 0, 1]]), [[0.5, 0.5]], "one_rounding")


def test_nearest_matches_brute_force(rng):
    d = ubo2003()
    q = uniform_hemisphere(500).vectors
    angles = np.arccos(np.clip(q @ d.vectors.T, -1, 1))
    np.testing.assert_array_equal(d.nearest(q), angles.argmin(axis=1))


@pytest.mark.parametrize(
    ("make", "margin_deg", "face_deg"),
    [(ubo2003, 4, 25), (ubo2014, 4, 25), (lambda: uniform_hemisphere(40), 30, 60)],
)
def test_enclosing_is_exact_at_samples_and_barycentric_between(make, margin_deg, face_deg):
    d = make()
    idx, w = d.enclosing(d.vectors)
    best = w.argmax(axis=1)
    np.testing.assert_array_equal(idx[np.arange(len(d)), best], np.arange(len(d)))
    assert_close(w.max(axis=1), 1.0, "directions")

    q = uniform_hemisphere(2000).vectors
    idx, w = d.enclosing(q)
    assert idx.shape == w.shape == (2000, 3)
    assert w.min() >= 0
    assert_close(w.sum(axis=1), 1.0, "geometry")
    # Inside the sampled cap, the weighted vertices point along the query.
    p = np.einsum("mk,mkj->mj", w, d.vectors[idx])
    p /= np.linalg.norm(p, axis=1, keepdims=True)
    inside = q[:, 2] > np.cos(d.theta.max() - np.radians(margin_deg))
    assert_close(p[inside], q[inside], "directions")
    # The directions used are near the query (within the largest face).
    cos = np.sum(q[:, None, :] * d.vectors[idx], axis=2)
    assert np.all(cos[w > 0] > np.cos(np.radians(face_deg)))


def test_enclosing_below_the_lowest_ring_clamps_to_it():
    d = ubo2003()
    q = from_theta_phi(np.radians([85.0, 90.0]), np.radians([7.5, 100.0]))
    idx, w = d.enclosing(q)
    for row_i, row_w in zip(idx, w, strict=True):
        used = row_i[row_w > 1e-12]
        assert len(used) >= 1
        assert_close(np.degrees(d.theta[used]), 75.0, "float64")
    assert np.all(idx < len(d))


def test_enclosing_table_shape_and_centre():
    idx, w = ubo2003().enclosing_table(16)
    assert idx.shape == w.shape == (16, 16, 3)
    assert_close(w.sum(axis=-1), 1.0, "geometry")


def test_direction_set_by_name():
    assert len(direction_set("ubo2003")) == 81
    assert len(direction_set("ubo2014")) == 151
    assert len(direction_set("uniform-12")) == 12
    with pytest.raises(BtfquiltError, match="ubo2003, ubo2014 or uniform-N"):
        direction_set("ubo2000")


@pytest.mark.parametrize(
    ("theta", "phi", "message"),
    [
        ([0, 100], [0, 0], r"\[0, 90\]"),
        ([0, np.nan], [0, 0], "finite"),
        ([10, 10], [5, 365], "are the same"),
        ([0, 10, 20], [0, 0], "one length"),
    ],
)
def test_bad_tables_are_refused(theta, phi, message):
    with pytest.raises(BtfquiltError, match=message):
        DirectionSet.from_degrees(
            "t", theta, phi[: len(theta)] if message != "one length" else phi[:2]
        )


def test_below_horizon_refused():
    with pytest.raises(BtfquiltError, match="upper hemisphere"):
        DirectionSet("t", np.array([[0.0, 0.0, -1.0]]))
