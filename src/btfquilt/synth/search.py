"""Exhaustive patch search: the masked sum of squared differences at every candidate position.

For a template T (the already placed output under the new patch's footprint), a mask M (1 on
the overlap, 0 elsewhere) and the sample S, the cost of placing the patch with its corner at x is

    SSD(x) = sum_m M(m) |S(x + m) - T(m)|^2
           = sum_m M(m) |S(x + m)|^2  -  2 sum_m M(m) T(m) . S(x + m)  +  sum_m M(m) |T(m)|^2,

cross-correlations over the sample and a constant, computed for all x at once with FFTs [2].
The first term depends on the mask alone: the correlation of the sample's squared norm E with
the mask, computed once per mask and kept. A patch then costs one correlation of C channels,
summed over the channels in the frequency domain, and one inverse transform.

What makes it fast is that the overlap is thin. The mask is split into a few rectangles (the top
strip and the left strip of an L-shaped overlap; also the bottom and right strips of a ring);
each is correlated on its own with FFTs sized to it (overlap-save: the positions are cut into
blocks of N - h + 1, the sample's transforms of all blocks computed once per rectangle shape),
and only the template's few non-zero rows are transformed along the first axis. A 64x11 strip
against a 256x256 sample takes 64x256 transforms instead of 256x256, and the transforms of the
sample are never redone. Sizes are chosen per rectangle by a cost model over fast FFT lengths
(:func:`_fast_len`). Every position is still evaluated exactly: the result equals
brute force (within single-precision round-off).

References
----------
.. [1] Efros, Freeman, "Image quilting for texture synthesis and transfer", SIGGRAPH 2001.
.. [2] Kwatra et al., "Graphcut textures", SIGGRAPH 2003 (the FFT form of the SSD search).
"""

from __future__ import annotations

import functools
import math
import threading
from dataclasses import dataclass

import numpy as np
from numba import njit
from numpy import fft  # NumPy's pocketfft: SciPy's transforms, without SciPy's start-up
from numpy.typing import NDArray

__all__ = ["PatchSearch"]

F32 = NDArray[np.float32]
F64 = NDArray[np.float64]
C64 = NDArray[np.complex64]
Piece = tuple[int, int, int, int]  # a rectangle (row, col, h, w) of the patch
Located = tuple[int, int, int, int, tuple[int, int]]  # a piece and the plan it is correlated in

#: Rectangle shapes whose sample transforms are kept (each a few MiB for a 256x256 sample).
MAX_PLANS = 32
#: Masks whose energy term is kept (a float64 per position each).
MAX_MASKS = 64
#: A piece may be correlated with a shared plan of a larger rectangle when that is estimated at
#: most this much slower than a plan of its own (which costs a few correlations to build).
REUSE = 1.25


@functools.cache
def _fast_len(n: int) -> int:
    """The smallest 2^a 3^b 5^c of at least ``n``: a length the real FFT transforms fast (as
    ``scipy.fft.next_fast_len(n, real=True)``)."""
    best = 1 << max(n - 1, 0).bit_length()
    p5 = 1
    while p5 < best:
        p35 = p5
        while p35 < best:
            m = p35
            while m < n:
                m *= 2
            best = min(best, m)
            p35 *= 3
        p5 *= 5
    return best


@njit(cache=True, fastmath=True, nogil=True)
def _mac(s: C64, t: C64, c0: int, out: C64) -> None:  # pragma: no cover - compiled
    """out[b, k] = sum_c s[b, c0 + c, k] * conj(t[c, k]): the channel sum of the correlation."""
    nb, nk = s.shape[0], s.shape[2]
    for b in range(nb):
        o = out[b]
        for k in range(nk):
            o[k] = 0
        for c in range(t.shape[0]):
            sc = s[b, c0 + c]
            tc = t[c]
            for k in range(nk):
                o[k] += sc[k] * tc[k].conjugate()


