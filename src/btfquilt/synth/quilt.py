"""Image quilting on feature images (SPEC section 3, equations 1 to 4).

Patches are placed in raster order (each row on a thread of its own, as soon as the patches
above it are placed: the map does not depend on the threads). Each new patch is matched against
the output already placed under its footprint (the overlap: left, top, L-shaped, or also
right/bottom across the wrap of a tileable map) at every position of the sample, by the FFT form
of the SSD (:mod:`.search`). With features pre-multiplied by the square roots of the weights v_i
sigma(j), the SSD over the N overlap texels is N d^2 of equation (1), and the tolerance of
equation (2) is N d_max^2 = p^2 sum |C1|^2.

Which candidate is placed depends on the rule. The paper's (``"paper"``) draws one acceptable
candidate with the seeded generator (the best when none is acceptable); Efros and Freeman's
(``"efros-freeman"``) accepts d <= (1 + tolerance) d_best. The default, ``"seam"``, cuts each of
the best few matches and places the one whose cut is cheapest: the SSD over the whole overlap
only stands in for what shows, the texels that the cut puts side by side.

The patch is then joined along a minimum-cost boundary cut (:mod:`.cut`): by default priced by
those pairs of texels themselves (``cut_cost="seam"``), else by the overlap error of
equation (3) (``"overlap"``, the paper's).

Every default of :class:`~.options.QuiltOptions` lowers the seam ratio from the paper's method
(its features, overlap patch / 6, rule ``paper``, overlap cut) on the built-in materials;
``benchmarks/bench_synth.py`` measures both beside random tiling.

References
----------
.. [1] Efros, Freeman, "Image quilting for texture synthesis and transfer", SIGGRAPH 2001.
"""

from __future__ import annotations

from collections.abc import Iterable
from concurrent.futures import ThreadPoolExecutor
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .._progress import progress_counter
from ..errors import BtfquiltError
from ..quilting_map import QuiltingMap, sample_hash
from . import _kernels
from .cut import cut_mask, seam_choice, seam_costs, seam_cut_mask
from .options import QuiltOptions, default_overlap, overlap_choices
from .seam_visibility import seam_ratio, seam_ratios
from .search import PatchSearch
from .wavefront import default_threads, place_in_wavefront, waits_for

__all__ = ["quilt", "random_tiling", "seam_ratio_against_random"]

#: The seam ratio (on the cut features) of the first rows of patches at which an overlap is kept.
TRIAL_SEAM_RATIO = 1.3
TRIAL_PATCHES = 64  # patches the choice looks at: the first rows (at least two) holding as many


