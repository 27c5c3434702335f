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

__all__ = ["CUT_COSTS", "cut_mask", "seam_choice", "seam_costs", "seam_cut_mask", "vertical_cut"]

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
    there costs the error of both (as in Kwatra et al. 2003), which leaves smoother seams than
    the error of one texel alone.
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


@njit(cache=True, nogil=True, inline="always")
def _placement(new, corner, frame):
    """Where row k, column b of a strip of the new patch lies in ``new``: (r0 + k dr_k + b dr_b,
    c0 + k dc_k + b dc_b), modulo its size when ``wrap``; the patch's corner (row, col) is at
    ``corner``, ``frame`` = (orient, ph, pw)."""
    orient, ph, pw = frame
    i0, dik, dib, j0, djk, djb = _frame(orient, ph, pw)
    cy, cx = corner[0], corner[1]
    wrap = cy + ph > new.shape[0] or cx + pw > new.shape[1]
    return cy + i0, dik, dib, cx + j0, djk, djb, wrap


@njit(cache=True, nogil=True, inline="always")
def _gather_row(new, at, z_ok, k, zk):
    """zk[b] = new(k, b), the strip's row k of the new patch placed ``at`` (:func:`_placement`)."""
    r0, drk, drb, c0, dck, dcb, wrap = at
    hs, ws = new.shape[0], new.shape[1]
    for b in range(zk.shape[0]):
        if z_ok[k, b]:
            r = r0 + k * drk + b * drb
            c = c0 + k * dck + b * dcb
            if wrap:
                r, c = r % hs, c % ws
            for ch in range(zk.shape[1]):
                zk[b, ch] = new[r, c, ch]


@njit(cache=True, fastmath=True, nogil=True, inline="always")
def _across(o, o_ok, z_ok, zk, k, b):
    """old(k, b - 1) beside new(k, b): what a boundary before column b of row k joins."""
    v = np.float32(0.0)
    for ch in range(o.shape[2]):
        d = o[k, b, ch] - zk[b, ch]
        v += d * d
    return v * o_ok[k, b] * z_ok[k, b]


@njit(cache=True, fastmath=True, nogil=True, inline="always")
def _down(o, o_ok, z_ok, zp, k, j):
    """new(k - 1, j) above old(k, j): what a boundary moving right across column j joins."""
    v = np.float32(0.0)
    for ch in range(o.shape[2]):
        d = o[k, j + 1, ch] - zp[j, ch]
        v += d * d
    return v * o_ok[k, j + 1] * z_ok[k - 1, j]


@njit(cache=True, fastmath=True, nogil=True, inline="always")
def _up(o, o_ok, z_ok, zk, k, j):
    """old(k - 1, j) above new(k, j): what a boundary moving left across column j joins."""
    v = np.float32(0.0)
    for ch in range(o.shape[2]):
        d = o[k - 1, j + 1, ch] - zk[j, ch]
        v += d * d
    return v * o_ok[k - 1, j + 1] * z_ok[k, j]


@njit(cache=True, fastmath=True, nogil=True, inline="always")
def _low(acc):
    low = acc[0]
    for b in range(1, len(acc)):
        low = min(low, acc[b])
    return low


@njit(cache=True, fastmath=True, nogil=True)
def _strip_dp(o, o_ok, z_ok, new, corner, frame, jump, path, scratch, came, limit):
    """Equation (4) over the seam's pairs of one strip: the least total cost of a boundary
    moving at most ``jump`` columns a row (0: any); the boundary per row is written to ``path``
    when that has room. The new patch has its corner (row, col) at ``corner`` of ``new``
    (``frame`` = (orient, ph, pw)); its texels are gathered a row at a time, and costs only
    grow row by row, so once every boundary costs at least ``limit`` the strip is abandoned:
    inf. ``scratch`` = (z (2, m + 1, C), down, up, acc, nxt (m + 1)) and ``came`` (n, m + 1)
    are work space."""
    z, down, up, acc, nxt = scratch
    n, m1 = o.shape[0], o.shape[1]
    free = jump <= 0 or jump >= m1 - 1
    keep = len(path) > 0
    at = _placement(new, corner, frame)
    for k in range(n):
        zk, zp = z[k & 1], z[(k + 1) & 1]
        _gather_row(new, at, z_ok, k, zk)
        if k == 0:
            for b in range(m1):
                acc[b] = _across(o, o_ok, z_ok, zk, 0, b)
            continue
        if _low(acc) >= limit:
            return np.inf
        if free and not keep:  # the default, cost only: the two sweeps carry the pairs crossed
            nxt[0] = acc[0]
            for b in range(1, m1):  # from the left: the boundary moved right across b - 1
                nxt[b] = min(acc[b], nxt[b - 1] + _down(o, o_ok, z_ok, zp, k, b - 1))
            for b in range(m1 - 2, -1, -1):  # from the right: moved left across b
                nxt[b] = min(nxt[b], nxt[b + 1] + _up(o, o_ok, z_ok, zk, k, b))
            for b in range(m1):
                acc[b] = nxt[b] + _across(o, o_ok, z_ok, zk, k, b)
            continue
        for j in range(m1 - 1):
            down[j] = _down(o, o_ok, z_ok, zp, k, j)
            up[j] = _up(o, o_ok, z_ok, zk, k, j)
        if free:  # the two sweeps, remembering where each boundary came from
            for b in range(m1):
                nxt[b] = acc[b]
                came[k, b] = b
            for b in range(1, m1):
                v = nxt[b - 1] + down[b - 1]
                if v < nxt[b]:
                    nxt[b] = v
                    came[k, b] = came[k, b - 1]
            for b in range(m1 - 2, -1, -1):
                v = nxt[b + 1] + up[b]
                if v < nxt[b]:
                    nxt[b] = v
                    came[k, b] = came[k, b + 1]
        else:
            for b in range(m1):
                best, arg = acc[b], b
                moved = 0.0
                for q in range(b - 1, max(-1, b - jump - 1), -1):  # moving right across q .. b - 1
                    moved += down[q]
                    if acc[q] + moved < best:
                        best, arg = acc[q] + moved, q
                moved = 0.0
                for q in range(b + 1, min(m1, b + jump + 1)):  # moving left across b .. q - 1
                    moved += up[q - 1]
                    if acc[q] + moved < best:
                        best, arg = acc[q] + moved, q
                nxt[b] = best
                came[k, b] = arg
        for b in range(m1):
            acc[b] = nxt[b] + _across(o, o_ok, z_ok, zk, k, b)
    b = int(np.argmin(acc))
    if keep:
        path[n - 1] = b
        for k in range(n - 1, 0, -1):
            path[k - 1] = came[k, path[k]]
    return acc[b]


