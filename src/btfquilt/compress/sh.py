"""Real orthonormal spherical harmonics of any order, in the convention shared with the shaders.

Convention
----------
- Index ``k = l (l + 1) + m`` for degree ``0 <= l < order`` and ``-l <= m <= l``; "order n" means
  the ``n**2`` functions of degree below n (order 4: 16 coefficients, as the paper).
- **No Condon-Shortley phase**: ``Y_1^{-1} = +c y``, ``Y_1^0 = +c z``, ``Y_1^1 = +c x`` with
  ``c = sqrt(3 / (4 pi))`` (the graphics convention of Ramamoorthi and Hanrahan [1]_).
- Orthonormal over the whole sphere: ``integral Y_k Y_k' d omega = delta_kk'``.
- Directions are (x, y, z) in the tangent frame of ``directions`` (z the normal; phi from +x
  towards +y); inputs are normalized first.

Definition (explicit; the GLSL mirror evaluates the same terms in the same order)::

    Y_l^m = sqrt(2) K_l^m Q_l^m(z) Re((x + i y)^m)      m > 0
    Y_l^0 =         K_l^0 Q_l^0(z)
    Y_l^m = sqrt(2) K_l^|m| Q_l^|m|(z) Im((x + i y)^|m|)  m < 0
    K_l^m = sqrt((2l + 1) / (4 pi) (l - m)! / (l + m)!)

with the Legendre polynomial part ``Q_l^m`` of :mod:`._legendre` (``P_l^m(z) = sin^m Q_l^m(z)``).

References
----------
.. [1] Ramamoorthi, Hanrahan, "An efficient representation for irradiance environment maps",
   SIGGRAPH 2001 (real SH with the constants used in graphics).
.. [2] Sloan, "Stupid spherical harmonics (SH) tricks", GDC 2008 (recurrences for evaluation).

Examples
--------
>>> import numpy as np
>>> from btfquilt.compress.sh import sh_eval
>>> np.round(sh_eval(np.array([[0.0, 0.0, 1.0]]), 2), 6)
array([[0.282095, 0.      , 0.488603, 0.      ]])
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..errors import BtfquiltError
from ._legendre import FOUR_PI, azimuth_powers, legendre_q, stack_harmonics

__all__ = ["MAX_ORDER", "sh_count", "sh_degree_of", "sh_eval", "sh_index"]

MAX_ORDER = 16
F64 = NDArray[np.float64]


def sh_index(l: int, m: int) -> int:
    """The flat index ``l (l + 1) + m``."""
    if l < 0 or abs(m) > l:
        raise BtfquiltError(f"expected 0 <= l and |m| <= l, got l={l}, m={m}", field="l, m")
    return l * (l + 1) + m


def sh_count(order: int) -> int:
    """Number of functions of order ``order``: ``order ** 2``."""
    return order * order


def sh_degree_of(order: int) -> NDArray[np.intp]:
    """The degree l of each of the ``order ** 2`` indices, shape (order**2,)."""
    return np.repeat(np.arange(order), 2 * np.arange(order) + 1)


def check_order(order: int, field: str = "order") -> int:
    """Validate an order (1 to :data:`MAX_ORDER`); the error names ``field``."""
    if isinstance(order, bool) or not isinstance(order, int | np.integer):
        raise BtfquiltError(f"expected an integer order, got {order!r}", field=field)
    if not 1 <= int(order) <= MAX_ORDER:
        raise BtfquiltError(f"expected an order from 1 to {MAX_ORDER}, got {order}", field=field)
    return int(order)


def _unit(dirs: ArrayLike) -> F64:
    d = np.asarray(dirs, dtype=np.float64)
    if d.shape[-1:] != (3,):
        raise BtfquiltError(f"expected directions of shape (..., 3), got {d.shape}", field="dirs")
    n = np.linalg.norm(d, axis=-1, keepdims=True)
    if not np.all(np.isfinite(d)) or np.any(n == 0):
        raise BtfquiltError("directions must be finite and non-zero", field="dirs")
    return d / n


def sh_eval(dirs: ArrayLike, order: int) -> F64:
    """Real SH values at directions.

    Parameters
    ----------
    dirs : array_like of shape (..., 3)
        Directions (normalized here).
    order : int
        1 to :data:`MAX_ORDER`.

    Returns
    -------
    ndarray of shape (..., order**2), float64
        ``out[..., l (l + 1) + m] = Y_l^m(dirs)``.
    """
    order = check_order(order)
    d = _unit(dirs)
    x, y, z = d[..., 0], d[..., 1], d[..., 2]
    c, s = azimuth_powers(x, y, order)
    return stack_harmonics(legendre_q(z, order), c, s, order, FOUR_PI)
