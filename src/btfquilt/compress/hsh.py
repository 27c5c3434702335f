"""Hemispherical harmonics (HSH): an orthonormal basis of the upper hemisphere.

Gautron et al. [1]_ map the hemisphere's ``cos(theta)`` in [0, 1] onto the Legendre interval
[-1, 1] (``t = 2 cos(theta) - 1``); functions of the same ``(l, m)`` indexing as the SH of
:mod:`.sh` (``k = l (l + 1) + m``, order n: n**2 functions, no Condon-Shortley phase), now
orthonormal over the upper hemisphere (``integral over z >= 0 of H_k H_k' = delta_kk'``), so a
hemispherical function needs no coefficients for the lower half.

Definition, for a unit direction (x, y, z) with z clamped to [0, 1]::

    H_l^m = sqrt(2) K_l^m Q_l^m(2z - 1) T^m C_m       m > 0, C_m = Re((x + i y)^m) / sin^m
    H_l^0 =         K_l^0 Q_l^0(2z - 1)
    H_l^m = sqrt(2) K_l^|m| Q_l^|m|(2z - 1) T^|m| S_|m|  m < 0, S_m = Im((x + i y)^m) / sin^m
    K_l^m = sqrt((2l + 1) / (2 pi) (l - m)! / (l + m)!)

where ``sin(theta')^m = (1 - (2z - 1)^2)^(m/2) = (2 sqrt(z (1 - z)))^m`` is written as
``T^m sin(theta)^m`` with ``T = 2 sqrt(z / (1 + z))``, so that ``T^m Re((x + i y)^m)`` is
``sin(theta')^m cos(m phi)`` without any trigonometric call.

References
----------
.. [1] Gautron, Krivanek, Pattanaik, Bouatouch, "A novel hemispherical basis for accurate and
   efficient rendering", EGSR 2004.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ._legendre import TWO_PI, azimuth_powers, legendre_q, stack_harmonics
from .sh import _unit, check_order

__all__ = ["hsh_eval"]

F64 = NDArray[np.float64]


def hsh_eval(dirs: ArrayLike, order: int) -> F64:
    """HSH values at upper-hemisphere directions.

    Parameters
    ----------
    dirs : array_like of shape (..., 3)
        Directions (normalized here); z below 0 is clamped to the horizon.
    order : int
        1 to :data:`.sh.MAX_ORDER`.

    Returns
    -------
    ndarray of shape (..., order**2), float64
    """
    order = check_order(order)
    d = _unit(dirs)
    x, y = d[..., 0], d[..., 1]
    z = np.clip(d[..., 2], 0.0, 1.0)
    t = 2.0 * np.sqrt(z / (1.0 + z))
    c, s = azimuth_powers(t * x, t * y, order)
    return stack_harmonics(legendre_q(2.0 * z - 1.0, order), c, s, order, TWO_PI)