@njit(cache=True, nogil=True)
def _price(strips, sample, corner, frame, jump, paths, came, best):
    """The seam cost of the patch at ``corner``: its strips' (orient, (o, o_ok, z_ok), scratch)
    summed, abandoned once at least ``best``; the boundaries go to ``paths`` when it has room."""
    total = 0.0
    for s in range(len(strips)):
        orient, (o, o_ok, z_ok), scratch = strips[s]
        f = (orient, frame[1], frame[2])
        p = paths[orient, : o.shape[0]]
        total += _strip_dp(o, o_ok, z_ok, sample, corner, f, jump, p, scratch, came, best - total)
        if total >= best:
            break
    return total


@njit(cache=True, nogil=True)
def _seam_costs(old, ok, sample, corners, widths, jump, path, bound):
    """Seam costs of patches of ``sample`` at ``corners``, summed over the strips; when
    ``path`` has room (4, longest strip), also the boundaries of each strip of the cheapest.
    With ``bound``, only the cheapest is exact: a corner is abandoned once its cost reaches the
    cheapest so far (inf, or a partial sum at least that), which leaves the argmin as it is."""
    ph, pw = old.shape[0] - 2, old.shape[1] - 2
    strips = List()  # per strip: orientation, placed texels, work space (contiguous: SIMD)
    for orient in range(4):
        m1 = widths[orient] + 1
        if m1 > 1:
            scratch = (
                np.zeros((2, m1, old.shape[2]), dtype=np.float32),
                np.zeros(m1, dtype=np.float32),
                np.zeros(m1, dtype=np.float32),
                np.zeros(m1),
                np.zeros(m1),
            )
            strips.append((orient, _old_strip(old, ok, orient, widths[orient]), scratch))
    came = np.zeros((max(ph, pw), widths.max() + 1), dtype=np.intp)
    frame = (0, ph, pw)
    # One corner's boundaries are kept as it is priced; of several, the cheapest's after.
    paths = path if len(corners) == 1 else path[:, :0]
    out = np.zeros(len(corners))
    best = np.inf
    for i in range(len(corners)):
        out[i] = _price(strips, sample, corners[i], frame, jump, paths, came, best)
        if bound:
            best = min(best, out[i])
    if path.shape[1] and len(corners) > 1:
        i = int(np.argmin(out))
        _price(strips, sample, corners[i], frame, jump, path, came, np.inf)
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
    corner = np.zeros((1, 2), dtype=np.intp)
    strips = (left, top, right, bottom)
    return seam_choice(old, ok, np.ascontiguousarray(new), corner, *strips, jump=jump)[1]


def seam_choice(
    old: NDArray[np.float32],
    ok: NDArray[np.bool_],
    sample: NDArray[np.float32],
    corners: NDArray[np.intp],
    left: int = 0,
    top: int = 0,
    right: int = 0,
    bottom: int = 0,
    jump: int = 1,
) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
    """:func:`seam_costs` with ``bound`` (only the argmin exact), and the mask of
    :func:`seam_cut_mask` of the cheapest, in one pass."""
    ph, pw = old.shape[0] - 2, old.shape[1] - 2
    widths = _strips(left, right, top, bottom)
    paths = np.zeros((4, max(ph, pw)), dtype=np.intp)
    c = np.ascontiguousarray(corners, dtype=np.intp).reshape(-1, 2)
    costs = _seam_costs(old, ok, sample, c, widths, jump, paths, True)
    return costs, _new_side(paths, widths, ph, pw)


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
