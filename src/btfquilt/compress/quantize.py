"""Quantization of the per-texel arrays: half floats, or 8 bits with a per-channel scale and
offset (``value = offset + scale * byte / 255``, decoded by an RGBA8 UNORM texture fetch and one
multiply-add in the shader)."""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ..errors import BtfquiltError
from . import _kernels

__all__ = ["QUANTIZATIONS", "Quantized", "dequantize", "quantize"]

QUANTIZATIONS = ("float16", "uint8")


@dataclass(frozen=True)
class Quantized:
    """Stored values and what decodes them.

    Attributes
    ----------
    data : ndarray of shape (N, C), float16 or uint8
    offset, scale : ndarray of shape (C,), float32
        For uint8: ``value = offset + scale * data / 255``; for float16 zeros and ones.
    """

    data: NDArray[np.generic]
    offset: NDArray[np.float32]
    scale: NDArray[np.float32]


def quantize(x: NDArray[np.floating], kind: str) -> Quantized:
    """Quantize the columns (channels) of ``x`` (N, C)."""
    c = x.shape[1]
    if kind == "float16":
        lo, hi = x.min(initial=0.0), x.max(initial=0.0)  # no temporary of x's size; NaN fails
        if not (-65504.0 <= lo and hi <= 65504.0):
            raise BtfquiltError(
                "coefficients overflow float16 (|value| > 65504); use uint8", field="quantization"
            )
        return Quantized(x.astype(np.float16), np.zeros(c, np.float32), np.ones(c, np.float32))
    if kind == "uint8":
        lo = x.min(axis=0).astype(np.float32)
        hi = x.max(axis=0).astype(np.float32)
        scale = np.where(hi > lo, hi - lo, 1.0).astype(np.float32)
        q = np.rint((x - lo) / scale * 255.0)
        return Quantized(np.clip(q, 0, 255).astype(np.uint8), lo, scale)
    raise BtfquiltError(
        f"unknown quantization {kind!r}; expected one of {QUANTIZATIONS}", field="quantization"
    )


def dequantize(
    data: NDArray[np.generic], offset: NDArray[np.float32], scale: NDArray[np.float32]
) -> NDArray[np.float32]:
    """Inverse of :func:`quantize`: float32 of the shape of ``data``."""
    a = np.ascontiguousarray(data)
    out = np.empty(a.shape, np.float32)
    if a.dtype == np.uint8:
        c = a.shape[-1] if a.ndim else 1
        _kernels.bytes_to_float(
            a.reshape(-1, c), np.asarray(offset, np.float32), np.asarray(scale, np.float32),
            out.reshape(-1, c),
        )  # fmt: skip
    elif a.dtype == np.float16:
        _kernels.half_to_float(a.reshape(-1).view(np.uint16), _half_table(), out.reshape(-1))
    else:
        out[...] = a
    return out


@functools.cache
def _half_table() -> NDArray[np.float32]:
    return _kernels.half_table(False)
