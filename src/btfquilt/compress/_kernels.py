"""Numba kernels for the per-sample work over whole BTF views: the transfer function, the
conversion of half floats read from a store (with the transfer, in one table lookup) and the
error sums of the metrics (fused, so no temporaries of the view's size are made).

``math.pow`` per sample is too slow for the 1.3e9 samples of a 256x256 UBO2003 BTF, so both
transfer curves are tabulated over float32 bit patterns: the top 20 bits of a positive float32
(sign, exponent, 11 mantissa bits) index a node, and the low 12 bits interpolate linearly to the
next node, which within one binade is linear in the value. The relative error of the
tabulated curve is below 1e-7 (the curvature over a step of 2^-11); values past the table's end
(2^16) and negative ones take the exact formula.
"""

from __future__ import annotations

import functools
import math

import numba
import numpy as np
from numpy.typing import NDArray

from ..color import srgb_inverse_transfer, srgb_transfer

SHIFT = 12
TOP = 0x47800000  # float32 bits of 65536.0


def _table(fn: str) -> NDArray[np.float32]:
    bits = np.arange((TOP >> SHIFT) + 2, dtype=np.uint32) << SHIFT
    x = bits.view(np.float32).astype(np.float64)
    y = srgb_transfer(x) if fn == "encode" else srgb_inverse_transfer(x)
    return y.astype(np.float32)


ENCODE = _table("encode")
DECODE = _table("decode")


# Scalar copies of :func:`btfquilt.color.srgb_transfer` and its inverse for the compiled loops
# (numba cannot call numpy code on scalars); tests/test_color.py holds them to it.
@numba.njit(cache=True, fastmath=True, inline="always")
def _encode_exact(x: float) -> float:
    if x <= 0.0031308:
        return 12.92 * x
    return 1.055 * math.pow(x, 1.0 / 2.4) - 0.055


@numba.njit(cache=True, fastmath=True, inline="always")
def _decode_exact(s: float) -> float:
    if s <= 0.04045:
        return s / 12.92
    return math.pow((s + 0.055) / 1.055, 2.4)


@numba.njit(cache=True, inline="always")
def _lookup(table: np.ndarray, x: np.float32, bits: np.uint32) -> float:
    i = bits >> SHIFT
    f = np.float32(bits & 0xFFF) * np.float32(1.0 / 4096.0)
    a = table[i]
    return a + f * (table[i + 1] - a)


@numba.njit(cache=True, nogil=True, inline="always")
def _transfer_one(x: np.float32, bits: np.uint32, table: np.ndarray, encode: bool) -> float:
    """One value through the curve: the table where it holds, else the exact formula."""
    if x > 0.0 and bits < TOP:
        return _lookup(table, x, bits)
    return _encode_exact(float(x)) if encode else _decode_exact(float(x))


@numba.njit(cache=True, parallel=True, nogil=True)
def transfer(a: np.ndarray, table: np.ndarray, encode: bool) -> None:  # pragma: no cover
    """Apply the sRGB curve (``encode``) or its inverse in place on a C-contiguous float32 array."""
    f = a.reshape(-1)
    b = f.view(np.uint32)
    for i in numba.prange(f.size):
        f[i] = _transfer_one(f[i], b[i], table, encode)


@numba.njit(cache=True, nogil=True)
def transfer_serial(a: np.ndarray, table: np.ndarray, encode: bool) -> None:  # pragma: no cover
    """:func:`transfer` on the calling thread only, for callers that run many at once (Dask's
    threads): nested thread teams only contend and spin."""
    f = a.reshape(-1)
    b = f.view(np.uint32)
    for i in range(f.size):
        f[i] = _transfer_one(f[i], b[i], table, encode)


@numba.njit(cache=True, parallel=True, nogil=True)
def error_sums(ref: np.ndarray, rec: np.ndarray, table: np.ndarray, out: np.ndarray) -> None:
    """Per row i of ``ref``, ``rec`` (n, m) float32, add to ``out[i]`` (n, 2) float64: the sum of
    squared error of the sRGB-encoded values clipped to [0, 1], and the linear one."""
    one = np.uint32(0x3F800000)
    for i in numba.prange(ref.shape[0]):  # pragma: no cover - compiled
        se = 0.0
        le = 0.0
        rb = ref[i].view(np.uint32)
        cb = rec[i].view(np.uint32)
        for j in range(ref.shape[1]):
            r = ref[i, j]
            c = rec[i, j]
            d = np.float64(r) - np.float64(c)
            le += d * d
            er = 0.0 if not r > 0.0 else (1.0 if rb[j] >= one else _lookup(table, r, rb[j]))
            ec = 0.0 if not c > 0.0 else (1.0 if cb[j] >= one else _lookup(table, c, cb[j]))
            e = er - ec
            se += e * e
        out[i, 0] += se
        out[i, 1] += le


@functools.lru_cache(maxsize=2)
def half_table(encode: bool) -> NDArray[np.float32]:
    """The float32 value of every float16 bit pattern, sRGB-encoded by :func:`transfer` when
    ``encode``: a lookup in it gives exactly what converting, then encoding, gives. (Serial:
    readers' threads may build it at once.)"""
    x = np.arange(1 << 16, dtype=np.uint16).view(np.float16).astype(np.float32)
    if encode:
        transfer_serial(x, ENCODE, True)
    return x


@numba.njit(cache=True, nogil=True)
def from_half(src: np.ndarray, table: np.ndarray, out: np.ndarray) -> bool:  # pragma: no cover
    """``out = table[src]`` for float16 bit patterns ``src`` (n, m, 3), any strides, into
    float32 ``out`` of the same shape, on the calling thread; False if a value is not finite.

    One pass instead of three (convert, check, encode) over a view read from a half-float store.
    """
    finite = True
    for i in range(src.shape[0]):
        for j in range(src.shape[1]):
            for c in range(3):
                b = src[i, j, c]
                finite &= (b & 0x7C00) != 0x7C00  # exponent all ones: inf or NaN
                out[i, j, c] = table[b]
    return finite


@numba.njit(cache=True, nogil=True)
def half_to_float(bits: np.ndarray, table: np.ndarray, out: np.ndarray) -> None:  # pragma: no cover
    """``out = table[bits]`` for float16 bit patterns (n,) into float32 (faster than numpy's
    conversion)."""
    for i in range(bits.shape[0]):
        out[i] = table[bits[i]]


@numba.njit(cache=True, nogil=True)
def bytes_to_float(
    data: np.ndarray, offset: np.ndarray, scale: np.ndarray, out: np.ndarray
) -> None:  # pragma: no cover
    """``out = offset + scale * (data / 255)`` for bytes (n, C), per channel, in one pass (the
    float32 arithmetic of numpy's three)."""
    inv = np.float32(1.0 / 255.0)
    for i in range(data.shape[0]):
        for j in range(data.shape[1]):
            out[i, j] = offset[j] + scale[j] * (np.float32(data[i, j]) * inv)
