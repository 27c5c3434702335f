"""The Quilting Map: the synthesis result as an index image into the sample.

Each output texel holds r = (row, col), the coordinate of a sample texel; the synthesized BTF is
Q(r), the sample's value there. Stored as ``NAME.qmap.npz`` (a NumPy zip, read without pickle):

    indices    uint16 (H, W, 2)   sample (row, col) of each output texel; row 0 on top
    patch_ids  uint32 (H, W)      which placed patch each texel shows (for seam maps)
    meta       str (JSON)         {"format": "qmap", "version": 1, "sample_shape": [Hs, Ws],
                                   "sample_hash", "patch", "overlap", "p", "rule", "candidates",
                                   "tolerance", "seed", "tileable", "cut", "cut_cost",
                                   "cut_jump", "sample_wraps", "features"}

For the renderer, a map can also live inside the material bundle (``quilting_map.bin``, see
``docs/format-bundle.md`` and :func:`btfquilt.compress.bundle.attach_quilting_map`).
"""

from __future__ import annotations

import hashlib
import json
import os
import zipfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .._atomic import atomic_file
from ..errors import BtfquiltError

__all__ = ["FORMAT_VERSION", "QuiltingMap", "sample_hash"]

FORMAT_VERSION = 1


def sample_hash(array: NDArray[Any]) -> str:
    """A short, stable identity of a sample: SHA-256 of its shape, dtype and bytes."""
    a = np.ascontiguousarray(array)
    h = hashlib.sha256(f"{a.shape}{a.dtype.str}".encode())
    h.update(a.data)  # the bytes, without a copy
    return h.hexdigest()[:16]