@njit(cache=True, nogil=True)
def _load(template, mask, y, x, h, w, wp, rows, energy):  # pragma: no cover - compiled
    """rows[c, i, j] = (M T_c)(y + i, x + j), or with ``energy`` rows[C] = -M/2, over the
    piece's h x w texels, zero elsewhere in the plan's rectangle (rows.shape[1] x wp; the
    columns beyond it stay zero); returns the piece's sum M |T|^2 (0 for the energy)."""
    nc1, hp = rows.shape[0], rows.shape[1]
    norm = 0.0
    for i in range(hp):
        for j in range(wp):
            m = i < h and j < w and mask[y + i, x + j]
            if energy:
                rows[nc1 - 1, i, j] = np.float32(-0.5) if m else np.float32(0.0)
                continue
            for c in range(nc1 - 1):
                v = template[y + i, x + j, c] if m else np.float32(0.0)
                rows[c, i, j] = v
                norm += float(v * v)
    return norm


@njit(cache=True, nogil=True)
def _add_blocks(out, step_y, step_x, blocks_x, span, y, x, wrap, acc):  # pragma: no cover
    """acc[i, j] += corr[i + y, j + x] (modulo acc's shape when ``wrap``), where the rectangle's
    correlation corr, over ``span`` positions, comes in overlap-save blocks: out[b] holds its
    positions by * step_y + (0 .. step_y), bx * step_x + (0 .. step_x), b = by * blocks_x + bx."""
    ny, nx = acc.shape
    for b in range(out.shape[0]):
        by, bx = divmod(b, blocks_x)
        for iy in range(step_y):
            r = by * step_y + iy
            i = r - y
            if r >= span[0]:
                break
            if wrap:
                i %= ny
            elif i < 0 or i >= ny:
                continue
            for ix in range(step_x):
                s = bx * step_x + ix
                j = s - x
                if s >= span[1]:
                    break
                if wrap:
                    j %= nx
                elif j < 0 or j >= nx:
                    continue
                acc[i, j] += out[b, iy, ix]


@njit(cache=True, nogil=True)
def _finish(acc, norm):  # pragma: no cover - compiled
    """acc = max(norm - 2 acc, 0): the SSD from the cross terms (round-off can dip below zero
    at a perfect match)."""
    for i in range(acc.shape[0]):
        for j in range(acc.shape[1]):
            v = norm - 2.0 * acc[i, j]
            acc[i, j] = v if v > 0.0 else 0.0


@dataclass(frozen=True)
class _Axis:
    """Overlap-save along one axis: ``blocks`` transforms of length ``n``, each giving ``step``
    positions; ``circular`` when one transform of the whole periodic sample gives them all."""

    n: int
    step: int
    blocks: int
    circular: bool


