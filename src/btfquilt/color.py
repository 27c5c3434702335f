"""Colour: everything inside is linear RGB (sRGB primaries); sRGB encoding only at the edges."""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = [
    "linear_to_srgb",
    "srgb_inverse_transfer",
    "srgb_to_linear",
    "srgb_transfer",
    "to_uint8",
]


def _floats(x: ArrayLike) -> NDArray[np.floating[Any]]:
    a = np.asarray(x)
    return a if a.dtype.kind == "f" else a.astype(np.float64)


def srgb_transfer(x: ArrayLike) -> NDArray[np.floating[Any]]:
    """The sRGB transfer function (IEC 61966-2-1) on any real values, in their own precision
    (float32 stays float32; others become float64): the linear segment at and below 0.0031308,
    negative values included, the power curve above it, past 1 too.

    The one definition in Python; where a copy must exist (numba kernels, shaders, the browser
    viewer), tests hold it to this one.
    """
    x = _floats(x)
    return np.where(x <= 0.0031308, 12.92 * x, 1.055 * np.power(np.maximum(x, 0), 1 / 2.4) - 0.055)


def srgb_inverse_transfer(x: ArrayLike) -> NDArray[np.floating[Any]]:
    """The inverse of :func:`srgb_transfer`, on any real values as it."""
    x = _floats(x)
    return np.where(x <= 0.04045, x / 12.92, np.power((np.maximum(x, 0) + 0.055) / 1.055, 2.4))


def linear_to_srgb(x: ArrayLike) -> NDArray[np.float32]:
    """The sRGB encoding of linear values clipped to [0, 1], in float32."""
    x = np.clip(np.asarray(x, dtype=np.float32), 0.0, 1.0)
    return srgb_transfer(x).astype(np.float32)


def srgb_to_linear(x: ArrayLike) -> NDArray[np.float32]:
    """Inverse of :func:`linear_to_srgb` for encoded values in [0, 1] (clipped to it)."""
    x = np.clip(np.asarray(x, dtype=np.float32), 0.0, 1.0)
    return srgb_inverse_transfer(x).astype(np.float32)


def to_uint8(linear: ArrayLike, exposure: float = 1.0) -> NDArray[np.uint8]:
    """8-bit sRGB pixels of linear values times ``exposure``.

    >>> to_uint8([0.0, 0.18, 1.0, 2.0])  # 18 % grey encodes to 118; above 1 clips
    array([  0, 118, 255, 255], dtype=uint8)
    """
    s = linear_to_srgb(np.asarray(linear, dtype=np.float32) * exposure)
    return np.round(s * 255.0).astype(np.uint8)
