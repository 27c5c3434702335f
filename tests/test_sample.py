"""The virtual gonioreflectometer: physical sanity, and the effects that make a BTF a BTF."""

import numpy as np
import pytest
from tolerances import HEMISPHERE_QUADRATURE, assert_close

from btfquilt.directions import DirectionSet, from_theta_phi, ubo2003, uniform_hemisphere
from btfquilt.errors import BtfquiltError
from btfquilt.sample import (
    MATERIALS,
    Gonioreflectometer,
    MaterialMaps,
    make_material,
    sample_material,
)
from btfquilt.sample.thinfilm import film_reflectance, film_table


def flat(n=4, albedo=0.5, alpha=0.3, f0=0.04, film=0.0, height=None) -> MaterialMaps:
    h = np.zeros((n, n)) if height is None else height
    n = h.shape[0]
    return MaterialMaps(
        h,
        np.full((n, n, 3), albedo),
        np.full((n, n), alpha),
        np.full((n, n, 3), f0),
        np.full((n, n), film),
    )


def one(theta_deg, phi_deg, name="d") -> DirectionSet:
    return DirectionSet(name, from_theta_phi(np.radians([theta_deg]), np.radians([phi_deg])))


@pytest.mark.parametrize("film", [0.0, 300.0])
def test_flat_surface_is_reciprocal(film):
    dirs = uniform_hemisphere(12)
    g = Gonioreflectometer(flat(film=film, alpha=0.2), supersample=1)
    btf = g.render(dirs, dirs)
    cos = dirs.vectors[:, 2]
    # value = f_r(v, l) cos(theta_l), so f_r = value / cos(theta_l) must be symmetric.
    fr = btf.data[:, :, 0, 0, :] / cos[None, :, None]
    assert_close(fr, fr.transpose(1, 0, 2), "float32")


@pytest.mark.parametrize(
    ("albedo", "alpha", "f0", "film"),
    [
        (0.95, 0.3, 0.04, 0.0),
        (0.0, 0.05, 1.0, 0.0),
        (0.9, 0.6, 0.2, 0.0),
        (0.02, 0.15, 0.04, 335.0),
    ],
)
def test_energy_is_bounded(albedo, alpha, f0, film):
    lights = uniform_hemisphere(4000)
    views = DirectionSet("v", from_theta_phi(np.radians([0, 30, 60, 80]), np.zeros(4)))
    g = Gonioreflectometer(flat(albedo=albedo, alpha=alpha, f0=f0, film=film), supersample=1)
    btf = g.render(views, lights)
    # Directional albedo: the integral of f_r cos over the light hemisphere (equal-area points).
    reflected = btf.data[:, :, 0, 0, :].mean(axis=1) * 2 * np.pi
    assert reflected.max() <= 1.0 + HEMISPHERE_QUADRATURE
    assert reflected.min() >= 0.0
    if albedo > 0.5:  # a bright diffuse surface seen face-on reflects most of the light
        assert reflected[0].min() > 0.85 * albedo


def test_all_materials_are_finite_and_non_negative():
    dirs = ubo2003()
    sub = DirectionSet("sub", dirs.vectors[::9])
    for name in MATERIALS:
        btf = sample_material(name, 16, sub, supersample=1)
        assert np.all(np.isfinite(btf.data)), name
        assert btf.data.min() >= 0.0, name
        assert btf.data.max() > 0.01, name