def _axis_options(length: int, h: int, positions: int, wrap: bool) -> list[_Axis]:
    """Transform lengths worth trying for a template of ``h`` along a sample axis of ``length``,
    for ``positions`` outputs."""
    options = []
    if wrap:
        options.append(_Axis(length, length, 1, True))
    whole = _fast_len(positions + h - 1)
    n = _fast_len(max(2 * h, 8))
    while n < whole:
        step = n - h + 1
        options.append(_Axis(n, step, -(-positions // step), False))
        n = _fast_len(int(n * 1.25) + 1)
    if not wrap or whole < length:
        options.append(_Axis(whole, positions, 1, False))
    return options


def _cost(h: int, channels: int, ay: _Axis, ax: _Axis) -> float:
    """Estimated time of one correlation with these transform sizes (arbitrary units, the
    weights fitted to timings of this implementation)."""
    kx = ax.n // 2 + 1
    lg = math.log2
    forward = channels * (2.8 * h * ax.n * lg(ax.n) + 3.7 * kx * ay.n * lg(ay.n))
    blocks = ay.blocks * ax.blocks
    mac = 6.1 * blocks * channels * ay.n * kx
    inverse = 2.3 * blocks * ay.n * ax.n * lg(ay.n * ax.n)
    return forward + mac + inverse + 2e5  # + the calls' own overhead


@functools.lru_cache(maxsize=1024)
def _best_axes(
    shape: tuple[int, int, int], h: int, w: int, positions: tuple[int, int], wrap: bool
) -> tuple[_Axis, _Axis, float]:
    """The cheapest transform sizes for (h, w) templates against a sample of ``shape`` (C + 1,
    H, W: its channels and its energy), and their estimated cost."""
    nc, hs, ws = shape[0] - 1, shape[1], shape[2]  # a patch correlates all but the energy
    oy = _axis_options(hs, h, positions[0], wrap)
    ox = _axis_options(ws, w, positions[1], wrap)
    ay, ax = min(((a, b) for a in oy for b in ox), key=lambda ab: _cost(h, nc, ab[0], ab[1]))
    return ay, ax, _cost(h, nc, ay, ax)


class _Plan:
    """The correlation of the sample with templates of one rectangle shape (h, w)."""

    def __init__(self, channels: F32, h: int, w: int, positions: tuple[int, int], wrap: bool):
        nc, hs, ws = channels.shape
        self.ay, self.ax, self.cost = _best_axes(channels.shape, h, w, positions, wrap)
        self.h, self.w = h, w
        self.positions, self.wrap = positions, wrap
        rows = self._indices(self.ay, hs, wrap)  # (blocks, n), -1 beyond the sample
        cols = self._indices(self.ax, ws, wrap)
        padded = np.zeros((nc, hs + 1, ws + 1), dtype=np.float32)  # index -1: zeros
        padded[:, :hs, :ws] = channels
        blocks = padded[:, rows[:, None, :, None], cols[None, :, None, :]]  # (C, by, bx, n, n)
        blocks = np.moveaxis(blocks, 0, 2).reshape(-1, nc, self.ay.n, self.ax.n)
        spectra = fft.rfft2(blocks)
        self.spectra: C64 = np.ascontiguousarray(spectra.reshape(len(spectra), nc, -1))
        self._local = threading.local()  # work buffers, reused by every call of a thread

    def _buffers(self) -> tuple[F32, C64, C64]:
        b = getattr(self._local, "buffers", None)
        if b is None:
            nc, kx = self.spectra.shape[1], self.ax.n // 2 + 1
            b = self._local.buffers = (
                np.zeros((nc, self.h, self.ax.n), dtype=np.float32),
                np.zeros((nc, self.ay.n, kx), dtype=np.complex64),
                np.empty((len(self.spectra), self.ay.n * kx), dtype=np.complex64),
            )
        return b

    @staticmethod
    def _indices(a: _Axis, length: int, wrap: bool) -> NDArray[np.intp]:
        idx = np.arange(a.blocks)[:, None] * a.step + np.arange(a.n)[None, :]
        if wrap:
            return idx % length
        return np.where(idx < length, idx, -1)

    def correlate(
        self, template: F32, mask: NDArray[np.bool_], piece: Piece, acc: F64, energy: bool
    ) -> float:
        """Add the correlation of the ``piece`` (y, x, h, w) of ``template`` (patch, patch, C)
        under ``mask`` to ``acc`` (the patch's positions): acc[p] += sum_c sum_m (M T_c)(m)
        S_c(p + (y, x) + m), m over the piece; or, with ``energy``, acc[p] += -1/2 sum_m M(m)
        E(p + (y, x) + m). The piece fits in the plan's rectangle, which leaves every position
        of the patch. Returns the piece's sum M |T|^2 (0 for the energy)."""
        y, x, h, w = piece
        ay, ax = self.ay, self.ax
        rows, f, prod = self._buffers()  # rows: the piece's, zero-padded to the transform
        nc = len(rows) - 1
        c = slice(nc, nc + 1) if energy else slice(0, nc)  # the channels this one correlates
        norm = _load(template, mask, y, x, h, w, self.w, rows, energy)
        f[c, : self.h] = fft.rfft(rows[c], axis=-1)  # only the plan's rows
        f[c, self.h :] = 0
        fc = fft.fft(f[c], axis=-2).astype(np.complex64, copy=False)  # as is; stubs: complex128
        _mac(self.spectra, fc.reshape(len(fc), -1), c.start, prod)
        out = fft.irfft2(prod.reshape(-1, ay.n, ax.n // 2 + 1), s=(ay.n, ax.n))
        _add_blocks(out, ay.step, ax.step, ax.blocks, self.positions, y, x, self.wrap, acc)
        return float(norm)


@njit(cache=True)
def _row_bands(mask):  # pragma: no cover - compiled
    """Per row, the narrowest left band [0, l) and right band [w - r, w) holding its texels:
    the row cut at its widest gap (or at either end)."""
    h, w = mask.shape
    left = np.zeros(h, dtype=np.intp)
    right = np.zeros(h, dtype=np.intp)
    for i in range(h):
        prev, gap, cut = -1, -1, -1  # the widest gap so far: (cut, cut + gap) exclusive
        for j in range(w + 1):
            if j == w or mask[i, j]:
                if j - prev > gap:
                    gap, cut = j - prev, prev
                prev = j
        if gap == w + 1:  # an empty row
            continue
        left[i] = cut + 1
        right[i] = w - (cut + gap)
    return left, right


def _bbox(mask: NDArray[np.bool_], r0: int, r1: int, c0: int, c1: int) -> tuple[int, ...] | None:
    """The bounding box (row, col, h, w) of the texels of ``mask[r0:r1, c0:c1]``, or None."""
    sub = mask[r0:r1, c0:c1]
    rows, cols = np.flatnonzero(sub.any(axis=1)), np.flatnonzero(sub.any(axis=0))
    if len(rows) == 0:
        return None
    return (r0 + rows[0], c0 + cols[0], rows[-1] - rows[0] + 1, cols[-1] - cols[0] + 1)


def _pieces(mask: NDArray[np.bool_]) -> list[tuple[int, int, int, int]]:
    """Disjoint rectangles (row, col, h, w) that together hold every texel of ``mask``: the
    strips of the overlap (top and bottom rows that are wide, then left and right bands)."""
    whole = _bbox(mask, 0, mask.shape[0], 0, mask.shape[1])
    if whole is None:
        return []
    y0, x0, h, w = whole
    m = mask[y0 : y0 + h, x0 : x0 + w]
    left, right = _row_bands(m)
    wide = left + right > w // 2
    top = int(np.argmin(wide)) if not wide.all() else h
    bottom = int(np.argmin(wide[::-1])) if top < h else 0
    mid0, mid1 = top, h - bottom
    boxes = [(0, top, 0, w), (mid1, h, 0, w)]
    if mid1 > mid0:
        lw, rw = int(left[mid0:mid1].max()), int(right[mid0:mid1].max())
        if lw + rw >= w:
            boxes.append((mid0, mid1, 0, w))
        else:
            boxes += [(mid0, mid1, 0, lw), (mid0, mid1, w - rw, w)]
    out = []
    for r0, r1, c0, c1 in boxes:
        if r1 > r0 and c1 > c0 and (b := _bbox(m, r0, r1, c0, c1)) is not None:
            out.append((y0 + b[0], x0 + b[1], b[2], b[3]))
    return [(int(a), int(b), int(c), int(d)) for a, b, c, d in out]


class PatchSearch:
    """Masked SSD of a template against every position of a sample.

    Thread-safe: several threads may search at once (each with its own work buffers).

    Parameters
    ----------
    sample : ndarray of shape (H, W, C)
        Feature image of the sample (weights already applied as square roots).
    patch : int
        Patch edge in texels.
    wrap : bool
        The sample is periodic: candidates may wrap around its edges (H x W positions).
        Otherwise a patch must lie inside it ((H - patch + 1) x (W - patch + 1) positions).
    """

    def __init__(self, sample: F32, patch: int, wrap: bool = False) -> None:
        # Single precision: faster than double, and the costs stay within about 1e-6 of the
        # sample's energy, far below any difference that decides a choice.
        s = np.asarray(sample, dtype=np.float32)
        if s.ndim != 3:
            raise ValueError(f"expected a (H, W, C) feature image, got shape {s.shape}")
        self.h, self.w, self.c = s.shape
        self.patch, self.wrap = patch, wrap
        if not 1 <= patch <= min(self.h, self.w):
            raise ValueError(f"patch {patch} does not fit in a {self.h} x {self.w} sample")
        self.positions = (self.h, self.w) if wrap else (self.h - patch + 1, self.w - patch + 1)
        channels = np.empty((self.c + 1, self.h, self.w), dtype=np.float32)
        channels[: self.c] = s.transpose(2, 0, 1)
        channels[self.c] = np.sum(s.astype(np.float64) ** 2, axis=-1)
        self._channels = channels
        self._plans: dict[tuple[int, int], _Plan] = {}
        self._shared: list[tuple[int, int]] = []  # plan shapes other pieces may use (share)
        self._pieces: dict[tuple[tuple[int, ...], bytes], list[Located]] = {}
        self._energies: dict[tuple[tuple[int, ...], bytes], F64] = {}
        self._lock = threading.RLock()  # over the caches

    def _plan(self, h: int, w: int) -> _Plan:
        plan = self._plans.get((h, w))
        if plan is not None:
            return plan
        with self._lock:
            plan = self._plans.get((h, w))
            if plan is not None:
                return plan
            if len(self._plans) >= MAX_PLANS:
                self._plans.pop(next(iter(self._plans)))
            plan = self._plans[h, w] = _Plan(self._channels, h, w, self._span(h, w), self.wrap)
        return plan

    def _span(self, h: int, w: int) -> tuple[int, int]:
        """Positions of a rectangle of h x w: every one where it lies in the sample."""
        return (self.h, self.w) if self.wrap else (self.h - h + 1, self.w - w + 1)

    def estimate(self, h: int, w: int) -> float:
        """The cost model's time of correlating an h x w rectangle (without building it)."""
        plan = self._plans.get((h, w))
        if plan is not None:
            return plan.cost
        return _best_axes(self._channels.shape, h, w, self._span(h, w), self.wrap)[2]

    def share(self, masks: list[NDArray[np.bool_]]) -> None:
        """Build the plans of these masks' pieces and let the pieces of later masks use them
        (where :data:`REUSE` allows): one plan for the interior patches serves the clipped
        patches at the output's edges. Only plans shared here are reused, so which plan a mask
        gets never depends on what other threads built first."""
        for mask in masks:
            for *_, shape in self.pieces(mask):
                self._plan(*shape)
                if shape not in self._shared:
                    self._shared.append(shape)

    def _shape(self, piece: Piece) -> tuple[int, int]:
        """The rectangle ``piece`` is correlated as: the cheapest shared plan that holds it and
        leaves every position, when it costs at most :data:`REUSE` times a plan of its own."""
        y, x, h, w = piece
        own = self.estimate(h, w)
        fits = [
            (self.estimate(*s), s)
            for s in self._shared
            if h <= s[0] <= self.patch - y and w <= s[1] <= self.patch - x
        ]
        if fits and min(fits)[0] <= REUSE * own:
            return min(fits)[1]
        return (h, w)

    def pieces(self, mask: NDArray[np.bool_]) -> list[Located]:
        """The rectangles (row, col, h, w) the mask is correlated in, each with the shape of the
        plan it is correlated with (cached per mask)."""
        key = (mask.shape, mask.tobytes())
        found = self._pieces.get(key)
        if found is None:
            rects = _pieces(np.asarray(mask, dtype=bool))
            whole = _bbox(mask, 0, mask.shape[0], 0, mask.shape[1])
            if whole is not None and len(rects) > 1:
                split = sum(self.estimate(p[2], p[3]) for p in rects)
                if self.estimate(int(whole[2]), int(whole[3])) <= split:
                    rects = [(int(whole[0]), int(whole[1]), int(whole[2]), int(whole[3]))]
            found = [(*r, self._shape(r)) for r in rects]
            self._pieces[key] = found
        return found

    def costs(self, template: F32, mask: NDArray[np.bool_]) -> F64:
        """SSD over the mask at every candidate position: shape ``positions``.

        Parameters
        ----------
        template : ndarray of shape (patch, patch, C)
        mask : ndarray of bool, shape (patch, patch)
        """
        mask = np.asarray(mask, dtype=bool)
        t = np.asarray(template, dtype=np.float32)
        acc = self._energy(mask).copy()  # the same for every patch with this overlap
        norm = 0.0
        for y, x, h, w, shape in self.pieces(mask):
            norm += self._plan(*shape).correlate(t, mask, (y, x, h, w), acc, False)
        _finish(acc, norm)
        return acc

    def _energy(self, mask: NDArray[np.bool_]) -> F64:
        """-1/2 sum_m M(m) E(x + m) at every position (cached per mask)."""
        key = (mask.shape, mask.tobytes())
        found = self._energies.get(key)
        if found is None:
            found = np.zeros(self.positions)
            none = np.zeros((1, 1, self.c), dtype=np.float32)  # the template is not read
            for y, x, h, w, shape in self.pieces(mask):
                self._plan(*shape).correlate(none, mask, (y, x, h, w), found, True)
            with self._lock:
                if len(self._energies) >= MAX_MASKS:
                    self._energies.pop(next(iter(self._energies)))
                self._energies[key] = found
        return found
