"""Associated Legendre polynomials in the form the SH and HSH evaluations share.

For a unit direction (x, y, z), ``sin(theta)^m cos(m phi) = Re((x + i y)^m)`` and
``sin(theta)^m sin(m phi) = Im((x + i y)^m)``, so the associated Legendre function without the
Condon-Shortley phase factors as ``P_l^m(t) = (1 - t^2)^(m/2) Q_l^m(t)`` with the polynomial

    Q_m^m(t)     = (2m - 1)!!
    Q_(m+1)^m(t) = (2m + 1) t Q_m^m(t)
    Q_l^m(t)     = ((2l - 1) t Q_(l-1)^m(t) - (l + m - 1) Q_(l-2)^m(t)) / (l - m)

Every function here is a short loop of multiply-adds, the form the GLSL shaders mirror.
"""

from __future__ import annotations

from math import factorial, pi, sqrt

import numpy as np
from numpy.typing import NDArray

F64 = NDArray[np.float64]


def legendre_q(t: F64, order: int) -> dict[tuple[int, int], F64]:
    """``Q_l^m(t)`` for ``0 <= m <= l < order``, keyed by ``(l, m)``; each of the shape of ``t``."""
    q: dict[tuple[int, int], F64] = {}
    for m in range(order):
        qmm = np.full_like(t, float(np.prod(np.arange(1, 2 * m, 2))) if m else 1.0)
        q[m, m] = qmm
        if m + 1 < order:
            q[m + 1, m] = (2 * m + 1) * t * qmm
        for l in range(m + 2, order):
            q[l, m] = ((2 * l - 1) * t * q[l - 1, m] - (l + m - 1) * q[l - 2, m]) / (l - m)
    return q


def azimuth_powers(x: F64, y: F64, order: int) -> tuple[list[F64], list[F64]]:
    """``C_m = Re((x + i y)^m)`` and ``S_m = Im((x + i y)^m)`` for ``0 <= m < order``."""
    c, s = [np.ones_like(x)], [np.zeros_like(x)]
    for m in range(1, order):
        c.append(x * c[m - 1] - y * s[m - 1])
        s.append(x * s[m - 1] + y * c[m - 1])
    return c, s


def norm(l: int, m: int, area: float) -> float:
    """``sqrt((2l + 1) / area * (l - |m|)! / (l + |m|)!)``; ``area`` is 4 pi (SH) or 2 pi (HSH)."""
    m = abs(m)
    return sqrt((2 * l + 1) / area * factorial(l - m) / factorial(l + m))


def stack_harmonics(
    q: dict[tuple[int, int], F64], c: list[F64], s: list[F64], order: int, area: float
) -> F64:
    """Stack ``K Q_l^m C_m`` terms into an (..., order**2) array in the index k = l (l + 1) + m."""
    shape = c[0].shape
    out = np.empty((*shape, order * order))
    for l in range(order):
        for m in range(-l, l + 1):
            k = l * (l + 1) + m
            if m == 0:
                out[..., k] = norm(l, 0, area) * q[l, 0]
            elif m > 0:
                out[..., k] = sqrt(2.0) * norm(l, m, area) * q[l, m] * c[m]
            else:
                out[..., k] = sqrt(2.0) * norm(l, m, area) * q[l, -m] * s[-m]
    return out


FOUR_PI = 4.0 * pi
TWO_PI = 2.0 * pi