def _grid(n: int, patch: int, overlap: int, tileable: bool) -> list[int]:
    """Patch origins along one axis of length n."""
    step = patch - overlap
    if tileable:
        k = max(2, -(-n // step))  # spacing at most the step, so the patches cover n
        return [round(i * n / k) for i in range(k)]
    k = max(1, -(-(n - overlap) // step))
    return [i * step for i in range(k)]


def _margins(patch: int, overlap: int, margin: bool) -> tuple[int, int]:
    """Texels quilted beyond the map's top and left, and beyond its bottom and right, with the
    ``margin`` option: a patch, which holds the first row and column of the grid; a patch step,
    which holds the last ones' bottom and right, matched on nothing."""
    return (patch, patch - overlap) if margin else (0, 0)


Index = tuple[slice | NDArray[np.intp], ...]


def _zeros(shape: tuple[int, ...], dtype: Any) -> NDArray[Any]:
    """Zeros written at once. np.zeros leaves the pages to be faulted in one by one as patches
    first touch them, small pages; np.full's memory numpy advises to the kernel as huge pages,
    which large outputs fault in far fewer times."""
    return np.full(shape, 0, dtype=dtype)


def _window(y: int, ph: int, h: int, x: int, pw: int, w: int) -> Index:
    """Rows y .. y + ph and columns x .. x + pw of an (h, w) image, wrapping around its edges:
    slices (views) where they stay inside, else a mesh."""
    if 0 <= y and y + ph <= h and 0 <= x and x + pw <= w:
        return (slice(y, y + ph), slice(x, x + pw))
    rows, cols = y + np.arange(ph), x + np.arange(pw)
    return np.ix_(rows % h, cols % w)


def quilt(
    features: NDArray[np.floating[Any]],
    size: tuple[int, int],
    patch: int = 32,
    overlap: int | None = None,
    *,
    cut_features: NDArray[np.floating[Any]] | None = None,
    identity: NDArray[Any] | None = None,
    threads: int | None = None,
    progress: bool | None = None,
    **options: Any,
) -> QuiltingMap:
    """Synthesize a Quilting Map of ``size`` from a feature image of the sample.

    Parameters
    ----------
    features : ndarray of shape (Hs, Ws, C)
        Matching features, weights applied as square roots (equation 1).
    size : (int, int)
        Output (rows, cols): any size.
    patch, overlap, **options
        The fields of :class:`~.options.QuiltOptions` (``rule``, ``candidates``,
        ``ssd_weight``, ``usage_weight``, ``p``, ``tolerance``, ``seed``, ``tileable``,
        ``sample_wraps``, ``cut``, ``cut_cost``, ``cut_jump``), which say what they do and hold
        the defaults.
    cut_features : ndarray of shape (Hs, Ws, C'), optional
        Features for the boundary cut (equation 3, weights rho(i) alpha_j); default ``features``.
    identity : ndarray, optional
        What identifies the sample in the map's ``sample_hash`` (default: ``features``).
    threads : int, optional
        Threads placing patches (default: :func:`~.wavefront.default_threads`, the cores where a
        patch's search costs enough for them to pay, else one); the map is the same on any
        number.
    progress : bool, optional
        Show a progress bar (default: on a terminal).
    """
    f = np.ascontiguousarray(features, dtype=np.float32)
    if f.ndim != 3:
        raise BtfquiltError(
            f"expected (rows, cols, channels), got shape {f.shape}", field="features"
        )
    if not np.all(np.isfinite(f)):
        raise BtfquiltError("non-finite values", field="features")
    g = f if cut_features is None else np.ascontiguousarray(cut_features, dtype=np.float32)
    if g.ndim != 3 or g.shape[:2] != f.shape[:2]:
        raise BtfquiltError("expected the rows and columns of the features", field="cut_features")
    if g is not f and not np.all(np.isfinite(g)):
        raise BtfquiltError("non-finite values", field="cut_features")
    hs, ws = f.shape[:2]
    opts = QuiltOptions(patch=patch, overlap=overlap, **options)
    opts.check_fits((hs, ws), size)
    if threads is not None and threads < 1:
        raise BtfquiltError(f"expected at least 1, got {threads}", field="threads")

    def start(ov: int) -> _Quilt:
        job = _Quilt(f, g, size, opts, ov, search)
        bar.reset(total=job.patches)
        bar.set_description_str(f"quilt, overlap {ov}")
        return job

    search = PatchSearch(f, patch, wrap=opts.sample_wraps)  # shared by the overlaps tried
    if threads is None:
        threads = default_threads(search.estimate(patch, patch))
    choices = overlap_choices(patch) if overlap is None else [overlap]
    trials: list[dict[str, float]] | None = [] if overlap is None else None
    with (
        ThreadPoolExecutor(1) as pool,
        progress_counter(0, desc="quilt", unit="patch", enabled=progress) as bar,
    ):
        digest = pool.submit(sample_hash, f if identity is None else identity)  # meanwhile
        for i, ov in enumerate(choices):
            job = start(ov)
            rows = len(job.ys) if trials is None else job.trial_rows()
            job.run(0, rows, threads, bar)
            if trials is not None:
                trials.append({"overlap": ov, "seam_ratio": round(job.seam_ratio(rows), 4)})
                if trials[-1]["seam_ratio"] > TRIAL_SEAM_RATIO and i + 1 < len(choices):
                    continue  # when none passes, the widest: the cut has the most room
            job.run(rows, len(job.ys), threads, bar)
            break
        sample_id = digest.result()

    meta = {
        "sample_shape": [hs, ws],
        "sample_hash": sample_id,
        "patch": patch,
        "overlap": job.overlap,
        "overlap_trials": trials,
        "p": opts.p,
        "rule": opts.rule,
        "candidates": opts.candidates,
        "ssd_weight": opts.ssd_weight,
        "usage_weight": opts.usage_weight,
        "tolerance": opts.tolerance,
        "seed": opts.seed,
        "tileable": opts.tileable,
        "cut": opts.cut,
        "cut_cost": opts.cut_cost,
        "cut_jump": opts.cut_jump,
        "sample_wraps": opts.sample_wraps,
        "margin": job.margin,
    }
    return QuiltingMap(*job.shown(), meta)


class _Quilt:
    """One map being quilted with one overlap: its canvases, and each patch chosen and placed
    (:meth:`place`), on several threads at once where :meth:`run` keeps the patches apart. With
    the ``margin`` option the canvases reach beyond the map's edges (:func:`_margins`;
    :meth:`shown` leaves that out)."""

    def __init__(
        self,
        f: NDArray[np.float32],
        g: NDArray[np.float32],
        size: tuple[int, int],
        opts: QuiltOptions,
        overlap: int,
        search: PatchSearch,
    ) -> None:
        self.f, self.g, self.search, self.opts = f, g, search, opts
        patch, tileable = opts.patch, opts.tileable
        self.margin, after = _margins(patch, overlap, opts.margin and not tileable)
        self.shape = size
        size = (size[0] + self.margin + after, size[1] + self.margin + after)
        self.h, self.w = size
        self.patch, self.overlap, self.tileable = patch, overlap, tileable
        self.seam = opts.cut_cost == "seam"
        self.ys = _grid(self.h, patch, overlap, tileable)
        self.xs = _grid(self.w, patch, overlap, tileable)
        self.patches = len(self.ys) * len(self.xs)
        self.placed = 0
        h, w = size
        # What is placed so far, in the features and the cut features. Where the features are
        # the leading channels of the cut features (as synthesize passes them), one canvas holds
        # both.
        nf = f.shape[2]
        shared = g is not f and g.shape[2] >= nf and np.array_equal(g[..., :nf], f)
        if g is f or shared:
            self.cut_canvas = _zeros((h, w, g.shape[2]), np.float32)
            self.canvas = self.cut_canvas[..., :nf]
            self.targets = (self.cut_canvas, g, np.zeros((1, 1, 0), np.float32), g)
        else:
            self.canvas = _zeros((h, w, nf), np.float32)
            self.cut_canvas = _zeros((h, w, g.shape[2]), np.float32)
            self.targets = (self.canvas, f, self.cut_canvas, g)
        self.filled = _zeros((h, w), np.bool_)
        self.indices = _zeros((h, w, 2), np.uint16)
        self.patch_ids = _zeros((h, w), np.uint32)
        # Where each patch was taken from (-1: not yet), for the usage price; how many patches
        # of the row above each column waits for.
        self.origins = np.full((len(self.ys), len(self.xs), 2), -1, np.int64)
        self.need = waits_for(self.xs, patch, tileable)
        search.share(self._first_masks())

    def _first_masks(self) -> list[NDArray[np.bool_]]:
        """The overlaps of the first row's patches (left), of the first column's (top) and of
        the others (both): the pieces every patch away from the output's edges is matched in."""
        patch, masks = self.patch, []
        left = self.xs[0] + patch - self.xs[1] if len(self.xs) > 1 else 0
        top = self.ys[0] + patch - self.ys[1] if len(self.ys) > 1 else 0
        ph, pw = min(patch, self.h), min(patch, self.w)
        for a, b in ((left, 0), (0, top), (left, top)):
            mask = np.zeros((patch, patch), dtype=bool)
            mask[:ph, :a] = True
            mask[:b, :pw] = True
            if mask.any():
                masks.append(mask)
        return masks

    def trial_rows(self) -> int:
        """The first rows of patches (at least two) holding :data:`TRIAL_PATCHES`, beyond those
        that start in the margin."""
        hidden = sum(y < self.margin for y in self.ys)
        return min(len(self.ys), hidden + max(2, -(-TRIAL_PATCHES // len(self.xs))))

    def seam_ratio(self, rows: int) -> float:
        """The seam ratio, on the cut features, of the first ``rows`` rows of patches, down to
        where the next row's overlap starts: what the rest of the map leaves as it is (the wrap
        of a tileable map aside)."""
        bottom = None if rows == len(self.ys) else self.ys[rows]
        meta = {"sample_shape": list(self.g.shape[:2]), "sample_wraps": self.search.wrap}
        indices, patch_ids = self.shown(bottom)
        return seam_ratio(QuiltingMap(indices, patch_ids, meta), self.g)

    def shown(self, bottom: int | None = None) -> tuple[NDArray[np.uint16], NDArray[np.uint32]]:
        """The indices and patch ids of the map (down to canvas row ``bottom``): the canvases
        less the margins."""
        m, (h, w) = self.margin, self.shape
        rows, cols = slice(m, m + h if bottom is None else min(bottom, m + h)), slice(m, m + w)
        return self.indices[rows, cols], self.patch_ids[rows, cols]

    def run(self, r0: int, r1: int, threads: int, bar: Any) -> None:
        """Place the patches of rows ``r0`` .. ``r1`` - 1 (the rows above are placed) on
        ``threads`` threads (:func:`.wavefront.place_in_wavefront`): the map is the same on any
        number."""
        before = self.placed
        self.placed += place_in_wavefront(
            r0, r1, self.need, threads, self.place, lambda n: bar.update(before + n - bar.n)
        )

    def _usage(self, r: int, c: int, corners: NDArray[np.intp]) -> NDArray[np.float64]:
        """How much of each candidate's sample window the patches placed before (r, c) on any
        number of threads (:func:`.wavefront.waits_for`) took, relative to uniform use."""
        hs, ws = self.f.shape[:2]
        return _kernels.usage(
            self.origins, r, c, self.need[c], corners, self.patch, hs, ws, self.search.wrap
        )

    def place(self, r: int, c: int) -> None:
        """Choose the patch of row ``r``, column ``c`` and place it."""
        ys, xs, patch, h, w, tileable = self.ys, self.xs, self.patch, self.h, self.w, self.tileable
        f, g, search, filled, opts = self.f, self.g, self.search, self.filled, self.opts
        k = r * len(xs) + c
        y, x = ys[r], xs[c]
        ph, pw = (patch, patch) if tileable else (min(patch, h - y), min(patch, w - x))
        out = _window(y, ph, h, x, pw, w)
        mask = np.zeros((patch, patch), dtype=bool)
        mask[:ph, :pw] = filled[out]
        overlapping = bool(mask.any())
        strips = {
            "left": min(xs[c - 1] + patch - x, pw) if c > 0 else 0,
            "top": min(ys[r - 1] + patch - y, ph) if r > 0 else 0,
            "right": max(0, x + patch - w) if tileable and c == len(xs) - 1 else 0,
            "bottom": max(0, y + patch - h) if tileable and r == len(ys) - 1 else 0,
        }
        if overlapping and ((opts.cut and self.seam) or opts.rule == "seam"):
            old, placed = _kernels.footprint(
                self.cut_canvas, filled, y - 1, x - 1, ph + 2, pw + 2, tileable
            )

        span_r, span_c = search.positions
        new = None  # where the new patch shows, once a cut decides it
        if not overlapping:
            rng = np.random.default_rng((opts.seed, k))  # a stream per patch: any thread order
            cy, cx = int(rng.integers(0, span_r)), int(rng.integers(0, span_c))
        else:
            template = np.zeros((patch, patch, f.shape[2]), dtype=np.float32)
            template[:ph, :pw] = self.canvas[out]  # zero where nothing is placed yet
            costs = search.costs(template, mask).ravel()
            if opts.rule == "seam":
                short, corners = _kernels.shortlist(costs, min(opts.candidates, costs.size), span_c)
                jump = opts.cut_jump
                if opts.ssd_weight > 0 or opts.usage_weight > 0:  # every seam priced in full
                    priced = seam_costs(old, placed, g, corners, jump=jump, bound=False, **strips)
                    priced = priced + opts.ssd_weight * costs[short]
                    if opts.usage_weight > 0:
                        priced = priced * (1 + opts.usage_weight * self._usage(r, c, corners))
                elif opts.cut and self.seam:  # the cheapest's cut comes with its price
                    priced, new = seam_choice(old, placed, g, corners, jump=jump, **strips)
                else:
                    priced = seam_costs(old, placed, g, corners, jump=jump, bound=True, **strips)
                pick = int(short[int(np.argmin(priced))])
            else:
                if opts.rule == "paper":
                    limit = opts.p**2 * float(np.square(template).sum(dtype=np.float64))
                else:
                    limit = (1.0 + opts.tolerance) ** 2 * float(costs.min())
                ok = np.flatnonzero(costs <= limit)
                rng = np.random.default_rng((opts.seed, k))
                pick = int(rng.choice(ok)) if len(ok) else int(np.argmin(costs))
            cy, cx = divmod(pick, span_c)
        self.origins[r, c] = (cy, cx)

        if opts.cut and overlapping:
            if new is None:
                src = _window(cy, ph, f.shape[0], cx, pw, f.shape[1])
                if self.seam:
                    new = seam_cut_mask(old, placed, g[src], jump=opts.cut_jump, **strips)
                else:
                    d = self.cut_canvas[out] - g[src]
                    new = cut_mask(np.einsum("ijc,ijc->ij", d, d).astype(np.float64), **strips)
            new |= ~mask[:ph, :pw]  # never leave a texel unfilled
        else:
            new = np.ones((ph, pw), dtype=bool)
        main, main_src, extra, extra_src = self.targets
        _kernels.place_patch(
            main,
            extra,
            main_src,
            extra_src,
            self.indices,
            self.patch_ids,
            filled,
            y,
            x,
            cy,
            cx,
            new,
            k,
        )


def random_tiling(
    sample_shape: tuple[int, int],
    size: tuple[int, int],
    patch: int = 32,
    overlap: int | None = None,
    seed: int = 0,
) -> QuiltingMap:
    """The baseline: patches at random places on the same grid, pasted without matching or cut."""
    overlap = default_overlap(patch) if overlap is None else overlap
    hs, ws = sample_shape
    h, w = size
    QuiltOptions(patch=patch, overlap=overlap, seed=seed).check_fits((hs, ws), (h, w))
    rng = np.random.default_rng(seed)
    indices = np.zeros((h, w, 2), dtype=np.uint16)
    patch_ids = np.zeros((h, w), dtype=np.uint32)
    ys, xs = _grid(h, patch, overlap, False), _grid(w, patch, overlap, False)
    for k, (y, x) in enumerate((y, x) for y in ys for x in xs):
        cy, cx = int(rng.integers(0, hs - patch + 1)), int(rng.integers(0, ws - patch + 1))
        ph, pw = min(patch, h - y), min(patch, w - x)
        rr, cc = np.mgrid[:ph, :pw]
        indices[y : y + ph, x : x + pw, 0] = cy + rr
        indices[y : y + ph, x : x + pw, 1] = cx + cc
        patch_ids[y : y + ph, x : x + pw] = k
    meta = {
        "sample_shape": [hs, ws],
        "sample_hash": "",
        "patch": patch,
        "overlap": overlap,
        "rule": "random",
        "seed": seed,
        "tileable": False,
        "sample_wraps": False,
    }
    return QuiltingMap(indices, patch_ids, meta)


def seam_ratio_against_random(
    qm: QuiltingMap, values: NDArray[Any] | Iterable[NDArray[Any]]
) -> tuple[float, float]:
    """The seam ratio of ``qm`` and that of :func:`random_tiling` of its sample on its grid (its
    patch, overlap and seed), measured on ``values`` (as for
    :func:`~.seam_visibility.seam_ratio`) in one pass over them."""
    meta = qm.meta
    baseline = random_tiling(qm.sample_shape, qm.size, meta["patch"], meta["overlap"], meta["seed"])
    quilted, random = seam_ratios([qm, baseline], values)
    return quilted, random
