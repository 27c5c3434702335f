"""Boundary cuts through an overlap, by dynamic programming (SPEC equations 3, 4).

For a vertical overlap strip with per-pixel error e (weighted over views and coefficients, eq. 3)

    E[k, l] = e[k, l] + min(E[k-1, l-1], E[k-1, l], E[k-1, l+1])          (4)

and the path is traced back from the smallest E of the last row; the path's texel is the first
of the new patch (:func:`cut_mask`, the paper's cut). :func:`seam_cut_mask` solves the same
recursion with the cost of what the cut actually shows, the pairs of texels it puts side by
side (below). Horizontal strips are the same problem transposed; strips on the far sides (the
wrap of a tileable map) the same problem mirrored. An L-shaped overlap combines the cuts: a
pixel takes the new patch when it lies on the new patch's side of every cut.
"""

from __future__ import annotations

import numpy as np
from numba import njit
from numba.typed import List
from numpy.typing import NDArray

__all__ = ["CUT_COSTS", "cut_mask", "seam_costs", "seam_cut_mask", "vertical_cut"]

CUT_COSTS = ("seam", "overlap")


@njit(cache=True, nogil=True)
def vertical_cut(err: NDArray[np.float64]) -> NDArray[np.intp]:
    """The connected top-to-bottom path of least total error through ``err`` (h, w).

    Returns the path's column in each row, shape (h,); successive columns differ by at most 1.
    """
    h, w = err.shape
    acc = err.copy()
    for k in range(1, h):
        for j in range(w):
            best = acc[k - 1, j]
            if j > 0 and acc[k - 1, j - 1] < best:
                best = acc[k - 1, j - 1]
            if j < w - 1 and acc[k - 1, j + 1] < best:
                best = acc[k - 1, j + 1]
            acc[k, j] += best
    path = np.empty(h, dtype=np.intp)
    path[h - 1] = np.argmin(acc[h - 1])
    for k in range(h - 2, -1, -1):
        j = path[k + 1]
        lo, hi = max(j - 1, 0), min(j + 2, w)
        path[k] = lo + np.argmin(acc[k, lo:hi])
    return path


def _left_side(err: NDArray[np.float64], width: int) -> NDArray[np.bool_]:
    """New-patch mask of a patch whose left ``width`` columns overlap: True right of the cut.

    Cutting just before column l joins the old texel at l - 1 to the new one at l, so the cut
    there costs the error of both (as in Kwatra et al. 2003): measured, it leaves smoother seams
    than the error of one texel alone.
    """
    e = err[:, :width].copy()
    e[:, 1:] += err[:, : width - 1]
    e[:, 0] *= 2  # the old texel left of the strip has no error of its own to add: no bias
    path = vertical_cut(e)
    return np.arange(err.shape[1])[None, :] >= path[:, None]


def cut_mask(
    err: NDArray[np.float64], left: int = 0, top: int = 0, right: int = 0, bottom: int = 0
) -> NDArray[np.bool_]:
    """Where the new patch shows, given its per-pixel overlap error and overlap widths.

    Parameters
    ----------
    err : ndarray of shape (ph, pw)
        Error between the placed output and the new patch (eq. 3); used only inside the strips.
    left, top, right, bottom : int
        Widths of the overlap strips on each side (0: none).

    Returns
    -------
    ndarray of bool, shape (ph, pw)
        True where the new patch replaces the output.
    """
    mask = np.ones(err.shape, dtype=bool)
    if left:
        mask &= _left_side(err, left)
    if right:
        mask &= _left_side(err[:, ::-1], right)[:, ::-1]
    if top:
        mask &= _left_side(err.T, top).T
    if bottom:
        mask &= _left_side(err[::-1].T, bottom).T[::-1]
    return mask


