"""The in-memory driver: a dense BTF compressed into a :class:`~.model.CompressedBTF`, streaming
over its views, with the texel vectors held in memory.

Two passes over the views, each read and fitted on threads while the caller works on the last
one (:func:`~.._read_ahead.iter_ahead`): with the view stage, the first reads only the few chunk
tiles of the view statistics (:func:`~._arithmetic.view_sample`); the second fits every view
and, with the view stage, projects a batch of views at a time onto the view basis, keeping only
the texel vectors. :mod:`.tiled`, its sibling, computes the same model streaming over tiles of
texels through Dask instead, in memory bounded by the tile (and on a cluster); both run the
arithmetic of :mod:`._arithmetic`.

Memory: the texel vectors (H*W x J*K*3 float32), a batch of
:data:`~._arithmetic.VIEW_BATCH` views' light coefficients (K/L of a float32 view each) and
:data:`FIT_AHEAD` more, and the views being read.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np
from numpy.typing import NDArray

from .._blas import one_blas_thread
from .._read_ahead import iter_ahead
from ..btf import BTF
from ._arithmetic import (
    VIEW_BATCH,
    add_projection,
    as_stored,
    assemble,
    fit_view,
    gram,
    prepare,
    tiles_for,
    view_basis,
    view_sample,
)
from .config import CompressionConfig
from .fit import fit_matrix
from .model import CompressedBTF
from .pca import LocalBlocks, fit_pca

__all__ = ["compress", "texel_vectors", "view_gram"]

F32 = NDArray[np.float32]
#: Readers of the view statistics: those read a chunk tile of each view, whose chunks zarr
#: fetches one at a time, so the reads wait more than they compute.
PARTIAL_READERS = 4
#: Views fitted ahead (their coefficients, K/L of a view, wait while a batch is projected): a
#: batch's worth, so the readers fill the next batch while the last one is projected.
FIT_AHEAD = 8


def _fitter(
    btf: BTF,
    p: F32,
    sel: NDArray[np.intp] | None,
    transfer: str,
    picks: Sequence[tuple[slice, slice, int]] = ((slice(None), slice(None), 1),),
) -> Callable[[int], F32]:
    """``fn(v)``: the light coefficients (n, K, 3) of view ``v`` at the texels of ``picks``
    (``(rows, cols, stride)``, concatenated)."""

    def fit(v: int) -> F32:
        parts = [fit_view(btf, v, p, sel, transfer, r, c, s) for r, c, s in picks]
        return parts[0] if len(parts) == 1 else np.concatenate(parts)

    return fit


def view_gram(
    btf: BTF, p: F32, sel: NDArray[np.intp] | None, transfer: str, progress: bool | None
) -> NDArray[np.float64]:
    """The V x V Gram matrix of the light coefficients at the texels of
    :func:`~._arithmetic.view_sample` (those of the tiled driver too), reading only their chunk
    tiles."""
    chunks = tiles_for(btf)
    picks = [
        (slice(r0, r1), slice(c0, c1), s)
        for (r0, r1, c0, c1), s in ((chunks[i], s) for i, s in view_sample(chunks))
    ]
    fit = _fitter(btf, p, sel, transfer, picks)
    sample: F32 | None = None
    n = PARTIAL_READERS
    for i, a in iter_ahead(fit, btf.shape[0], progress, "view basis", n, n):
        if sample is None:
            sample = np.empty((btf.shape[0], a.size), np.float32)
        sample[i] = a.reshape(-1)  # texel-major, the same order for every view
    assert sample is not None
    return gram(sample)


def texel_vectors(
    btf: BTF,
    p: F32,
    sel: NDArray[np.intp] | None,
    transfer: str,
    view_factor: F32 | None,
    progress: bool | None,
) -> F32:
    """(H*W, J*K*3) texel vectors, order (j, k, c), streaming over the views: each view's light
    coefficients are projected onto the view factor (V, J) a batch of views at a time, or
    without it written into place, so that only the output is held whole."""
    v, _, h, w, _ = btf.shape
    n, k = h * w, p.shape[0]
    fit = _fitter(btf, p, sel, transfer)
    if view_factor is None:
        x = np.empty((n, v, k, 3), np.float32)
        for i, a in iter_ahead(fit, v, progress, "fit lights", FIT_AHEAD):
            x[:, i] = a
        return x.reshape(n, -1)
    # Zeroed before the readers start: its page faults, taken while they map and unmap their
    # buffers, would stall the first batch.
    x = np.empty((n, view_factor.shape[1], k * 3), np.float32)
    x.fill(0.0)
    batch: list[F32] = []  # a few views' coefficients, (n, K*3) each, as the readers return them
    for i, a in iter_ahead(fit, v, progress, "fit lights", FIT_AHEAD):
        batch.append(a.reshape(n, k * 3))
        if len(batch) == VIEW_BATCH or i == v - 1:
            add_projection(x, batch, view_factor[i + 1 - len(batch) : i + 1])
            batch.clear()
    return x.reshape(n, -1)


def compress(
    btf: BTF,
    config: CompressionConfig,
    *,
    light_index: Sequence[int] | None = None,
    progress: bool | None = None,
) -> CompressedBTF:
    """Compress ``btf`` (in memory or a lazily opened store) with ``config``.

    Parameters
    ----------
    btf : BTF
        Shape (V, L, H, W, 3), finite (checked as it is read).
    config : CompressionConfig
    light_index : sequence of int, optional
        Fit only these light samples (to measure the error at the others).
    progress : bool, optional
        Show progress bars (default: when stderr is a terminal).

    Returns
    -------
    CompressedBTF

    Examples
    --------
    >>> from btfquilt.compress import compress, preset  # doctest: +SKIP
    >>> model = compress(open_btf("beetle.btf.zarr"), preset("balanced"))  # doctest: +SKIP
    """
    lights, config = prepare(btf, config, light_index)
    p = fit_matrix(config.light_basis, lights, config.regularization).astype(np.float32)
    sel = None if light_index is None else np.asarray(light_index, dtype=np.intp)
    view_factor = None
    with one_blas_thread():  # the passes over the views split the work on their own threads
        if config.view_stage == "pca":
            g = view_gram(btf, p, sel, config.transfer, progress)
            view_factor = view_basis(g, config.view_components)
        x = texel_vectors(btf, p, sel, config.transfer, view_factor, progress)
    pca = None
    if config.texel_stage == "pca":
        pca = as_stored(
            fit_pca(
                LocalBlocks(x),
                config.texel_components,
                power_iters=config.power_iters,
                seed=config.seed,
            )
        )
        coefficients = pca.project(x)
    else:
        coefficients = x
    return assemble(btf, config, lights, pca, coefficients, view_factor)
