"""Image quilting: the search, the cut, the Quilting Map and its metric."""

import importlib
import itertools
import json

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st
from PIL import Image
from tolerances import assert_close

from btfquilt.cli import main
from btfquilt.errors import BtfquiltError
from btfquilt.quilting_map import QuiltingMap
from btfquilt.sample import make_material
from btfquilt.synth import PatchSearch, cut_mask, quilt, vertical_cut
from btfquilt.synth._kernels import shortlist
from btfquilt.synth.cut import seam_choice, seam_costs, seam_cut_mask
from btfquilt.synth.options import overlap_choices
from btfquilt.synth.quilt import (
    TRIAL_PATCHES,
    TRIAL_SEAM_RATIO,
    _grid,
    _margins,
    random_tiling,
    seam_ratio_against_random,
)
from btfquilt.synth.seam_visibility import seam_ratio
from btfquilt.synth.search import _pieces


@pytest.fixture(scope="module")
def texture() -> np.ndarray:
    """A structured colour texture: the albedo of the pebbles material plus its relief."""
    m = make_material("pebbles", 64, seed=1)
    t = np.concatenate([m.albedo, m.height[..., None] / 10], axis=-1)
    return t.astype(np.float32)


def brute_force(sample, template, mask, patch, wrap):
    h, w = sample.shape[:2]
    ny, nx = (h, w) if wrap else (h - patch + 1, w - patch + 1)
    out = np.empty((ny, nx))
    for y, x in itertools.product(range(ny), range(nx)):
        rows, cols = (y + np.arange(patch)) % h, (x + np.arange(patch)) % w
        d = sample[np.ix_(rows, cols)].astype(np.float64) - template
        out[y, x] = np.sum(d**2 * mask[..., None])
    return out


