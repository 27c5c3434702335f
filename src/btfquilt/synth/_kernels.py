"""Numba kernels of the quilting loop: the candidates' short list, the output under a patch's
footprint, and the copy of a chosen patch into the output. They release the interpreter lock
(``nogil``), so that threads place patches at once (:mod:`.wavefront`)."""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True, nogil=True)
def shortlist(costs, m, span_c):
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
def footprint(canvas, filled, y, x, ph, pw, wrap):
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
def place_patch(canvas, cut_canvas, f, g, indices, patch_ids, filled, y, x, cy, cx, new, k):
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


@njit(cache=True, nogil=True)
def _shared_length(a, b, p, n, wrap):
    d = abs(a - b)
    if not wrap:
        return max(0, p - d)
    d %= n
    return max(0, p - d) + max(0, p - (n - d))


@njit(cache=True, nogil=True)
def usage(origins, r, c, above, corners, patch, hs, ws, wrap):
    """How much of each candidate's sample window the placed patches of ``origins`` (rows
    before ``r``, columns before ``above``; row ``r`` before ``c``) already took, over what
    uniform use would give: 1 on average, 0 before any patch."""
    out = np.zeros(corners.shape[0])
    count = 0
    for rr in range(r + 1):
        last = c if rr == r else above
        for cc in range(last):
            oy, ox = origins[rr, cc, 0], origins[rr, cc, 1]
            if oy < 0:
                continue
            count += 1
            for j in range(corners.shape[0]):
                ly = _shared_length(corners[j, 0], oy, patch, hs, wrap)
                if ly == 0:
                    continue
                out[j] += ly * _shared_length(corners[j, 1], ox, patch, ws, wrap)
    if count:
        out *= hs * ws / (count * float(patch) ** 4)
    return out
