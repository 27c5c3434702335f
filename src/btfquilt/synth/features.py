"""Matching features of a compressed BTF (SPEC equation 1).

Equation (1) compares two overlaps by

    N d^2 = sum_i v_i sum_j sigma(j) sum_k (C1_k - C2_k)^2

over view samples i, light coefficients j and overlap texels k. Here the coefficients are the
low-order light coefficients of each view sample (bands 0 .. ``bands - 1``, the mean and the
linear tilt of the light function: seams are mostly low-frequency), in each colour channel; the
views are those within ``max_theta_deg`` of the normal, weighted v_i = cos(theta_i)^4 (the top
view heaviest, oblique views squash the texture); sigma(j) = 1 / (1 + l) for a coefficient of
band l. Multiplying each coefficient by sqrt(v_i sigma(j)) turns equation (1) into a plain sum
of squares, which is what the patch search computes.

That vector has views x bands^2 x 3 entries (228 for 19 views and 2 bands): too many channels for
a fast search. Its principal axes (over the sample's texels) rotate it without changing any
distance or norm; keeping the leading ``channels`` of them changes every N d^2 by at most the
energy of the discarded axes (``kept_energy`` is the fraction kept). For a material compressed
by texel PCA this is also where its low-dimensional structure shows: the vector is then a linear
function of the M stored coefficients, so at most M axes carry energy, and M features reproduce
equation (1) exactly.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .._blas import single_threaded
from ..compress import CompressedBTF
from ..compress.quantize import dequantize
from ..directions import uniform_hemisphere
from ..errors import BtfquiltError

__all__ = ["FEATURES", "MatchFeatures", "btf_features", "metric_features"]

#: Kinds of features :func:`~btfquilt.synth.btf_synthesis.synthesize` matches on.
FEATURES = ("metric", "paper")

QUADRATURE = 4096  # equal-area points on the hemisphere for the basis' Gram matrices
PCA_TEXELS = 1024  # texels the principal axes of the metric features are estimated on
PCA_OVERSAMPLE = 8  # extra directions of the randomized range finder
PCA_POWER = 2  # its power iterations
MAX_VECTORS = 2**25  # texel-vector values decoded at once (128 MiB of float32)


@functools.lru_cache(maxsize=16)
def _low_pass(basis: Any, k: int) -> NDArray[np.float64]:
    """(k, K): the coefficients of the low-order part of a light function on the hemisphere, in
    an orthonormal basis of the span of the first k basis functions there.

    SH are orthonormal on the sphere, not on the hemisphere where lights are: there the first
    coefficients of a fit do not measure its low-frequency part (the band-0 and z terms of band 1
    trade off freely). Projecting onto the span of the first k functions on the hemisphere, in
    the orthonormal basis that Cholesky gives (phi_j mixes only functions 0..j, so bands keep
    their order), makes N d^2 the L2 distance of the low-pass parts: equation (1) as the paper
    means it. For hemispherical harmonics this is the identity on the first k coefficients.
    """
    q = uniform_hemisphere(QUADRATURE).vectors
    y = np.asarray(basis(q), dtype=np.float64) * np.sqrt(2 * np.pi / QUADRATURE)  # (Q, K)
    gram_low = y[:, :k].T @ y[:, :k]
    cross = y[:, :k].T @ y  # (k, K)
    out = np.linalg.solve(np.linalg.cholesky(gram_low), cross)
    out.flags.writeable = False  # cached: shared by every caller
    return out


@dataclass(frozen=True)
class MatchFeatures:
    """Features (H, W, channels), weights applied, and how they were made."""

    features: NDArray[np.float32]
    views: list[int]
    view_weights: list[float]
    bands: int
    kept_energy: float

    def describe(self) -> dict[str, Any]:
        return {
            "channels": int(self.features.shape[-1]),
            "views": len(self.views),
            "bands": self.bands,
            "kept_energy": round(self.kept_energy, 6),
        }


@single_threaded
def btf_features(
    model: CompressedBTF, *, bands: int = 2, max_theta_deg: float = 30.0, channels: int = 16
) -> MatchFeatures:
    """The equation (1) features of every texel of a compressed BTF.

    Parameters
    ----------
    model : CompressedBTF
    bands : int
        Light-coefficient bands used (2: bands 0 and 1, four coefficients).
    max_theta_deg : float
        Views used: those at most this far from the normal (at least the nearest one).
    channels : int
        Principal axes kept.
    """
    order = model.basis.order
    if not 1 <= bands <= order:
        raise BtfquiltError(
            f"expected 1 to {order} bands (the material's order), got {bands}", field="bands"
        )
    if channels < 1:
        raise BtfquiltError(f"expected at least 1 channel, got {channels}", field="channels")
    if not 0 <= max_theta_deg <= 90:  # NaN fails too
        raise BtfquiltError(f"expected 0 to 90 degrees, got {max_theta_deg}", field="max_theta_deg")
    theta = np.degrees(model.views.theta)
    views = [int(i) for i in np.flatnonzero(theta <= max_theta_deg + 1e-9)]
    if not views:
        views = [int(np.argmin(theta))]
    v = np.cos(np.radians(theta[views])) ** 4
    v = v / v.sum()
    k = bands * bands
    degree = np.floor(np.sqrt(np.arange(k)))  # band l of coefficient index l(l+1)+m
    sigma = 1.0 / (1.0 + degree)
    low = _low_pass(model.basis, k)  # (k, K)
    h, w = model.size
    parts = []
    for i, weight in zip(views, v, strict=True):
        x = np.matmul(low, model.view_vectors(i))  # (H*W, k, 3)
        parts.append((x * np.sqrt(weight * sigma)[None, :, None]).reshape(h * w, -1))
    f = np.concatenate(parts, axis=1).astype(np.float64)
    # Principal axes of the uncentred second moments, (D, D): cheap for any number of texels,
    # and they keep norms as well as distances (the tolerance of equation 2 needs |C1|).
    evals, evecs = np.linalg.eigh(f.T @ f)
    order_desc = np.argsort(evals)[::-1][:channels]
    total = float(max(evals.sum(), 1e-30))
    kept = float(np.clip(evals[order_desc], 0, None).sum()) / total
    proj = (f @ evecs[:, order_desc]).astype(np.float32).reshape(h, w, -1)
    return MatchFeatures(proj, views, [round(float(x), 6) for x in v], bands, kept)


def _orthonormal(y: NDArray[np.float64]) -> NDArray[np.float64]:
    """An orthonormal basis of the columns of ``y`` (n, r), by Cholesky QR (twice, for
    accuracy): small LAPACK calls only, never a multi-threaded factorization of a big matrix."""
    for _ in range(2):
        g = y.T @ y
        g += np.eye(len(g)) * (1e-12 * max(float(np.trace(g)), 1e-300))
        y = np.linalg.solve(np.linalg.cholesky(g), y.T).T
    return y


def _texel_vectors(model: CompressedBTF, start: int, stop: int) -> NDArray[np.float32]:
    """The texel vectors x_t (n, J*K*3) of texels start .. stop - 1 in raster order."""
    h, w = model.size
    stop = min(stop, h * w)
    if model.components is None:  # stored as they are: dequantize a slice, no gather
        coef = np.asarray(model.coefficients).reshape(h * w, -1)[start:stop]
        return dequantize(coef, model.offset, model.scale)
    return model._vectors(np.arange(start, stop))


@single_threaded
def metric_features(
    model: CompressedBTF, *, channels: int = 16, texels: int = PCA_TEXELS, seed: int = 0
) -> MatchFeatures:
    """Features whose squared distance is the one the seam ratio measures.

    The seam ratio compares texels by the sum, over every view sample v, light sample l and
    colour channel c, of the squared difference of the reconstructed values
    e = sum_j U[v, j] sum_k Y[l, k] x[j, k, c] (U the view factor or the identity, Y the light
    basis at the light samples). With U^T U = S^T S and Y^T Y = R^T R (Cholesky), that is the
    plain squared distance of (S (x) R) x: every view and every light sample weighs the same,
    the full light function counts (not only its low orders), and the view and light samples
    themselves never need reconstructing. Those J*K*3 values are then rotated onto their
    principal axes and the leading ``channels`` kept, as for :func:`btf_features`; the axes come
    from a randomized range finder (seeded: the same features every run) on at most ``texels``
    texels on a regular grid, then every texel is projected. With the sRGB transfer the
    distance is that of the values before decoding.

    Parameters
    ----------
    model : CompressedBTF
    channels : int
        Principal axes kept.
    texels : int
        Texels the axes are estimated on.
    seed : int
        Seeds the range finder.
    """
    if channels < 1:
        raise BtfquiltError(f"expected at least 1 channel, got {channels}", field="channels")
    h, w = model.size
    j, k = model.n_view_weights, model.basis.count
    y = np.asarray(model.basis(model.lights.vectors), dtype=np.float64)  # (L, K)
    r = np.linalg.cholesky(y.T @ y + 1e-12 * np.eye(k)).T  # R^T R = Y^T Y
    s: NDArray[np.floating[Any]] = np.eye(j)
    if model.view_factor is not None:
        u = np.asarray(model.view_factor, np.float64)
        s = np.linalg.cholesky(u.T @ u + 1e-12 * np.eye(j)).T  # S^T S = U^T U

    # F on a grid of texels: F[t, j', c, k'] = sum_jk S[j', j] R[k', k] x_t[j, k, c] (any order
    # of the coordinates does: the principal axes do not depend on it).
    step = max(1, math.ceil(math.sqrt(h * w / max(texels, 1))))
    rows, cols = np.mgrid[0:h:step, 0:w:step]
    grid = (rows * w + cols).ravel()
    every = None
    if h * w * j * k * 3 <= MAX_VECTORS:  # small enough to decode every texel once
        every = _texel_vectors(model, 0, h * w)
        x = every[grid].reshape(-1, j, k, 3)
    else:
        x = model._vectors(grid).reshape(-1, j, k, 3)
    f = np.tensordot(x, r.astype(np.float32), axes=(2, 1))  # (n, J, 3, K)
    if model.view_factor is not None:
        f = np.tensordot(f, s.astype(np.float32), axes=(1, 1)).transpose(0, 3, 1, 2)
    f = np.ascontiguousarray(f, dtype=np.float32).reshape(len(x), -1)
    # Its leading principal axes: a randomized range finder with power iterations.
    rank = min(channels + PCA_OVERSAMPLE, f.shape[0], f.shape[1])
    rng = np.random.default_rng(seed)
    q = _orthonormal((f @ rng.standard_normal((f.shape[1], rank)).astype(np.float32)).astype(float))
    for _ in range(PCA_POWER):
        z = _orthonormal((f.T @ q.astype(np.float32)).astype(np.float64))
        q = _orthonormal((f @ z.astype(np.float32)).astype(np.float64))
    b = (q.astype(np.float32).T @ f).astype(np.float64)  # (rank, D)
    evals, evecs = np.linalg.eigh(b @ b.T)  # the squared singular values of q^T F
    top = np.argsort(evals)[::-1][: min(channels, rank)]
    sv = np.sqrt(np.clip(evals[top], 1e-300, None))
    a = (b.T @ evecs[:, top]) / sv  # (D, channels), orthonormal axes of F
    kept = float(np.sum(sv**2)) / max(float(np.square(f).sum(dtype=np.float64)), 1e-30)
    # The same axes on the texel vectors: projecting x through M^T a gives F a.
    a4: NDArray[np.float64] = a.reshape(j, 3, k, -1)
    if model.view_factor is not None:
        a4 = np.tensordot(s, a4, axes=(0, 0))  # sum_j' S[j', j] a[j', ...]
    ax = np.tensordot(a4, r, axes=(2, 0))  # (J, 3, channels, K): sum_k' a[.., k', ..] R[k', k]
    a32 = np.ascontiguousarray(ax.transpose(0, 3, 1, 2).reshape(j * k * 3, -1), dtype=np.float32)
    if every is not None:
        out = every @ a32
    else:
        out = np.empty((h * w, a32.shape[1]), dtype=np.float32)
        chunk = max(1, MAX_VECTORS // (j * k * 3))
        for start in range(0, h * w, chunk):
            out[start : start + chunk] = _texel_vectors(model, start, start + chunk) @ a32
    nv = len(model.views)
    weights = [round(1.0 / nv, 6)] * nv
    return MatchFeatures(out.reshape(h, w, -1), list(range(nv)), weights, model.basis.order, kept)