# -- the seam's own cost -----------------------------------------------------------------------
#
# The cut above prices a cut by the overlap error e at the texels next to it, a stand-in for what
# shows: the texels that end up side by side across the cut. Here a cut is priced by exactly
# those pairs. A cut through a left strip is a boundary b_k per row (texels before it old, from
# it on new): row k then joins old(k, b_k - 1) to new(k, b_k), and a move of the boundary from
# one row to the next joins old and new texels vertically, one pair per column it moves across.
# Summed over those pairs, the squared feature difference is the numerator of the seam ratio
# (over the features); the dynamic programme of equation (4) minimizes it exactly over
# boundaries that move by at most ``jump`` texels a row (0: any number, found in two sweeps a
# row, each move priced by the pairs it crosses). Strips on the other sides are the same problem
# mirrored or transposed (``orient``: 0 left, 1 right, 2 top, 3 bottom).


@njit(cache=True, nogil=True)
def _frame(orient: int, ph: int, pw: int) -> tuple[int, int, int, int, int, int]:
    """Patch (row, col) of strip (row k, column b) is (i0 + k di_k + b di_b, j0 + k dj_k + b dj_b):
    the six coefficients for a strip on the left, right, top or bottom (``orient`` 0 to 3)."""
    if orient == 0:
        return 0, 1, 0, 0, 0, 1
    if orient == 1:
        return 0, 1, 0, pw - 1, 0, -1
    if orient == 2:
        return 0, 0, 1, 0, 1, 0
    return ph - 1, 0, -1, 0, 1, 0


@njit(cache=True, nogil=True)
def _old_strip(old, ok, orient, width):
    """The placed texels of a strip: o[k, b + 1] is old(k, b) (b = -1: the texel before the
    strip), ``o_ok`` 1 where they are placed; ``z_ok`` 1 where the new patch has a texel (k, b).
    """
    ph, pw, nc = old.shape[0] - 2, old.shape[1] - 2, old.shape[2]
    i0, dik, dib, j0, djk, djb = _frame(orient, ph, pw)
    n = ph if orient < 2 else pw
    o = np.zeros((n, width + 1, nc), dtype=np.float32)
    o_ok = np.zeros((n, width + 1), dtype=np.float32)
    z_ok = np.zeros((n, width + 1), dtype=np.float32)
    for k in range(n):
        for b in range(-1, width + 1):
            i, j = i0 + k * dik + b * dib, j0 + k * djk + b * djb
            if b < width and ok[i + 1, j + 1]:
                o_ok[k, b + 1] = 1.0
                for ch in range(nc):
                    o[k, b + 1, ch] = old[i + 1, j + 1, ch]
            if b >= 0 and 0 <= i < ph and 0 <= j < pw:
                z_ok[k, b] = 1.0
    return o, o_ok, z_ok


@njit(cache=True, fastmath=True, nogil=True)
def _row_pairs(o, o_ok, z_ok, z, k, across, down, up):
    """The squared differences of the pairs a cut may join in row k: across[k, b] old(k, b - 1)
    beside new(k, b); down[k, j] new(k - 1, j) above old(k, j) (a boundary moving right across
    column j); up[k, j] old(k - 1, j) above new(k, j) (moving left). Zero where a texel is
    missing."""
    m1, nc = o.shape[1], o.shape[2]
    for b in range(m1):
        v = np.float32(0.0)
        for ch in range(nc):
            d = o[k, b, ch] - z[k, b, ch]
            v += d * d
        across[k, b] = v * o_ok[k, b] * z_ok[k, b]
    if k == 0:
        return
    for j in range(m1 - 1):
        vd = np.float32(0.0)
        vu = np.float32(0.0)
        for ch in range(nc):
            d = o[k, j + 1, ch] - z[k - 1, j, ch]
            vd += d * d
            d = o[k - 1, j + 1, ch] - z[k, j, ch]
            vu += d * d
        down[k, j] = vd * o_ok[k, j + 1] * z_ok[k - 1, j]
        up[k, j] = vu * o_ok[k - 1, j + 1] * z_ok[k, j]


