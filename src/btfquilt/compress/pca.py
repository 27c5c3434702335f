"""Principal component analysis that streams over row blocks, locally or on a Dask cluster.

The data matrix X (N rows, D columns; N texels, possibly far more than fit in memory) is seen only
through a map-reduce over row blocks, so the same code runs over the blocks of an in-memory array
(:class:`LocalBlocks`) or over blocks held by Dask workers (:mod:`.distributed`). Each pass maps a
block to a small array (D values, a D x D scatter, or D x r) and sums the results.

Two methods fit the same model, ``x ~ mean + c @ components`` with the top principal subspace:

- ``exact``: one pass accumulates the D x D scatter matrix, then ``eigh`` (used when D is small);
- ``subspace``: randomized subspace iteration on the scatter matrix (Halko, Martinsson, Tropp
  [1]_, Algorithm 4.4, with a Rayleigh-Ritz step), each pass computing ``S W = sum_b X_b^T (X_b
  W)`` for a D x r block W; it converges to the exact subspace, fast where the spectrum decays.

References
----------
.. [1] Halko, Martinsson, Tropp, "Finding structure with randomness: probabilistic algorithms for
   constructing approximate matrix decompositions", SIAM Review 53(2), 2011.
.. [2] Koudelka, Magda, Belhumeur, Kriegman, "Acquisition, compression, and synthesis of
   bidirectional texture functions", Texture 2003 (PCA of BTF texels).
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np
from numpy.typing import NDArray

from ..errors import BtfquiltError

__all__ = ["PCA", "Blocks", "LocalBlocks", "fit_pca"]

F32 = NDArray[np.float32]
F64 = NDArray[np.float64]
EXACT_MAX_DIM = 1536


class Blocks(Protocol):
    """Row blocks of an (N, D) matrix, seen through map-reduce."""

    n_rows: int
    n_cols: int

    def map_sum(self, fn: Callable[..., Any], *args: Any) -> Any:
        """``sum(fn(block, *args) for block in blocks)``."""
        ...

    def map_gather(self, fn: Callable[..., F32], *args: Any) -> F32:
        """``concatenate([fn(block, *args) for block in blocks])`` in row order."""
        ...


class LocalBlocks:
    """Row blocks of an in-memory (N, D) array, ``rows`` at a time."""

    def __init__(self, x: F32, rows: int = 8192) -> None:
        self.x, self.rows = x, rows
        self.n_rows, self.n_cols = x.shape

    def _blocks(self) -> Iterator[F32]:
        for s in range(0, self.n_rows, self.rows):
            yield self.x[s : s + self.rows]

    def map_sum(self, fn: Callable[..., Any], *args: Any) -> Any:
        total: Any = None
        for b in self._blocks():
            r = fn(b, *args)
            total = r if total is None else total + r
        return total

    def map_gather(self, fn: Callable[..., F32], *args: Any) -> F32:
        return np.concatenate([fn(b, *args) for b in self._blocks()], axis=0)


@dataclass(frozen=True)
class PCA:
    """A fitted model ``x ~ mean + coefficients @ components``.

    Attributes
    ----------
    mean : ndarray of shape (D,)
        Zero for an uncentred fit.
    components : ndarray of shape (M, D)
        Orthonormal rows, by decreasing variance; sign fixed so that each row's largest entry
        is positive (deterministic).
    variances : ndarray of shape (M,)
        Mean squared coefficient of each component.
    total : float
        Mean squared norm of the (centred) rows: ``1 - sum(variances) / total`` is the fraction
        of energy left out.
    """

    mean: F64
    components: F64
    variances: F64
    total: float

    def project(self, x: NDArray[np.floating], rows: int = 1024) -> F32:
        """Coefficients of rows ``x`` (n, D): shape (n, M), float32."""
        m = self.mean.astype(np.float32)
        c = self.components.T.astype(np.float32)
        out = np.empty((len(x), c.shape[1]), np.float32)
        # By row blocks: no centred copy of x, and a block (rows x D) stays small next to it,
        # so the projection adds nothing to the compression's peak memory.
        for s in range(0, len(x), rows):
            out[s : s + rows] = (x[s : s + rows] - m) @ c
        return out


def _sum(x: F32) -> F64:
    return np.concatenate([x.sum(axis=0, dtype=np.float64), [float(len(x))]])


def _sq(x: F32) -> F64:
    return np.array([float(np.einsum("ij,ij->", x, x, dtype=np.float64))])


def _scatter(x: F32) -> F64:
    return (x.T @ x).astype(np.float64)


def _apply(x: F32, w: F32) -> F64:
    return (x.T @ (x @ w)).astype(np.float64)


def _orth(z: F64) -> F64:
    """An orthonormal basis of the columns of a tall ``z``: Cholesky QR twice, a few large
    products (Householder QR's many small steps stall its threads on a busy machine), or
    Householder QR where ``z`` is too ill-conditioned for it."""
    import scipy.linalg  # here: what only reads a bundle (synthesize, render) goes without it

    q = z
    try:
        for _ in range(2):
            r = np.linalg.cholesky(q.T @ q, upper=True)
            q = scipy.linalg.solve_triangular(r, q.T, trans="T").T
    except np.linalg.LinAlgError:
        return np.linalg.qr(z)[0]
    if not np.allclose(q.T @ q, np.eye(q.shape[1]), rtol=0.0, atol=1e-10):
        return np.linalg.qr(z)[0]
    return q


def _fix_signs(v: F64) -> F64:
    """Flip each column of ``v`` so that its entry of largest magnitude is positive."""
    idx = np.argmax(np.abs(v), axis=0)
    s = np.sign(v[idx, np.arange(v.shape[1])])
    return v * np.where(s == 0, 1.0, s)


def fit_pca(
    blocks: Blocks,
    n_components: int,
    *,
    center: bool = True,
    method: str = "auto",
    power_iters: int = 4,
    oversample: int = 16,
    seed: int = 0,
) -> PCA:
    """Fit the top ``n_components`` principal components of the rows of ``blocks``.

    Parameters
    ----------
    blocks : Blocks
        The (N, D) data, N >= 1.
    n_components : int
        1 to min(N, D).
    center : bool
        Subtract the mean row first (PCA) or not (a truncated SVD of X).
    method : {"auto", "exact", "subspace"}
        ``auto``: exact when D <= 1536.
    power_iters, oversample, seed
        Of the subspace iteration: passes, extra columns of the random start, its seed.

    Returns
    -------
    PCA
    """
    n, d = blocks.n_rows, blocks.n_cols
    if not 1 <= n_components <= min(n, d):
        raise BtfquiltError(
            f"expected 1 to {min(n, d)} components (rows {n}, dimensions {d}), got {n_components}",
            field="components",
        )
    if method not in ("auto", "exact", "subspace"):
        raise BtfquiltError(f"unknown PCA method {method!r}", field="method")
    s = blocks.map_sum(_sum)
    count = s[-1]
    mean = s[:-1] / count if center else np.zeros(d)
    total = float(blocks.map_sum(_sq)[0]) / count - float(mean @ mean)
    exact = method == "exact" or (method == "auto" and d <= EXACT_MAX_DIM)
    if exact:
        scatter = blocks.map_sum(_scatter) - count * np.outer(mean, mean)
        vals, vecs = np.linalg.eigh(scatter)
        order = np.argsort(vals)[::-1][:n_components]
        vals, vecs = vals[order], vecs[:, order]
    else:
        r = min(d, n_components + oversample)
        rng = np.random.default_rng(seed)
        w = _orth(rng.standard_normal((d, r)))

        def times_s(w: F64) -> F64:
            z = blocks.map_sum(_apply, w.astype(np.float32))
            return z - count * np.outer(mean, mean @ w)

        for _ in range(power_iters):
            w = _orth(times_s(w))
        z = times_s(w)
        t = w.T @ z
        vals, v = np.linalg.eigh((t + t.T) / 2)
        order = np.argsort(vals)[::-1][:n_components]
        vals, vecs = vals[order], w @ v[:, order]
    vecs = _fix_signs(vecs)
    return PCA(mean, vecs.T.copy(), np.maximum(vals, 0.0) / count, max(total, 0.0))
