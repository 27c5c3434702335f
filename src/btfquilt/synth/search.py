"""Exhaustive patch search: the masked sum of squared differences at every candidate position.

For a template T (the already placed output under the new patch's footprint), a mask M (1 on
the overlap, 0 elsewhere) and the sample S, the cost of placing the patch with its corner at x is

    SSD(x) = sum_m M(m) |S(x + m) - T(m)|^2
           = sum_m M(m) |S(x + m)|^2  -  2 sum_m M(m) T(m) . S(x + m)  +  sum_m M(m) |T(m)|^2,

cross-correlations over the sample and a constant, computed for all x at once with FFTs [2].
The first term is one more channel of the same correlation (the sample's squared norm E, against
the template -M/2), so a patch costs one correlation of C + 1 channels, summed over the channels
in the frequency domain, and one inverse transform.

What makes it fast is that the overlap is thin. The mask is split into a few rectangles (the top
strip and the left strip of an L-shaped overlap; also the bottom and right strips of a ring);
each is correlated on its own with FFTs sized to it (overlap-save: the positions are cut into
blocks of N - h + 1, the sample's transforms of all blocks computed once per rectangle shape),
and only the template's few non-zero rows are transformed along the first axis. A 64x11 strip
against a 256x256 sample takes 64x256 transforms instead of 256x256, and the transforms of the
sample are never redone. Sizes are chosen per rectangle by a cost model over fast FFT lengths
(:func:`scipy.fft.next_fast_len`). Every position is still evaluated exactly: the result equals
brute force (within single-precision round-off).

References
----------
.. [1] Efros, Freeman, "Image quilting for texture synthesis and transfer", SIGGRAPH 2001.
.. [2] Kwatra et al., "Graphcut textures", SIGGRAPH 2003 (the FFT form of the SSD search).
"""

from __future__ import annotations

import math
import threading
from dataclasses import dataclass

import numpy as np
from numba import njit
from numpy.typing import NDArray
from scipy import fft

__all__ = ["PatchSearch"]

F32 = NDArray[np.float32]
F64 = NDArray[np.float64]
C64 = NDArray[np.complex64]

#: Rectangle shapes whose sample transforms are kept (each a few MiB for a 256x256 sample).
MAX_PLANS = 32
#: FFT threads: the transforms of one patch are small; two threads measured no faster on the
#: two-core build machine, and one never waits for a busy core.
WORKERS = 1