@dataclass(eq=False)
class QuiltingMap:
    """An index image into the sample, with how it was made.

    Attributes
    ----------
    indices : ndarray of uint16, shape (H, W, 2)
        Sample (row, col) of each output texel.
    patch_ids : ndarray of uint32, shape (H, W)
        The patch each texel came from, in placement order.
    meta : dict
        ``sample_shape``, ``sample_hash``, ``patch``, ``overlap``, ``p``, ``seed``, ``tileable``...
    """

    indices: NDArray[np.uint16]
    patch_ids: NDArray[np.uint32]
    meta: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        i = self.indices
        if i.ndim != 3 or i.shape[2] != 2 or i.dtype != np.uint16:
            raise BtfquiltError(
                f"expected uint16 (H, W, 2), got {i.dtype} {i.shape}", field="indices"
            )
        if self.patch_ids.shape != i.shape[:2]:
            raise BtfquiltError("expected the shape of the indices", field="patch_ids")
        hs, ws = self.sample_shape
        if i.size and (int(i[..., 0].max()) >= hs or int(i[..., 1].max()) >= ws):
            raise BtfquiltError(f"indices outside the {hs} x {ws} sample", field="indices")

    @property
    def size(self) -> tuple[int, int]:
        """(rows, cols) of the output."""
        return self.indices.shape[0], self.indices.shape[1]

    @property
    def sample_shape(self) -> tuple[int, int]:
        hs, ws = self.meta.get("sample_shape", (65536, 65536))
        return int(hs), int(ws)

    @property
    def tileable(self) -> bool:
        return bool(self.meta.get("tileable", False))

    def apply(self, sample: NDArray[Any], axes: tuple[int, int] = (0, 1)) -> NDArray[Any]:
        """Gather ``sample`` through the map along its (row, col) ``axes``.

        A (Hs, Ws, ...) array gives (H, W, ...); a dense BTF (V, L, Hs, Ws, 3) with
        ``axes=(2, 3)`` gives (V, L, H, W, 3).
        """
        a = np.asarray(sample)
        if (a.shape[axes[0]], a.shape[axes[1]]) != self.sample_shape:
            raise BtfquiltError(
                f"the map indexes a {self.sample_shape} sample, got {a.shape} on axes {axes}"
            )
        a = np.moveaxis(a, axes, (0, 1))
        out = a[self.indices[..., 0], self.indices[..., 1]]
        return np.moveaxis(out, (0, 1), axes)

    def seam_pairs(self) -> tuple[NDArray[np.intp], NDArray[np.intp]]:
        """Adjacent output texels (horizontal and vertical, across the wrap when tileable) whose
        sample texels are not adjacent: two (n, 2) arrays of output (row, col), a and its
        right or lower neighbour b."""
        h, w = self.size
        hs, ws = self.sample_shape
        wraps = bool(self.meta.get("sample_wraps", False))
        idx = self.indices.astype(np.int64)
        firsts, seconds = [], []
        for axis, step in ((1, (0, 1)), (0, (1, 0))):
            nb = np.roll(idx, -1, axis=axis)
            expect = idx + np.array(step)
            if wraps:
                expect %= np.array([hs, ws])
            broken = np.any(nb != expect, axis=-1)
            if not self.tileable:  # no pair across the output's edge
                if axis == 1:
                    broken[:, w - 1] = False
                else:
                    broken[h - 1, :] = False
            a = np.argwhere(broken)
            b = a + np.array(step)
            b %= np.array([h, w])
            firsts.append(a)
            seconds.append(b)
        return np.concatenate(firsts), np.concatenate(seconds)

    def seam_mask(self) -> NDArray[np.bool_]:
        """Output texels that lie on a seam (either side of a broken adjacency), (H, W)."""
        a, b = self.seam_pairs()
        m = np.zeros(self.size, dtype=bool)
        m[a[:, 0], a[:, 1]] = True
        m[b[:, 0], b[:, 1]] = True
        return m

    # -- storage -------------------------------------------------------------------------------
    def save(self, path: str | os.PathLike[str], force: bool = False) -> Path:
        """Write ``path`` (``*.qmap.npz``) atomically."""
        meta = {"format": "qmap", "version": FORMAT_VERSION, **self.meta}
        with atomic_file(path, force) as tmp:
            with open(tmp, "wb") as f:
                np.savez(
                    f,
                    indices=self.indices,
                    patch_ids=self.patch_ids,
                    meta=np.array(json.dumps(meta)),
                )
        return Path(path)

    @classmethod
    def load(cls, path: str | os.PathLike[str]) -> QuiltingMap:
        """Read and validate a ``*.qmap.npz``."""
        path = Path(path)
        try:
            with np.load(path, allow_pickle=False) as z:
                arrays = {k: z[k] for k in ("indices", "patch_ids", "meta")}
        except FileNotFoundError:
            raise BtfquiltError("no such file", path=path) from None
        except KeyError as e:
            raise BtfquiltError(f"missing array {e}", path=path) from None
        except (OSError, ValueError, zipfile.BadZipFile) as e:
            raise BtfquiltError(f"not a Quilting Map file ({e})", path=path) from None
        try:
            meta = json.loads(str(arrays["meta"]))
        except json.JSONDecodeError as e:
            raise BtfquiltError(f"not JSON ({e})", path=path, field="meta") from None
        if not isinstance(meta, dict) or meta.get("format") != "qmap":
            raise BtfquiltError('expected {"format": "qmap"}', path=path, field="meta")
        if not isinstance(meta.get("version"), int) or meta["version"] > FORMAT_VERSION:
            raise BtfquiltError(
                f"format version {meta.get('version')!r} is not one this btfquilt reads "
                f"(<= {FORMAT_VERSION})",
                path=path,
                field="meta.version",
            )
        try:
            return cls(arrays["indices"], arrays["patch_ids"], meta)
        except BtfquiltError as e:
            raise BtfquiltError(str(e), path=path) from None

    def check_sample(self, array: NDArray[Any], what: str = "the sample") -> None:
        """Refuse ``array`` unless it is the sample this map was made from."""
        expected = self.meta.get("sample_hash")
        got = sample_hash(array)
        if expected != got:
            raise BtfquiltError(
                f"this Quilting Map was made from sample {expected}, but {what} is {got}",
                field="sample_hash",
            )