def test_fast_search_equals_brute_force_for_any_mask(rng):
    # Any shape of overlap, sample and patch: split into strips or not, blocked or not.
    for trial in range(24):
        h, w = rng.integers(8, 26, 2)
        c, patch, wrap = int(rng.integers(1, 5)), int(rng.integers(2, min(h, w) + 1)), trial % 2
        sample = rng.random((h, w, c), dtype=np.float32)
        mask = (
            rng.random((patch, patch)) < 0.3 if trial % 3 == 0 else np.zeros((patch, patch), bool)
        )
        if trial % 3:
            a, b, lw, rw = rng.integers(0, max(1, patch // 2), 4)
            mask[:a], mask[patch - b :], mask[:, :lw], mask[:, patch - rw :] = (
                True,
                True,
                True,
                True,
            )
            mask[rng.integers(1, patch + 1) :] = False
        template = rng.random((patch, patch, c))
        fast = PatchSearch(sample, patch, wrap=bool(wrap)).costs(template, mask)
        slow = brute_force(sample, template, mask, patch, bool(wrap))
        assert_close(fast, slow, "fft_search", scale=max(slow.max(), 1e-6))


def test_shared_plans_serve_smaller_pieces_exactly(rng, monkeypatch):
    # A clipped patch at the output's edge is correlated in the interior patch's plan, with the
    # same costs as brute force (each mask's energy term kept, the oldest let go).
    monkeypatch.setattr(importlib.import_module("btfquilt.synth.search"), "MAX_MASKS", 2)
    sample = rng.random((40, 36, 3), dtype=np.float32)
    patch, overlap = 12, 4
    search = PatchSearch(sample, patch)
    interior = np.zeros((patch, patch), dtype=bool)
    interior[:, :overlap] = interior[:overlap] = True
    search.share([interior])
    [(*_, shared)] = search.pieces(interior)
    for ph, pw in [(patch, 9), (7, patch), (7, 9)]:
        mask = np.zeros((patch, patch), dtype=bool)
        mask[:ph, :pw] = interior[:ph, :pw]
        assert [p[4] for p in search.pieces(mask)] == [shared]
        template = rng.random((patch, patch, 3))
        for _ in range(2):  # the energy term computed, then kept
            fast = search.costs(template, mask)
            slow = brute_force(sample, template, mask, patch, False)
            assert_close(fast, slow, "fft_search", scale=slow.max())


def test_shortlist_is_the_cheapest_in_order(rng):
    costs = rng.integers(0, 40, 500).astype(np.float64)  # many ties: the lower index first
    best, corners = shortlist(costs, 16, 25)
    expected = np.argsort(costs, kind="stable")[:16]
    assert best.tolist() == expected.tolist()
    assert corners.tolist() == np.stack(np.divmod(expected, 25), axis=-1).tolist()


def test_overlap_splits_into_disjoint_strips_that_hold_it(rng):
    mask = np.zeros((64, 64), dtype=bool)
    mask[:, :8] = mask[:8] = True
    assert sorted(_pieces(mask)) == [(0, 0, 8, 64), (8, 0, 56, 8)]
    for _ in range(20):
        mask = rng.random((12, 12)) < rng.random()
        covered = np.zeros(mask.shape, dtype=int)
        for y, x, h, w in _pieces(mask):
            covered[y : y + h, x : x + w] += 1
        assert covered.max() <= 1 and np.all(covered[mask] == 1)


@pytest.mark.parametrize("wrap", [False, True])
@pytest.mark.parametrize("shape", ["left", "top", "L", "ring"])
def test_fast_search_equals_brute_force(rng, wrap, shape):
    sample = rng.random((20, 17, 5), dtype=np.float32)
    patch = 8
    mask = np.zeros((patch, patch), dtype=bool)
    if shape in ("left", "L", "ring"):
        mask[:, :3] = True
    if shape in ("top", "L", "ring"):
        mask[:2] = True
    if shape == "ring":
        mask[:, -2:] = mask[-1:] = True
    template = rng.random((patch, patch, 5))
    fast = PatchSearch(sample, patch, wrap=wrap).costs(template, mask)
    slow = brute_force(sample, template, mask, patch, wrap)
    # Single-precision FFTs, relative to the largest cost; and the same best position.
    assert_close(fast, slow, "fft_search", scale=slow.max())
    assert np.argmin(fast) == np.argmin(slow)
    # A template cut from the sample is found where it was cut, at cost zero.
    exact = sample[5:13, 4:12].astype(np.float64)
    costs = PatchSearch(sample, patch, wrap=wrap).costs(exact, mask)
    assert np.unravel_index(np.argmin(costs), costs.shape) == (5, 4)
    # Zero as the difference of terms of the template's masked energy, and within their round-off.
    assert_close(costs.min(), 0.0, "fft_search", scale=float(np.sum(exact[mask] ** 2)))


def test_vertical_cut_is_the_cheapest_connected_path(rng):
    err = rng.random((5, 3))
    path = vertical_cut(err)
    assert np.all(np.abs(np.diff(path)) <= 1) and path.min() >= 0 and path.max() < 3
    best = min(
        (p for p in itertools.product(range(3), repeat=5) if np.all(np.abs(np.diff(p)) <= 1)),
        key=lambda p: err[np.arange(5), list(p)].sum(),
    )
    assert_close(err[np.arange(5), path].sum(), err[np.arange(5), best].sum(), "float64")


def composite_seam_cost(old, ok, new, mask):
    """What the seam ratio's numerator counts for a cut: the squared difference over every pair
    of neighbours, one placed (old) and one from the new patch."""
    who = np.where(ok, 1, 0)
    who[1:-1, 1:-1][mask] = 2
    values = old.astype(np.float64).copy()
    values[1:-1, 1:-1][mask] = new[mask]
    total = 0.0
    for axis in (0, 1):
        a = [slice(None)] * 2
        b = [slice(None)] * 2
        a[axis], b[axis] = slice(None, -1), slice(1, None)
        pair = (who[tuple(a)] * who[tuple(b)]) == 2  # one old (1), one new (2)
        d = values[tuple(a)] - values[tuple(b)]
        total += float(np.sum(np.sum(d**2, axis=-1)[pair]))
    return total


@pytest.mark.parametrize("jump", [0, 1, 2])
@pytest.mark.parametrize("side", ["left", "right", "top", "bottom"])
def test_seam_cut_is_the_cheapest_boundary_by_its_pairs(rng, side, jump):
    ph, pw, c = 4, 5, 2
    n, m = (ph, pw) if side in ("left", "right") else (pw, ph)
    for _ in range(4):
        width = int(rng.integers(1, m + 1))
        old = rng.random((ph + 2, pw + 2, c)).astype(np.float32)
        new = rng.random((ph, pw, c)).astype(np.float32)
        ok = np.zeros((ph + 2, pw + 2), dtype=bool)  # the strip and the texels before it
        if side == "left":
            ok[1:-1, : width + 1] = True
        elif side == "right":
            ok[1:-1, pw + 1 - width :] = True
        elif side == "top":
            ok[: width + 1, 1:-1] = True
        else:
            ok[ph + 1 - width :, 1:-1] = True
        mask = seam_cut_mask(old, ok, new, jump=jump, **{side: width})
        cost = seam_costs(old, ok, new, np.array([[0, 0]]), jump=jump, **{side: width})[0]
        assert_close(composite_seam_cost(old, ok, new, mask), cost, "seam_cost")
        best = np.inf
        for bs in itertools.product(range(width + 1), repeat=n):
            if jump and np.any(np.abs(np.diff(bs)) > jump):
                continue
            strip = np.arange(m)[None, :] >= np.array(bs)[:, None]
            shaped = {"left": strip, "right": strip[:, ::-1], "top": strip.T}.get(
                side, strip.T[::-1]
            )
            best = min(best, composite_seam_cost(old, ok, new, shaped))
        assert_close(cost, best, "seam_cost")


def test_bounded_seam_costs_keep_the_cheapest(rng):
    # An L-shaped overlap and a ring, many corners: the bound prices only what can still win.
    sample = rng.random((40, 40, 3)).astype(np.float32)
    for strips in ({"left": 4, "top": 3}, {"left": 3, "top": 3, "right": 2, "bottom": 2}):
        old = rng.random((14, 14, 3)).astype(np.float32)
        ok = np.ones((14, 14), dtype=bool)
        corners = rng.integers(0, 40, (64, 2))
        exact = seam_costs(old, ok, sample, corners, jump=0, **strips)
        bounded = seam_costs(old, ok, sample, corners, jump=0, bound=True, **strips)
        best = int(np.argmin(exact))
        assert int(np.argmin(bounded)) == best
        assert bounded[best] == exact[best]
        assert np.all(bounded >= exact[best])
        assert np.isinf(bounded).any()  # some were abandoned
        for jump in (0, 1):  # the choice in one pass: the same price, and the cheapest's cut
            exact = seam_costs(old, ok, sample, corners, jump=jump, **strips)
            priced, mask = seam_choice(old, ok, sample, corners, jump=jump, **strips)
            best = int(np.argmin(exact))
            assert int(np.argmin(priced)) == best and priced[best] == exact[best]
            rows, cols = (
                (corners[best, 0] + np.arange(12)) % 40,
                (corners[best, 1] + np.arange(12)) % 40,
            )
            patch = sample[np.ix_(rows, cols)]
            assert mask.tolist() == seam_cut_mask(old, ok, patch, jump=jump, **strips).tolist()


def test_cut_mask_keeps_the_old_output_only_inside_the_strips(rng):
    err = rng.random((16, 16))
    mask = cut_mask(err, left=4, top=3, right=2, bottom=5)
    assert mask[3:-5, 4:-2].all()  # the interior is the new patch
    for line in mask[3:-5]:  # old texels only at the two ends of a row: one cut on each side
        new = np.flatnonzero(line)
        assert new[0] <= 4 and new[-1] >= 16 - 3 and np.all(np.diff(new) == 1)
    # Where old and new agree on columns 2 and 3, the cut joins them there: new from column 3.
    err = np.ones((10, 10))
    err[:, 2:4] = 0.0
    assert np.all(np.argmax(cut_mask(err, left=5), axis=1) == 3)


@pytest.mark.parametrize(
    ("size", "tileable"),
    [((64, 64), False), ((100, 77), False), ((20, 90), False), ((64, 64), True), ((100, 77), True)],
)
def test_map_is_valid_and_patches_are_verbatim_copies(texture, size, tileable):
    qm = quilt(texture, size, patch=32, overlap=6, seed=3, tileable=tileable)
    assert qm.indices.shape == (*size, 2) and qm.indices.dtype == np.uint16
    assert qm.indices[..., 0].max() < 64 and qm.indices[..., 1].max() < 64
    # Inside one patch, output offset and sample offset move together.
    rows, cols = np.mgrid[: size[0], : size[1]]
    for k in np.unique(qm.patch_ids):
        at = qm.patch_ids == k
        dr = (qm.indices[..., 0].astype(int) - rows)[at]
        dc = (qm.indices[..., 1].astype(int) - cols)[at]
        if tileable:  # a patch may wrap around the output
            dr, dc = dr % size[0], dc % size[1]
        assert len(np.unique(dr)) == 1 and len(np.unique(dc)) == 1


@settings(
    max_examples=25, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(
    size=st.tuples(st.integers(33, 80), st.integers(33, 80)),
    overlap=st.integers(1, 12),
    tileable=st.booleans(),
)
def test_every_texel_is_written_by_the_patch_its_id_names(texture, size, overlap, tileable):
    patch = 32
    assume(not tileable or min(size) >= 2 * (patch - overlap))
    qm = quilt(texture, size, patch=patch, overlap=overlap, seed=1, tileable=tileable)
    m, after = _margins(patch, overlap, not tileable)
    assert qm.meta["margin"] == m == (0 if tileable else patch)
    ys, xs = (_grid(n + m + after, patch, overlap, tileable) for n in size)
    rows, cols = np.mgrid[m : m + size[0], m : m + size[1]]  # the map in the grid's frame
    ids = qm.patch_ids.astype(int)
    # The id names the grid patch (row-major); the texel lies inside that patch's square.
    y0, x0 = np.asarray(ys)[ids // len(xs)], np.asarray(xs)[ids % len(xs)]
    dy, dx = rows - y0, cols - x0
    if tileable:
        dy, dx = dy % size[0], dx % size[1]
    assert np.all((0 <= dy) & (dy < patch) & (0 <= dx) & (dx < patch))
    # And it shows that patch's copy of the sample: one offset per patch.
    for k in np.unique(ids):
        at = ids == k
        offsets = (qm.indices[..., 0].astype(int) - dy)[at], (qm.indices[..., 1] - dx)[at]
        assert len(np.unique(offsets[0])) == 1 and len(np.unique(offsets[1])) == 1


def test_the_margin_leaves_no_patch_matched_on_one_side_in_the_map(texture):
    """The first row and column of the grid (matched on their left or top only) lie in the
    margin, and the last rows and columns of the last patches (matched on nothing) beyond the
    map; without it they line the map's edges."""
    for margin in (True, False):
        qm = quilt(texture, (96, 80), 32, 8, seed=2, margin=margin)
        m, after = _margins(32, 8, margin)
        assert qm.meta["margin"] == m
        ys, xs = (np.asarray(_grid(n + m + after, 32, 8, False)) for n in (96, 80))
        grid_row, grid_col = np.divmod(qm.patch_ids.astype(int), len(xs))
        one_sided = (grid_row == 0) | (grid_col == 0)
        # Texels a patch shows beyond its overlaps with the patches right of and below it.
        rows, cols = np.mgrid[m : m + 96, m : m + 80]
        unmatched = ((rows - ys[grid_row] >= 24) & (grid_row == len(ys) - 1)) | (
            (cols - xs[grid_col] >= 24) & (grid_col == len(xs) - 1)
        )
        assert one_sided.any() != margin and unmatched.any() != margin
        assert qm.indices.shape == (96, 80, 2)


def test_same_seed_same_map(texture):
    a = quilt(texture, (96, 96), 32, 6, seed=7)
    b = quilt(texture, (96, 96), 32, 6, seed=7)
    c = quilt(texture, (96, 96), 32, 6, seed=8)
    assert a.indices.tobytes() == b.indices.tobytes()
    assert a.indices.tobytes() != c.indices.tobytes()


def test_quilting_beats_random_tiling_and_the_cut_helps(texture):
    args = dict(size=(160, 160), patch=24, overlap=6, seed=0, rule="efros-freeman")
    with_cut = seam_ratio(quilt(texture, **args), texture)
    without = seam_ratio(quilt(texture, cut=False, **args), texture)
    random = seam_ratio(random_tiling((64, 64), (160, 160), 24, 6, seed=0), texture)
    assert with_cut < without < random
    assert with_cut < 0.5 * random


def test_seam_ratio_against_random_tiling_of_the_same_grid(texture):
    qm = quilt(texture, (96, 96), 24, 6, seed=3, progress=False)
    baseline = random_tiling((64, 64), (96, 96), 24, 6, seed=3)
    assert seam_ratio_against_random(qm, texture) == (
        seam_ratio(qm, texture),
        seam_ratio(baseline, texture),
    )
    blocks = [texture[..., :2], texture[..., 2:]]
    assert seam_ratio_against_random(qm, iter(blocks)) == (  # one pass over the blocks
        seam_ratio(qm, blocks),
        seam_ratio(baseline, blocks),
    )


def wrap_ratio(qm, values):
    """Seam ratio of the pairs across the output's wrap only."""
    a, b = qm.seam_pairs()
    across = (b[:, 0] < a[:, 0]) | (b[:, 1] < a[:, 1])
    sub = QuiltingMap(qm.indices, qm.patch_ids, qm.meta)
    sub.seam_pairs = lambda: (a[across], b[across])  # type: ignore[method-assign]
    return seam_ratio(sub, values)


def test_tileable_map_wraps_seamlessly(texture):
    paper = dict(overlap=6, rule="efros-freeman", cut_cost="overlap")  # the paper's method
    tiled = quilt(texture, (104, 104), 32, seed=2, tileable=True, **paper)
    inside = seam_ratio(tiled, texture)
    assert wrap_ratio(tiled, texture) < 1.5 * inside
    plain = quilt(texture, (104, 104), 32, seed=2, **paper)
    plain.meta["tileable"] = True  # count its wrap as if it were meant to tile
    assert wrap_ratio(plain, texture) > 1.5 * wrap_ratio(tiled, texture)
    # The defaults: seams across the wrap within 1.5 of the material's own texel differences.
    tiled = quilt(texture, (104, 104), 32, seed=2, tileable=True)
    plain = quilt(texture, (104, 104), 32, seed=2)
    plain.meta["tileable"] = True
    assert wrap_ratio(tiled, texture) < 1.5
    assert wrap_ratio(plain, texture) > 3 * wrap_ratio(tiled, texture)


def stones(radius: int, seed: int, n: int = 64) -> np.ndarray:
    """Discs of random colours on a grey ground, wrapping around the edges."""
    rng = np.random.default_rng(seed)
    y, x = np.mgrid[:n, :n]
    img = np.full((n, n, 3), 0.2, np.float32)
    for _ in range(40):
        cy, cx = rng.integers(0, n, 2)
        dy, dx = (y - cy + n // 2) % n - n // 2, (x - cx + n // 2) % n - n // 2
        img[np.hypot(dy, dx) < radius] = rng.random(3)
    return img


def test_automatic_overlap_widens_with_the_elements():
    small, large = stones(5, 0), stones(9, 0)
    a = quilt(small, (96, 96), 24, seed=0)
    assert a.meta["overlap"] == 8  # a third of the patch, taken at once
    assert [t["overlap"] for t in a.meta["overlap_trials"]] == [8]
    b = quilt(large, (96, 96), 24, seed=0)
    trials = b.meta["overlap_trials"]
    assert [t["overlap"] for t in trials] == [8, 12]
    assert trials[0]["seam_ratio"] > TRIAL_SEAM_RATIO >= trials[-1]["seam_ratio"]
    assert b.meta["overlap"] == 12
    # The trials are right about the whole map: the wider overlap joins the stones better.
    narrow = quilt(large, (96, 96), 24, 8, seed=0)
    assert narrow.meta["overlap_trials"] is None  # an overlap given is used as it is
    assert seam_ratio(b, large) < 0.7 * seam_ratio(narrow, large)
    assert quilt(large, (96, 96), 24, seed=0).indices.tobytes() == b.indices.tobytes()


def test_when_no_overlap_passes_the_widest_is_kept(monkeypatch):
    quilting = importlib.import_module("btfquilt.synth.quilt")
    monkeypatch.setattr(quilting, "TRIAL_SEAM_RATIO", 0.0)  # no first rows pass
    large = stones(9, 2)
    qm = quilt(large, (96, 96), 24, seed=0)
    widest = overlap_choices(24)[-1]
    trials = qm.meta["overlap_trials"]
    assert [t["overlap"] for t in trials] == overlap_choices(24)
    assert min(t["seam_ratio"] for t in trials) < trials[-1]["seam_ratio"]  # not the smoothest
    assert qm.meta["overlap"] == widest
    assert qm.indices.tobytes() == quilt(large, (96, 96), 24, widest, seed=0).indices.tobytes()


def test_overlap_trial_is_the_first_rows_of_the_map():
    large = stones(9, 1)
    qm = quilt(large, (200, 200), 24, seed=1)
    trials = qm.meta["overlap_trials"]
    assert len(trials) > 1 and trials[-1]["overlap"] == qm.meta["overlap"]
    step = 24 - qm.meta["overlap"]
    cols = -(-(200 - qm.meta["overlap"]) // step)
    rows = max(2, -(-TRIAL_PATCHES // cols))
    top = QuiltingMap(qm.indices[: rows * step], qm.patch_ids[: rows * step], qm.meta)
    assert_close(seam_ratio(top, large), trials[-1]["seam_ratio"], "rounded_4")
    # Placed again with the overlap given: the same map.
    again = quilt(large, (200, 200), 24, qm.meta["overlap"], seed=1)
    assert again.indices.tobytes() == qm.indices.tobytes()


@pytest.mark.parametrize(
    "options",
    [{}, {"tileable": True}, {"rule": "paper", "p": 0.5}, {"overlap": 0}, {"cut": False},
     {"usage_weight": 0.5, "ssd_weight": 0.1}, {"usage_weight": 0.5, "tileable": True}],
    ids=["defaults", "tileable", "paper", "no-overlap", "no-cut", "usage", "usage-tileable"],
)  # fmt: skip
def test_threads_make_the_same_map(texture, options):
    one = quilt(texture, (150, 170), 24, seed=3, threads=1, **options)
    for threads in (2, 3):
        many = quilt(texture, (150, 170), 24, seed=3, threads=threads, **options)
        assert many.indices.tobytes() == one.indices.tobytes()
        assert many.patch_ids.tobytes() == one.patch_ids.tobytes()
        assert many.meta == one.meta


def test_seam_rule_with_one_candidate_places_the_best_match(texture):
    best = quilt(texture, (80, 80), 32, 8, rule="paper", p=0.0, seed=4)
    one = quilt(texture, (80, 80), 32, 8, rule="seam", candidates=1, seed=4)
    assert one.indices.tobytes() == best.indices.tobytes()

    # More candidates find cheaper seams: on average, as a seed may be luckier with one.
    def mean_ratio(n: int) -> float:
        maps = [quilt(texture, (80, 80), 32, 8, candidates=n, seed=s) for s in range(4)]
        return float(np.mean([seam_ratio(qm, texture) for qm in maps]))

    assert mean_ratio(16) < mean_ratio(1)


def test_paper_rule_accepts_within_p_and_falls_back_to_the_best(texture):
    strict = quilt(texture, (64, 64), 32, 6, rule="paper", p=0.0, seed=0)  # perfect ones: the best
    best = quilt(texture, (64, 64), 32, 6, rule="efros-freeman", tolerance=0.0, seed=0)
    assert strict.indices.tobytes() == best.indices.tobytes()
    loose = quilt(texture, (64, 64), 32, 6, rule="paper", p=10.0, seed=0)  # all acceptable
    assert strict.indices.tobytes() != loose.indices.tobytes()
    assert seam_ratio(loose, texture) > seam_ratio(strict, texture)  # any patch: worse seams


def test_apply_gathers_images_and_btfs(texture, rng):
    qm = quilt(texture, (40, 50), 32, 6, seed=0)
    out = qm.apply(texture)
    assert out.shape == (40, 50, 4)
    r, c = 13, 29
    np.testing.assert_array_equal(out[r, c], texture[qm.indices[r, c, 0], qm.indices[r, c, 1]])
    btf = rng.random((2, 3, 64, 64, 3), dtype=np.float32)
    out = qm.apply(btf, axes=(2, 3))
    assert out.shape == (2, 3, 40, 50, 3)
    np.testing.assert_array_equal(
        out[1, 2, r, c], btf[1, 2, qm.indices[r, c, 0], qm.indices[r, c, 1]]
    )
    with pytest.raises(BtfquiltError, match="indexes a"):
        qm.apply(btf)


def test_save_load_round_trip_and_sample_check(texture, tmp_path):
    qm = quilt(texture, (48, 48), 32, 6, seed=0)
    path = qm.save(tmp_path / "m.qmap.npz")
    back = QuiltingMap.load(path)
    np.testing.assert_array_equal(back.indices, qm.indices)
    assert back.meta["patch"] == 32 and back.meta["format"] == "qmap"
    back.check_sample(texture)
    with pytest.raises(BtfquiltError, match="sample_hash"):
        back.check_sample(texture * 2)
    with pytest.raises(BtfquiltError, match="already exists"):
        qm.save(path)


def test_bad_map_files(tmp_path):
    (tmp_path / "junk.qmap.npz").write_bytes(b"not a zip")
    with pytest.raises(BtfquiltError, match="not a Quilting Map"):
        QuiltingMap.load(tmp_path / "junk.qmap.npz")
    with open(tmp_path / "v.qmap.npz", "wb") as f:
        np.savez(
            f,
            indices=np.zeros((2, 2, 2), np.uint16),
            patch_ids=np.zeros((2, 2), np.uint32),
            meta=np.array(json.dumps({"format": "qmap", "version": 99})),
        )
    with pytest.raises(BtfquiltError, match="version 99"):
        QuiltingMap.load(tmp_path / "v.qmap.npz")
    with pytest.raises(BtfquiltError, match="no such file"):
        QuiltingMap.load(tmp_path / "none.qmap.npz")


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        (dict(patch=80), "patch"),
        (dict(overlap=32), "overlap"),
        (dict(p=-0.1), "p"),
        (dict(size=(0, 10)), "size"),
        (dict(size=(70000, 10)), "size"),
        (dict(rule="best"), "rule"),
        (dict(tileable=True, size=(30, 30)), "tileable"),
        (dict(cut_cost="graph"), "cut_cost"),
        (dict(candidates=0), "candidates"),
        (dict(cut_jump=-1), "cut_jump"),
    ],
)
def test_bad_parameters_get_clear_errors(texture, kwargs, field):
    args = dict(size=(64, 64), patch=32, overlap=6) | kwargs
    with pytest.raises(BtfquiltError, match=field):
        quilt(texture, **args)


def test_quilt_image_cli(tmp_path, capsys):
    m = make_material("pebbles", 64, seed=0)
    Image.fromarray((m.albedo * 255).astype(np.uint8)).save(tmp_path / "in.png")
    out, seams = tmp_path / "out.png", tmp_path / "seams.png"
    code = main(
        [
            "quilt-image",
            str(tmp_path / "in.png"),
            "-o",
            str(out),
            "--size",
            "96x80",
            "--patch",
            "24",
            "--seams",
            str(seams),
            "--map",
            str(tmp_path / "m.qmap.npz"),
            "--json",
        ]
    )
    assert code == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["size"] == [80, 96]
    assert summary["seam_ratio"] < summary["seam_ratio_random"]
    with Image.open(out) as im:
        assert im.size == (96, 80)
    with Image.open(seams) as im:
        drawn = np.asarray(im)
    assert np.any(np.all(drawn == [255, 40, 40], axis=-1))
    code = main(["quilt-image", str(tmp_path / "in.png"), "-o", str(out)])
    assert code == 2 and "already exists" in capsys.readouterr().err
    code = main(["quilt-image", str(tmp_path / "missing.png"), "-o", str(tmp_path / "x.png")])
    assert code == 2 and "no such file" in capsys.readouterr().err


def test_ctrl_c_stops_quilting_on_every_thread(tmp_path):
    import math
    import signal
    import sys

    from interrupt import OnTerminal, bar_count

    m = make_material("weave", 128, seed=0)
    Image.fromarray((m.albedo * 255).astype(np.uint8)).save(tmp_path / "in.png")
    out = tmp_path / "out.png"
    cmd = [sys.executable, "-m", "btfquilt", "quilt-image", str(tmp_path / "in.png")]
    cmd += ["-o", str(out), "--overlap", "10", "--size", "3000"]  # many seconds of quilting
    with OnTerminal(cmd) as p:
        # Once the first row of patches and the start of the next are placed: on the quilting's
        # threads, past loading (or compiling) every kernel they use; a Ctrl-C in numba's
        # compiler is test_cli's dropped-in-a-callback.
        p.wait_for(*bar_count("quilt", lambda total: math.isqrt(total) + 2), timeout=120)
        p.send_signal(signal.SIGINT)
        code, err = p.finish(timeout=30)
    assert code == 130, err
    assert "interrupted" in err and "Traceback" not in err
    assert sorted(x.name for x in tmp_path.iterdir()) == ["in.png"]
