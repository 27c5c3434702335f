"""How visible the seams of a Quilting Map are.

The seam ratio: the mean squared difference between adjacent output texels that came from
non-adjacent sample texels, divided by the mean squared difference between adjacent texels inside
the sample. 1.0 means the seams are as smooth as the material itself.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..quilting_map import QuiltingMap

__all__ = ["seam_ratio", "seam_ratios"]


def seam_ratio(qm: QuiltingMap, values: NDArray[Any] | Iterable[NDArray[Any]]) -> float:
    """The seam ratio of ``qm`` measured on the sample's ``values``.

    Parameters
    ----------
    qm : QuiltingMap
    values : ndarray of shape (Hs, Ws, K), or an iterable of such blocks
        Whatever the texels hold: RGB, coefficients, or, block by block, the view/light samples
        of a BTF (the squared differences are summed over all blocks' channels).
    """
    return seam_ratios([qm], values)[0]


def seam_ratios(
    maps: Sequence[QuiltingMap], values: NDArray[Any] | Iterable[NDArray[Any]]
) -> list[float]:
    """The seam ratio of each of ``maps`` (of one sample) on ``values`` (as for
    :func:`seam_ratio`), in one pass over them."""
    blocks = [values] if isinstance(values, np.ndarray) else values
    pairs = []
    for qm in maps:
        a, b = qm.seam_pairs()
        pairs.append((qm.indices[a[:, 0], a[:, 1]], qm.indices[b[:, 0], b[:, 1]]))
    seams = [0.0] * len(maps)
    inside = 0.0
    n_inside = 0
    for block in blocks:
        v = np.asarray(block, dtype=np.float32)
        v = v.reshape(v.shape[0], v.shape[1], -1)
        dx, dy = v[:, 1:] - v[:, :-1], v[1:] - v[:-1]
        inside += float(np.sum(dx.astype(np.float64) ** 2) + np.sum(dy.astype(np.float64) ** 2))
        n_inside = dx.shape[0] * dx.shape[1] + dy.shape[0] * dy.shape[1]
        for k, (ia, ib) in enumerate(pairs):
            for s in range(0, len(ia), 4096):
                d = (
                    v[ia[s : s + 4096, 0], ia[s : s + 4096, 1]]
                    - v[ib[s : s + 4096, 0], ib[s : s + 4096, 1]]
                )
                seams[k] += float(np.sum(d.astype(np.float64) ** 2))
    mean_inside = max(inside / max(n_inside, 1), 1e-30)
    return [
        0.0 if len(ia) == 0 else (seam / len(ia)) / mean_inside
        for seam, (ia, _) in zip(seams, pairs, strict=True)
    ]