@njit(cache=True, fastmath=True, nogil=True)
def _strip_dp(o, o_ok, z_ok, z, across, down, up, jump, path, acc, nxt, came, limit):
    """Equation (4) over the seam's pairs (computed a row at a time): the least total cost of a
    boundary moving at most ``jump`` columns a row (0: any); the boundary per row is written to
    ``path`` when that has room. Costs only grow row by row, so once every boundary costs at
    least ``limit`` the strip is abandoned: inf. ``across``, ``down``, ``up``, ``came`` (n,
    m + 1), ``acc`` and ``nxt`` (m + 1) are scratch."""
    n, m1 = across.shape
    keep = len(path) > 0
    free = jump <= 0 or jump >= m1 - 1
    _row_pairs(o, o_ok, z_ok, z, 0, across, down, up)
    for b in range(m1):
        acc[b] = across[0, b]
    for k in range(1, n):
        if acc.min() >= limit:
            return np.inf
        _row_pairs(o, o_ok, z_ok, z, k, across, down, up)
        if free and not keep:  # any move, cost only: two sweeps carrying the pairs crossed
            nxt[0] = acc[0]
            for b in range(1, m1):  # from the left: the boundary moved right across b - 1
                nxt[b] = min(acc[b], nxt[b - 1] + down[k, b - 1])
            for b in range(m1 - 2, -1, -1):  # from the right: moved left across b
                nxt[b] = min(nxt[b], nxt[b + 1] + up[k, b])
        elif free:  # the same, remembering where each boundary came from
            for b in range(m1):
                nxt[b] = acc[b]
                came[k, b] = b
            for b in range(1, m1):
                v = nxt[b - 1] + down[k, b - 1]
                if v < nxt[b]:
                    nxt[b] = v
                    came[k, b] = came[k, b - 1]
            for b in range(m1 - 2, -1, -1):
                v = nxt[b + 1] + up[k, b]
                if v < nxt[b]:
                    nxt[b] = v
                    came[k, b] = came[k, b + 1]
        else:
            for b in range(m1):
                best, arg = acc[b], b
                moved = 0.0
                for q in range(b - 1, max(-1, b - jump - 1), -1):  # moving right across q .. b - 1
                    moved += down[k, q]
                    if acc[q] + moved < best:
                        best, arg = acc[q] + moved, q
                moved = 0.0
                for q in range(b + 1, min(m1, b + jump + 1)):  # moving left across b .. q - 1
                    moved += up[k, q - 1]
                    if acc[q] + moved < best:
                        best, arg = acc[q] + moved, q
                nxt[b] = best
                if keep:
                    came[k, b] = arg
        for b in range(m1):
            acc[b] = nxt[b] + across[k, b]
    b = int(np.argmin(acc[:m1]))
    if keep:
        path[n - 1] = b
        for k in range(n - 1, 0, -1):
            path[k - 1] = came[k, path[k]]
    return acc[b]


@njit(cache=True, nogil=True)
def _gather(new, cy, cx, orient, ph, pw, z_ok, z):
    """z[k, b] = new(k, b) of the patch with its corner at (cy, cx) of ``new``."""
    n, m1, nc = z.shape
    hs, ws = new.shape[0], new.shape[1]
    i0, dik, dib, j0, djk, djb = _frame(orient, ph, pw)
    wrap = cy + ph > hs or cx + pw > ws
    for k in range(n):
        for b in range(m1):
            if z_ok[k, b]:
                r = cy + i0 + k * dik + b * dib
                c = cx + j0 + k * djk + b * djb
                if wrap:
                    r, c = r % hs, c % ws
                for ch in range(nc):
                    z[k, b, ch] = new[r, c, ch]


@njit(cache=True, nogil=True)
def _seam_costs(old, ok, sample, corners, widths, jump, path, bound):
    """Seam costs of patches of ``sample`` at ``corners``, summed over the strips; with one
    corner and room in ``path`` (4, longest strip), also the boundaries of each strip. With
    ``bound``, only the cheapest is exact: a corner is abandoned once its cost reaches the
    cheapest so far (inf, or a partial sum at least that), which leaves the argmin as it is."""
    ph, pw = old.shape[0] - 2, old.shape[1] - 2
    keep = path.shape[1] > 0
    orients = List()
    strips = List()  # per strip: its placed texels, then scratch (C-contiguous: vectorized)
    for orient in range(4):
        if widths[orient]:
            o, o_ok, z_ok = _old_strip(old, ok, orient, widths[orient])
            n, m1 = o_ok.shape
            came = np.zeros((n, m1) if keep else (1, 1), dtype=np.intp)
            scratch = (
                np.zeros_like(o),
                np.zeros_like(o_ok),
                np.zeros_like(o_ok),
                np.zeros_like(o_ok),
            )
            orients.append(orient)
            strips.append((o, o_ok, z_ok, scratch, np.empty(m1), np.empty(m1), came))
    out = np.zeros(len(corners))
    best = np.inf
    for i in range(len(corners)):
        total = 0.0
        for s in range(len(strips)):
            o, o_ok, z_ok, (z, across, down, up), acc, nxt, came = strips[s]
            _gather(sample, corners[i, 0], corners[i, 1], orients[s], ph, pw, z_ok, z)
            p = path[orients[s], : o.shape[0]] if keep else path[orients[s], :0]
            total += _strip_dp(
                o, o_ok, z_ok, z, across, down, up, jump, p, acc, nxt, came, best - total
            )
            if total >= best:
                break
        out[i] = total
        if bound and total < best:
            best = total
    return out