def pillar(n=32, size=4, tall=4.0) -> tuple[MaterialMaps, slice]:
    h = np.zeros((n, n))
    s = slice(n // 2 - size // 2, n // 2 + size // 2)
    h[s, s] = tall
    return flat(height=h, albedo=0.6, alpha=0.5), s


def test_grazing_light_casts_shadows_behind_tall_parts():
    maps, s = pillar()
    g = Gonioreflectometer(maps, supersample=1, light_radius_deg=0.5)
    top = one(0, 0)
    lights = DirectionSet("l", from_theta_phi(np.radians([75, 75, 0]), np.radians([0, 180, 0])))
    img = g.render(top, lights).data[0, :, :, :, 0]
    rows = np.arange(s.start, s.stop)
    length = 4.0 * np.tan(np.radians(75))  # 14.9 texels
    # Light from +x (phi = 0): the shadow falls towards -x, i.e. to the left of the pillar.
    left = img[0][rows][:, s.start - int(length) + 1 : s.start - 1]
    right = img[0][rows][:, s.stop + 1 : s.stop + 12]
    assert left.max() < 1e-3 < right.min()
    # From -x the shadow lies on the right; from overhead, nothing on the ground is dark.
    assert img[1][rows][:, s.stop + 1 : s.stop + int(length) - 1].max() < 1e-3
    assert img[1][rows][:, s.start - 12 : s.start - 1].min() > 1e-3
    ground = np.ones_like(img[2], dtype=bool)
    ground[s.start - 1 : s.stop + 1, s.start - 1 : s.stop + 1] = False  # the walls' slopes
    assert img[2][ground].min() > 0.1


def test_oblique_view_shows_parallax_and_masking():
    n, tall = 32, 4.0
    h = np.zeros((n, n))
    albedo = np.full((n, n, 3), 0.5)
    h[12:20, 14:18] = tall
    albedo[12:20, 14:18] = [0.8, 0.05, 0.05]  # a red block
    albedo[12:20, 11:14] = [0.05, 0.05, 0.8]  # a blue strip on the ground just left of it
    maps = MaterialMaps(h, albedo, np.full((n, n), 0.5), np.full((n, n, 3), 0.04), np.zeros((n, n)))
    g = Gonioreflectometer(maps, supersample=1)
    views = DirectionSet("v", from_theta_phi(np.radians([0, 45]), np.radians([0, 0])))
    img = g.render(views, one(0, 0)).data[:, 0]
    red = img[..., 0] > 2 * img[..., 2] + 0.02
    blue = img[..., 2] > 2 * img[..., 0] + 0.02
    # Seen from +x at 45 degrees, the block's top (height 4, reference plane at the mean height)
    # appears shifted towards -x by (4 - mean) * tan 45 texels (its side shows on the right).
    shift = (tall - h.mean()) * 1.0
    left_edge = [np.median(np.argmax(red[k, 12:20], axis=1)) for k in range(2)]
    assert left_edge[0] == 14
    assert abs((left_edge[0] - left_edge[1]) - shift) < 1.0
    # The blue strip lies behind the block from this view: masked.
    assert blue[0].sum() == 3 * 8
    assert blue[1].sum() == 0


def test_thin_film_physics():
    lam = np.array([450.0, 550.0, 650.0])
    # No film: the bare substrate's Fresnel reflectance at normal incidence.
    assert_close(film_reflectance(0.0, 1.0, lam, 1.56, 2.4), (1.4 / 3.4) ** 2, "float64")
    # A quarter-wave film of index sqrt(n_substrate) cancels the reflection at its wavelength.
    n2 = 1.9
    r = film_reflectance(550.0 / (4 * np.sqrt(n2)), 1.0, 550.0, np.sqrt(n2), n2)
    assert float(r) < 1e-12
    assert 0 <= film_reflectance(300.0, np.linspace(0, 1, 50), lam[:, None]).min()


def test_beetle_film_changes_colour_with_angle():
    table = film_table(330.0, 340.0, 3, 5, 1.56, 2.4)
    at_normal, at_60 = table[1, -1], table[1, 2]  # cos = 1 and cos = 0.5

    def hue(rgb):
        r, g, b = rgb
        return np.degrees(np.arctan2(np.sqrt(3) * (g - b), 2 * r - g - b)) % 360

    assert at_normal[1] > at_normal[0] and at_normal[1] > at_normal[2]  # green face-on
    assert at_60[2] > at_60[1]  # blue at 60 degrees
    assert abs(hue(at_normal) - hue(at_60)) > 60


def test_sampling_is_deterministic():
    sub = DirectionSet("sub", ubo2003().vectors[::20])
    a = sample_material("pebbles", 16, sub, seed=3, supersample=1).data
    b = sample_material("pebbles", 16, sub, seed=3, supersample=1).data
    c = sample_material("pebbles", 16, sub, seed=4, supersample=1).data
    assert a.tobytes() == b.tobytes()
    assert a.tobytes() != c.tobytes()


@pytest.mark.parametrize("name", list(MATERIALS))
def test_material_maps_are_periodic_and_in_range(name):
    m = make_material(name, 48, seed=0)
    # Periodic: the step across the wrap is no larger than the steps inside.
    inner = np.abs(np.diff(m.height, axis=1)).max()
    wrap = np.abs(m.height[:, 0] - m.height[:, -1]).max()
    assert wrap <= inner + 1e-9
    assert m.height.max() - m.height.min() > 1.0  # real relief, in texels


def test_unknown_material_lists_the_choices():
    with pytest.raises(BtfquiltError, match="choose one of: beetle, pebbles, weave, leather"):
        make_material("velvet", 32)
    with pytest.raises(BtfquiltError, match="size"):
        make_material("beetle", 4)


def test_bad_maps_are_refused():
    with pytest.raises(BtfquiltError, match="albedo"):
        flat(albedo=1.2)
    with pytest.raises(BtfquiltError, match="roughness"):
        flat(alpha=0.0)