@njit(cache=True, fastmath=True, nogil=True)
def _mac(s: C64, t: C64, out: C64) -> None:  # pragma: no cover - compiled
    """out[b, k] = sum_c s[b, c, k] * conj(t[c, k]): the channel sum of the correlation."""
    nb, nc, nk = s.shape
    for b in range(nb):
        o = out[b]
        for k in range(nk):
            o[k] = 0
        for c in range(nc):
            sc = s[b, c]
            tc = t[c]
            for k in range(nk):
                o[k] += sc[k] * tc[k].conjugate()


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
    whole = fft.next_fast_len(positions + h - 1, real=True)
    n = fft.next_fast_len(max(2 * h, 8), real=True)
    while n < whole:
        step = n - h + 1
        options.append(_Axis(n, step, -(-positions // step), False))
        n = fft.next_fast_len(int(n * 1.25) + 1, real=True)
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


def _best_axes(
    shape: tuple[int, int, int], h: int, w: int, positions: tuple[int, int], wrap: bool
) -> tuple[_Axis, _Axis, float]:
    """The cheapest transform sizes for (h, w) templates against a sample of ``shape`` (C, H, W),
    and their estimated cost."""
    nc, hs, ws = shape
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
        self.positions = positions
        rows = self._indices(self.ay, hs, wrap)  # (blocks, n), -1 beyond the sample
        cols = self._indices(self.ax, ws, wrap)
        padded = np.zeros((nc, hs + 1, ws + 1), dtype=np.float32)  # index -1: zeros
        padded[:, :hs, :ws] = channels
        blocks = padded[:, rows[:, None, :, None], cols[None, :, None, :]]  # (C, by, bx, n, n)
        blocks = np.moveaxis(blocks, 0, 2).reshape(-1, nc, self.ay.n, self.ax.n)
        spectra = fft.rfft2(blocks, workers=WORKERS)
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

    def correlate(self, template: F32) -> F32:
        """sum_c sum_m template[c, m] S_c(x + m) at positions ``positions``; template (C, h, w)."""
        ay, ax = self.ay, self.ax
        rows, f, prod = self._buffers()  # rows: the template's, zero-padded to the transform
        rows[:, :, : self.w] = template
        f[:, : self.h] = fft.rfft(rows, axis=-1, workers=WORKERS)  # only the h template rows
        f[:, self.h :] = 0
        f = fft.fft(f, axis=-2, workers=WORKERS, overwrite_x=True)
        _mac(self.spectra, f.reshape(len(f), -1), prod)
        out = fft.irfft2(prod.reshape(-1, ay.n, ax.n // 2 + 1), s=(ay.n, ax.n), workers=WORKERS)
        out = out[:, : ay.step, : ax.step].reshape(ay.blocks, ax.blocks, ay.step, ax.step)
        out = out.transpose(0, 2, 1, 3).reshape(ay.blocks * ay.step, ax.blocks * ax.step)
        return out[: self.positions[0], : self.positions[1]]


def _row_bands(mask: NDArray[np.bool_]) -> tuple[NDArray[np.intp], NDArray[np.intp]]:
    """Per row, the narrowest left band [0, l) and right band [w - r, w) holding its texels."""
    h, w = mask.shape
    left = np.zeros(h, dtype=np.intp)
    right = np.zeros(h, dtype=np.intp)
    for i in range(h):
        on = np.flatnonzero(mask[i])
        if len(on) == 0:
            continue
        # Cut the row at its widest gap (or at either end).
        edges = np.concatenate([[-1], on, [w]])
        gaps = np.diff(edges)
        k = int(np.argmax(gaps))
        left[i] = edges[k] + 1
        right[i] = w - edges[k + 1]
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
        # Single precision: twice the speed of double, and the costs stay within about 1e-6 of
        # the sample's energy, far below any difference that decides a choice.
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
        self._pieces: dict[bytes, list[tuple[int, int, int, int]]] = {}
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

    def _estimate(self, h: int, w: int) -> float:
        """The cost model's time of correlating an h x w rectangle (without building it)."""
        plan = self._plans.get((h, w))
        if plan is not None:
            return plan.cost
        return _best_axes(self._channels.shape, h, w, self._span(h, w), self.wrap)[2]

    def pieces(self, mask: NDArray[np.bool_]) -> list[tuple[int, int, int, int]]:
        """The rectangles (row, col, h, w) the mask is correlated in (cached per mask)."""
        key = np.packbits(mask).tobytes() + np.array(mask.shape, np.int32).tobytes()
        found = self._pieces.get(key)
        if found is None:
            found = _pieces(np.asarray(mask, dtype=bool))
            whole = _bbox(mask, 0, mask.shape[0], 0, mask.shape[1])
            if whole is not None and len(found) > 1:
                split = sum(self._estimate(p[2], p[3]) for p in found)  # none built to compare
                if self._estimate(int(whole[2]), int(whole[3])) <= split:
                    y, x, h, w = (int(v) for v in whole)
                    found = [(y, x, h, w)]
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
        ny, nx = self.positions
        cross: F64 | None = None
        norm = 0.0
        for y, x, h, w in self.pieces(mask):
            m = mask[y : y + h, x : x + w]
            piece = np.empty((self.c + 1, h, w), dtype=np.float32)
            np.multiply(t[y : y + h, x : x + w].transpose(2, 0, 1), m, out=piece[: self.c])
            piece[self.c] = -0.5 * m  # against E: -2 x (-1/2) sum_m M(m) E(x + m)
            norm += float(np.square(piece[: self.c]).sum(dtype=np.float64))
            corr = self._plan(h, w).correlate(piece)
            if self.wrap:  # position x of the patch is position x + (y, x) of the rectangle
                corr = np.roll(corr, (-y, -x), axis=(0, 1))
            else:
                corr = corr[y : y + ny, x : x + nx]
            cross = corr.astype(np.float64) if cross is None else cross + corr
        if cross is None:
            return np.zeros((ny, nx))
        ssd = norm - 2.0 * cross
        return np.maximum(ssd, 0.0, out=ssd)  # round-off can dip below zero at a perfect match
