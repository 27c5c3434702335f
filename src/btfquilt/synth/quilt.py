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

Measured on the built-in materials (64x64 samples compressed with the preset ``paper``, 256x256
outputs, 32-texel patches, seeds 0 to 3, benchmarks/bench_synth.py), the seam ratio of the
paper's method (its features, overlap 6, rule ``paper``, overlap cut) is 1.9 / 3.1 / 1.0 / 2.7
(beetle / pebbles / weave / leather); every default below lowers it, together (with the metric
features of :func:`~.material.synthesize`) to 0.94 / 1.31 / 0.43 / 1.30 (random tiling on the
same grid: 2.9 / 5.2 / 4.0 / 3.9), the last two with the wider overlap that :func:`quilt`
picks for them (at a third of the patch: 1.70 and 1.52; seeds 0 to 7, at most 1.39 on
pebbles). Each figure below is the change from
these defaults at a third of the patch.

References
----------
.. [1] Efros, Freeman, "Image quilting for texture synthesis and transfer", SIGGRAPH 2001.
"""

from __future__ import annotations

import os
import threading
from concurrent.futures import ThreadPoolExecutor
from typing import Any

import numpy as np
from numba import njit
from numpy.typing import NDArray

from .._progress import progress_counter
from ..errors import BtfquiltError
from .cut import CUT_COSTS, cut_mask, seam_choice, seam_costs, seam_cut_mask
from .metrics import seam_ratio
from .quilting_map import QuiltingMap, sample_hash
from .search import PatchSearch

__all__ = ["RULES", "quilt", "random_tiling"]

RULES = ("seam", "paper", "efros-freeman")
CANDIDATES = 16  # short list of the rule "seam"
CUT_JUMP = 0  # the seam cut moves freely from row to row


#: Overlaps the automatic choice tries, as fractions of the patch, narrowest (cheapest) first.
OVERLAP_FRACTIONS = (1 / 3, 1 / 2, 5 / 8, 3 / 4)
#: The seam ratio (on the cut features) of the first rows of patches at which an overlap is kept.
TRIAL_SEAM_RATIO = 1.3
TRIAL_PATCHES = 64  # patches the choice looks at: the first rows (at least two) holding as many
#: Threads placing patches, one row each: with a row waiting only for the patches above it, the
#: rows go down the map in a wavefront.
MAX_THREADS = 4
#: The estimated cost of a patch's search (:meth:`.PatchSearch.estimate`, units of about 0.1 ns)
#: from which threads pay: below it the Python between the compiled calls, which holds the
#: interpreter lock, dominates, and one thread is faster. Measured on 2 cores, two threads
#: against one: a 128x128 grey sample with 32-texel patches (1.1e6) 0.81x, a 64x64 sample of
#: 12 channels (1.4e6) 1.14x, 256x256x3 with 64-texel patches (6.4e6) 1.61x.
THREADED_COST = 1.4e6


def overlap_choices(patch: int) -> list[int]:
    """The overlaps :data:`OVERLAP_FRACTIONS` of ``patch``, distinct, narrowest first."""
    out: list[int] = []
    for fraction in OVERLAP_FRACTIONS:
        overlap = max(1, min(patch - 1, round(patch * fraction)))
        if not out or overlap > out[-1]:
            out.append(overlap)
    return out


def default_overlap(patch: int) -> int:
    """The narrowest overlap of ``patch``-texel patches: a third of them."""
    return overlap_choices(patch)[0]


def default_threads(cost: float | None = None) -> int:
    """Cores this process may run on, at most :data:`MAX_THREADS`; one where a patch's search
    is estimated at a ``cost`` below :data:`THREADED_COST`."""
    if cost is not None and cost < THREADED_COST:
        return 1
    return max(1, min(MAX_THREADS, len(os.sched_getaffinity(0))))


MAX_INDEX = 65535  # uint16 indices


def _grid(n: int, patch: int, overlap: int, tileable: bool) -> list[int]:
    """Patch origins along one axis of length n."""
    step = patch - overlap
    if tileable:
        k = max(2, -(-n // step))  # spacing at most the step, so the patches cover n
        return [round(i * n / k) for i in range(k)]
    k = max(1, -(-(n - overlap) // step))
    return [i * step for i in range(k)]


Index = tuple[slice | NDArray[np.intp], ...]


def _zeros(shape: tuple[int, ...], dtype: Any) -> NDArray[Any]:
    """Zeros written at once. np.zeros leaves the pages to be faulted in one by one as patches
    first touch them, small pages; np.full's memory numpy advises to the kernel as huge pages.
    Measured placing 64-texel patches on a 4096x4096 output: 530 us a patch, now 85."""
    return np.full(shape, 0, dtype=dtype)


def _window(y: int, ph: int, h: int, x: int, pw: int, w: int) -> Index:
    """Rows y .. y + ph and columns x .. x + pw of an (h, w) image, wrapping around its edges:
    slices (views) where they stay inside, else a mesh."""
    if 0 <= y and y + ph <= h and 0 <= x and x + pw <= w:
        return (slice(y, y + ph), slice(x, x + pw))
    rows, cols = y + np.arange(ph), x + np.arange(pw)
    return np.ix_(rows % h, cols % w)


@njit(cache=True, nogil=True)
def _shortlist(costs, m, span_c):
    """The ``m`` smallest of ``costs`` (ties: the lower index first), cheapest first, and their
    corners (row, col) in positions ``span_c`` wide."""
    best = np.empty(m, dtype=np.intp)
    vals = np.empty(m)
    n = 0
    for i in range(costs.size):
        v = costs[i]
        if n == m and v >= vals[m - 1]:
            continue
        j = n if n < m else m - 1
        while j > 0 and vals[j - 1] > v:
            vals[j], best[j] = vals[j - 1], best[j - 1]
            j -= 1
        vals[j], best[j] = v, i
        n = min(n + 1, m)
    corners = np.empty((m, 2), dtype=np.intp)
    for j in range(m):
        corners[j, 0], corners[j, 1] = divmod(best[j], span_c)
    return best, corners


@njit(cache=True, nogil=True)
def _footprint(canvas, filled, y, x, ph, pw, wrap):
    """The output's ``canvas`` and ``filled`` over rows y .. y + ph, columns x .. x + pw,
    wrapping around its edges (``wrap``) or else unfilled beyond them (the canvas there repeats
    the edge)."""
    h, w, nc = canvas.shape
    old = np.empty((ph, pw, nc), dtype=canvas.dtype)
    ok = np.empty((ph, pw), dtype=np.bool_)
    for i in range(ph):
        r = y + i
        inside_r = 0 <= r < h
        r = r % h if wrap else min(max(r, 0), h - 1)
        for j in range(pw):
            c = x + j
            inside = inside_r and 0 <= c < w
            c = c % w if wrap else min(max(c, 0), w - 1)
            for ch in range(nc):
                old[i, j, ch] = canvas[r, c, ch]
            ok[i, j] = filled[r, c] and (wrap or inside)
    return old, ok


@njit(cache=True, nogil=True)
def _place(canvas, cut_canvas, f, g, indices, patch_ids, filled, y, x, cy, cx, new, k):
    """Copy the new patch (corner (cy, cx) of the sample) to (y, x) of the output where ``new``
    is set, wrapping around both: its features, cut features, sample indices and patch id."""
    h, w = filled.shape
    hs, ws, nc = f.shape
    ng = g.shape[2]
    ph, pw = new.shape
    cols, scols = np.empty(pw, np.intp), np.empty(pw, np.intp)
    for j in range(pw):
        cols[j], scols[j] = (x + j) % w, (cx + j) % ws
    for i in range(ph):
        r, sr = (y + i) % h, (cy + i) % hs
        for j in range(pw):
            if new[i, j]:
                c, sc = cols[j], scols[j]
                for ch in range(nc):
                    canvas[r, c, ch] = f[sr, sc, ch]
                if cut_canvas.shape[2]:
                    for ch in range(ng):
                        cut_canvas[r, c, ch] = g[sr, sc, ch]
                indices[r, c, 0] = sr
                indices[r, c, 1] = sc
                patch_ids[r, c] = k
                filled[r, c] = True


def _validate(
    sample_shape: tuple[int, int],
    size: tuple[int, int],
    patch: int,
    overlap: int,
    p: float,
    rule: str,
    tolerance: float,
    tileable: bool,
) -> None:
    hs, ws = sample_shape
    if not 2 <= patch <= min(hs, ws):
        raise BtfquiltError(
            f"expected 2 to {min(hs, ws)} (the sample is {hs} x {ws}), got {patch}", field="patch"
        )
    if not 0 <= overlap < patch:
        raise BtfquiltError(
            f"expected 0 <= overlap < patch ({patch}), got {overlap}", field="overlap"
        )
    if max(hs, ws) > MAX_INDEX + 1:
        raise BtfquiltError(
            f"a sample of {hs} x {ws} cannot be indexed with uint16", field="sample"
        )
    h, w = size
    if not (1 <= h <= MAX_INDEX + 1 and 1 <= w <= MAX_INDEX + 1):
        raise BtfquiltError(
            f"expected 1 to {MAX_INDEX + 1} texels per side, got {h} x {w}", field="size"
        )
    if tileable and (overlap < 1 or min(h, w) < 2 * (patch - overlap)):
        raise BtfquiltError(
            f"a tileable map needs an overlap and at least {2 * (patch - overlap)} texels per side",
            field="tileable",
        )
    if p < 0 or not np.isfinite(p):
        raise BtfquiltError(f"expected p >= 0, got {p}", field="p")
    if rule not in RULES:
        raise BtfquiltError(f"expected one of {RULES}, got {rule!r}", field="rule")
    if not (0 <= tolerance and np.isfinite(tolerance)):  # NaN fails too
        raise BtfquiltError(f"expected tolerance >= 0, got {tolerance}", field="tolerance")


def quilt(
    features: NDArray[np.floating[Any]],
    size: tuple[int, int],
    patch: int = 32,
    overlap: int | None = None,
    *,
    rule: str = "seam",
    candidates: int = CANDIDATES,
    p: float = 0.1,
    tolerance: float = 0.1,
    seed: int = 0,
    tileable: bool = False,
    sample_wraps: bool = False,
    cut: bool = True,
    cut_cost: str = "seam",
    cut_jump: int = CUT_JUMP,
    cut_features: NDArray[np.floating[Any]] | None = None,
    identity: NDArray[Any] | None = None,
    threads: int | None = None,
    progress: bool | None = None,
) -> QuiltingMap:
    """Synthesize a Quilting Map of ``size`` from a feature image of the sample.

    The defaults are the measured best (see the module's docstring for the numbers);
    ``overlap=round(patch / 6), rule="paper", cut_cost="overlap", cut_jump=1`` is the paper's
    method.

    Parameters
    ----------
    features : ndarray of shape (Hs, Ws, C)
        Matching features, weights applied as square roots (equation 1).
    size : (int, int)
        Output (rows, cols): any size.
    patch, overlap : int
        Patch edge and overlap in texels. By default the overlap is chosen as the map is made: the
        narrowest of :data:`OVERLAP_FRACTIONS` of the patch (a third: twice Efros and Freeman's
        patch / 6) whose first rows of patches (:data:`TRIAL_PATCHES` of them) join within a seam
        ratio of :data:`TRIAL_SEAM_RATIO` on the cut features; else those rows are placed again with
        the next (when none passes, the widest is kept: first rows are too few to rank overlaps that
        all fail; on pebbles, seed 4, the smoothest were 1/2's, whose map ended at 1.59, against
        1.50 with 5/8); the map's ``overlap_trials`` lists them. How wide an overlap must be depends
        on the material: the cut needs room to go around its elements. On the built-in 64x64 samples
        with 32-texel patches, beetle and weave take a third of the patch, leather 5/8 and pebbles
        (stones about 15 texels across) 3/4; with 64-texel patches on their 256x256 samples, a third
        is wide enough for pebbles too. patch / 6 -> patch / 3 lowers the worst seam ratio of the
        built-in materials from 2.2 to 1.7, for 1.4 times the patches; patch / 2, 5 / 8 and 3 / 4
        lower it to 1.59, 1.40 and 1.27, for 1.6, 2.8 and 5.8 times the patches of patch / 3.
    rule : str
        How a patch is chosen among the candidates: ``"seam"`` (default) cuts the
        ``candidates`` best matches (by the SSD of equation 1) and places the one whose cut
        joins the least different texels (the ``cut_cost="seam"`` price, on ``cut_features``);
        ``"paper"`` draws one at random among those within the tolerance p of equation (2) (the
        best when none is); ``"efros-freeman"`` among those within 1 + ``tolerance`` of the
        best. On the built-in materials ``"seam"`` lowers the
        seam ratio by 20 to 40 % from ``"paper"`` (whose p = 0.1 accepts hardly any candidate
        but the best).
    candidates : int
        Short list of the rule ``"seam"``. From 16, 8 raises the worst seam ratio (pebbles) by
        6 %; 32 lowers it by 3 % but raises leather's by 7 %, for twice the pricing. Pruning
        the list to the matches near the best SSD raises the seam ratio: the cheapest seam is
        often not among the closest matches.
    p : float
        Tolerance of equation (2) (rule ``"paper"``).
    tolerance : float
        Tolerance of the rule ``"efros-freeman"``.
    seed : int
        Seeds the random choices; the same seed gives the same map, byte for byte.
    tileable : bool
        Make a toroidal map whose edges match each other.
    sample_wraps : bool
        The sample is periodic (as the built-in materials are): patches may be taken across its
        edges, so every texel can start one. Off by default: the sample's own continuation
        then matches every overlap perfectly, and the map becomes the sample tiled, seamless
        but repeating with the sample's period (with the continuation excluded, shifted
        copies of it take its place; excluding those too, the seam ratio is no better than
        without wrapping).
    cut : bool
        Join patches along a minimum-cost boundary cut (else the new patch covers the overlap).
    cut_cost : str
        What a cut costs: ``"seam"`` (default) the squared feature differences of the pairs of
        texels it joins, which is what the seam ratio measures; ``"overlap"`` the overlap error
        e of equation (3) at the texels either side (Kwatra et al. 2003's form of the paper's
        cut). ``"seam"`` lowers the seam ratio by 7 to 40 %.
    cut_jump : int
        How many texels a seam cut may move from one row to the next: 1 as in equation (4),
        0 (default) any number (the texels it moves across are priced too): 1 to 4 % lower
        seam ratios than 1, at the same cost.
    cut_features : ndarray of shape (Hs, Ws, C'), optional
        Features for the boundary cut (equation 3, weights rho(i) alpha_j); default ``features``.
    identity : ndarray, optional
        What identifies the sample in the map's ``sample_hash`` (default: ``features``).
    threads : int, optional
        Threads placing patches (default: the cores, at most :data:`MAX_THREADS`, where a
        patch's search costs enough for them to pay, :data:`THREADED_COST`; else one); the map
        is the same on any number.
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
    h, w = size
    checked = default_overlap(patch) if overlap is None else overlap  # the trials only widen it
    _validate((hs, ws), (h, w), patch, checked, p, rule, tolerance, tileable)
    if cut_cost not in CUT_COSTS:
        raise BtfquiltError(f"expected one of {CUT_COSTS}, got {cut_cost!r}", field="cut_cost")
    if candidates < 1:
        raise BtfquiltError(f"expected at least 1, got {candidates}", field="candidates")
    if cut_jump < 0:
        raise BtfquiltError(f"expected 0 (any) or more, got {cut_jump}", field="cut_jump")
    if threads is not None and threads < 1:
        raise BtfquiltError(f"expected at least 1, got {threads}", field="threads")

    def start(ov: int) -> _Quilt:
        job = _Quilt(f, g, size, patch, ov, search, rule=rule, candidates=candidates, p=p,
                     tolerance=tolerance, seed=seed, tileable=tileable, cut=cut,
                     cut_cost=cut_cost, cut_jump=cut_jump)  # fmt: skip
        bar.reset(total=job.patches)
        bar.set_description_str(f"quilt, overlap {ov}")
        return job

    search = PatchSearch(f, patch, wrap=sample_wraps)  # shared by the overlaps tried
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
        "p": p,
        "rule": rule,
        "candidates": candidates,
        "tolerance": tolerance,
        "seed": seed,
        "tileable": tileable,
        "cut": cut,
        "cut_cost": cut_cost,
        "cut_jump": cut_jump,
        "sample_wraps": sample_wraps,
    }
    return QuiltingMap(job.indices, job.patch_ids, meta)


class _Quilt:
    """One map being quilted with one overlap: its canvases, and each patch chosen and placed
    (:meth:`place`), on several threads at once where :meth:`run` keeps the patches apart."""

    def __init__(
        self,
        f: NDArray[np.float32],
        g: NDArray[np.float32],
        size: tuple[int, int],
        patch: int,
        overlap: int,
        search: PatchSearch,
        *,
        rule: str,
        candidates: int,
        p: float,
        tolerance: float,
        seed: int,
        tileable: bool,
        cut: bool,
        cut_cost: str,
        cut_jump: int,
    ) -> None:
        self.f, self.g, self.search = f, g, search
        self.h, self.w = size
        self.patch, self.overlap, self.tileable = patch, overlap, tileable
        self.rule, self.candidates, self.p, self.tolerance = rule, candidates, p, tolerance
        self.seed, self.cut, self.cut_jump = seed, cut, cut_jump
        self.seam = cut_cost == "seam"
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
        """The first rows of patches (at least two) holding :data:`TRIAL_PATCHES`."""
        return min(len(self.ys), max(2, -(-TRIAL_PATCHES // len(self.xs))))

    def seam_ratio(self, rows: int) -> float:
        """The seam ratio, on the cut features, of the first ``rows`` rows of patches, down to
        where the next row's overlap starts: what the rest of the map leaves as it is (the wrap
        of a tileable map aside)."""
        bottom = self.h if rows == len(self.ys) else self.ys[rows]
        meta = {"sample_shape": list(self.g.shape[:2]), "sample_wraps": self.search.wrap}
        qm = QuiltingMap(self.indices[:bottom], self.patch_ids[:bottom], meta)
        return seam_ratio(qm, self.g)

    def _above(self) -> list[int]:
        """For each column, how many patches of the row above must be placed before it: all
        within a texel of it, so that no two patches placed at once read or write the same
        texels (a tileable map's rows wrap around: there the whole row)."""
        n = len(self.xs)
        if self.tileable:
            return [n] * n
        return [
            next((i for i, x in enumerate(self.xs) if x > xc + self.patch), n) for xc in self.xs
        ]

    def run(self, r0: int, r1: int, threads: int, bar: Any) -> None:
        """Place the patches of rows ``r0`` .. ``r1`` - 1 (the rows above are placed): row r on
        thread r mod ``threads`` (thread 0 the caller's, where an interrupt arrives), each patch
        once the row above has placed those near it. The map is the same on any number of
        threads."""
        n, need = len(self.xs), self._above()
        done = dict.fromkeys(range(r0 - 1, r1), 0)
        done[r0 - 1] = n
        cv = threading.Condition()
        stop: list[BaseException | None] = []  # set: every thread returns at its next patch

        def work(t: int) -> None:
            for r in range(r0 + t, r1, threads):
                for c in range(n):
                    with cv:
                        while done[r - 1] < need[c] and not stop:
                            cv.wait()
                        if stop:
                            return
                    self.place(r, c)
                    with cv:
                        done[r] = c + 1
                        self.placed += 1
                        cv.notify_all()
                    if t == 0:
                        bar.update(self.placed - bar.n)

        def helper(t: int) -> None:
            try:
                work(t)
            except BaseException as e:
                with cv:
                    stop.append(e)
                    cv.notify_all()

        helpers = [
            threading.Thread(target=helper, args=(t,)) for t in range(1, min(threads, r1 - r0))
        ]
        for th in helpers:
            th.start()
        try:
            work(0)
            for th in helpers:
                th.join()
        finally:
            with cv:
                stop.append(None)
                cv.notify_all()
            for th in helpers:
                th.join()
        errors = [e for e in stop if e is not None]
        if errors:
            raise errors[0]
        bar.update(self.placed - bar.n)

    def place(self, r: int, c: int) -> None:
        """Choose the patch of row ``r``, column ``c`` and place it."""
        ys, xs, patch, h, w, tileable = self.ys, self.xs, self.patch, self.h, self.w, self.tileable
        f, g, search, filled = self.f, self.g, self.search, self.filled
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
        if overlapping and ((self.cut and self.seam) or self.rule == "seam"):
            old, placed = _footprint(
                self.cut_canvas, filled, y - 1, x - 1, ph + 2, pw + 2, tileable
            )

        span_r, span_c = search.positions
        new = None  # where the new patch shows, once a cut decides it
        if not overlapping:
            rng = np.random.default_rng((self.seed, k))  # a stream per patch: any thread order
            cy, cx = int(rng.integers(0, span_r)), int(rng.integers(0, span_c))
        else:
            template = np.zeros((patch, patch, f.shape[2]), dtype=np.float32)
            template[:ph, :pw] = self.canvas[out]  # zero where nothing is placed yet
            costs = search.costs(template, mask).ravel()
            if self.rule == "seam":
                short, corners = _shortlist(costs, min(self.candidates, costs.size), span_c)
                jump = self.cut_jump
                if self.cut and self.seam:  # the cheapest's cut comes with its price
                    priced, new = seam_choice(old, placed, g, corners, jump=jump, **strips)
                else:
                    priced = seam_costs(old, placed, g, corners, jump=jump, bound=True, **strips)
                pick = int(short[int(np.argmin(priced))])
            else:
                if self.rule == "paper":
                    limit = self.p**2 * float(np.square(template).sum(dtype=np.float64))
                else:
                    limit = (1.0 + self.tolerance) ** 2 * float(costs.min())
                ok = np.flatnonzero(costs <= limit)
                rng = np.random.default_rng((self.seed, k))
                pick = int(rng.choice(ok)) if len(ok) else int(np.argmin(costs))
            cy, cx = divmod(pick, span_c)

        if self.cut and overlapping:
            if new is None:
                src = _window(cy, ph, f.shape[0], cx, pw, f.shape[1])
                if self.seam:
                    new = seam_cut_mask(old, placed, g[src], jump=self.cut_jump, **strips)
                else:
                    d = self.cut_canvas[out] - g[src]
                    new = cut_mask(np.einsum("ijc,ijc->ij", d, d).astype(np.float64), **strips)
            new |= ~mask[:ph, :pw]  # never leave a texel unfilled
        else:
            new = np.ones((ph, pw), dtype=bool)
        main, main_src, extra, extra_src = self.targets
        _place(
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
    _validate((hs, ws), (h, w), patch, overlap, 0.0, "paper", 0.0, False)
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