def _strips(left: int, right: int, top: int, bottom: int) -> NDArray[np.intp]:
    return np.array([left, right, top, bottom], dtype=np.intp)


def seam_costs(
    old: NDArray[np.float32],
    ok: NDArray[np.bool_],
    sample: NDArray[np.float32],
    corners: NDArray[np.intp],
    left: int = 0,
    top: int = 0,
    right: int = 0,
    bottom: int = 0,
    jump: int = 1,
    bound: bool = False,
) -> NDArray[np.float64]:
    """The seam cost of the best cut (summed over the strips) for patches of ``sample`` with
    their corners at each of ``corners`` (n, 2), modulo the sample's size; see
    :func:`seam_cut_mask` for the rest. With ``bound``, only the argmin is wanted: the others
    are priced only until they reach the cheapest so far (then inf, or at least that), which
    spares most of their pairs when the corners come best first."""
    c = np.ascontiguousarray(corners, dtype=np.intp).reshape(-1, 2)
    none = np.zeros((4, 0), dtype=np.intp)
    out: NDArray[np.float64] = _seam_costs(
        old, ok, sample, c, _strips(left, right, top, bottom), jump, none, bound
    )
    return out


def seam_cut_mask(
    old: NDArray[np.float32],
    ok: NDArray[np.bool_],
    new: NDArray[np.float32],
    left: int = 0,
    top: int = 0,
    right: int = 0,
    bottom: int = 0,
    jump: int = 1,
) -> NDArray[np.bool_]:
    """Where the new patch shows, each cut priced by the pairs of texels it joins.

    Parameters
    ----------
    old : ndarray of shape (ph + 2, pw + 2, C)
        The output's cut features over the patch's footprint and one texel around it.
    ok : ndarray of bool, shape (ph + 2, pw + 2)
        Where ``old`` holds a placed texel.
    new : ndarray of shape (ph, pw, C)
        The new patch's cut features.
    left, top, right, bottom : int
        Widths of the overlap strips on each side (0: none).
    jump : int
        The most texels a cut moves from one row (column) to the next: 1 as in equation (4),
        0 any number.
    """
    ph, pw = new.shape[:2]
    widths = _strips(left, right, top, bottom)
    paths = np.zeros((4, max(ph, pw)), dtype=np.intp)
    corner = np.zeros((1, 2), dtype=np.intp)
    _seam_costs(old, ok, np.ascontiguousarray(new), corner, widths, jump, paths, False)
    return _new_side(paths, widths, ph, pw)


@njit(cache=True, nogil=True)
def _new_side(paths, widths, ph, pw):
    """Where the new patch shows: on its side of the boundary of every strip (``paths[orient,
    k]``, the first new texel of row k of the strip, counted from the strip's outer edge)."""
    mask = np.ones((ph, pw), dtype=np.bool_)
    for orient in range(4):
        if widths[orient] == 0:
            continue
        for i in range(ph):
            for j in range(pw):
                if orient == 0:
                    outside = j < paths[0, i]
                elif orient == 1:
                    outside = pw - 1 - j < paths[1, i]
                elif orient == 2:
                    outside = i < paths[2, j]
                else:
                    outside = ph - 1 - i < paths[3, j]
                if outside:
                    mask[i, j] = False
    return mask
