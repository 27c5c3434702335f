"""The compressed BTF and its decoder: evaluation at any view and light, and reconstruction.

Model
-----
For texel t, the per-texel vector ``x_t`` of shape (J, K, 3) is either stored (dequantized) or,
with the texel stage, ``x_t = mean + sum_m c_t[m] components[m]``. At a view direction w_v and a
light direction w_l the decoded value of channel c is::

    u_j   = sum_{i=1..3} b_i U[v_i, j]            the 3 view samples enclosing w_v, barycentric
                                                  weights b_i (DirectionSet.enclosing); U is the
                                                  view factor (V, J), the identity without the
                                                  view stage
    y_k   = basis_k(w_l)                          SH or HSH, K = order**2
    e_c   = sum_j u_j sum_k y_k x_t[j, k, c]      in the transfer domain
    rgb_c = max(0, decode(e_c))                   decode: identity, or the sRGB curve's inverse

This is the math of the shaders: per pixel, K basis values, 3 view-table rows, and a fixed loop of
multiply-adds over the texel's vector; at the view and light samples themselves it reproduces the
fitted values (the weights are then one-hot).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..directions import DirectionSet
from ..errors import BtfquiltError
from . import _kernels
from .basis import Basis
from .config import CompressionConfig
from .quantize import dequantize

if TYPE_CHECKING:
    from ..btf import BTF

__all__ = ["CompressedBTF"]

F32 = NDArray[np.float32]


@dataclass(eq=False)
class CompressedBTF:
    """A compressed BTF in memory (arrays may be memory maps of a bundle).

    Parameters
    ----------
    name : str
    views, lights : DirectionSet
        The V view samples (rows of ``view_factor``) and the L light samples that were fitted.
    size : (int, int)
        (H, W) texels.
    config : CompressionConfig
    coefficients : ndarray of shape (H, W, C), float16 or uint8
        Per texel: the J*K*3 vector itself (C = J*K*3, order (j, k, c)) or its M texel-PCA
        coefficients (C = M).
    offset, scale : ndarray of shape (C,), float32
        Dequantization, ``value = offset + scale * byte / 255`` for uint8.
    view_factor : ndarray of shape (V, J), float32, or None
        None without the view stage (J = V, the identity).
    mean : ndarray of shape (J*K*3,), float32, or None
    components : ndarray of shape (M, J*K*3), float32, or None
        The texel stage; None without it.
    provenance : dict
    """

    name: str
    views: DirectionSet
    lights: DirectionSet
    size: tuple[int, int]
    config: CompressionConfig
    coefficients: NDArray[Any]
    offset: F32
    scale: F32
    view_factor: F32 | None = None
    mean: F32 | None = None
    components: F32 | None = None
    provenance: dict[str, Any] = field(default_factory=dict)

    # -- sizes -----------------------------------------------------------------------------
    @property
    def basis(self) -> Basis:
        return self.config.light_basis

    @property
    def n_view_weights(self) -> int:
        """J."""
        return len(self.views) if self.view_factor is None else self.view_factor.shape[1]

    @property
    def vector_size(self) -> int:
        """J * K * 3, the length of a texel's vector."""
        return self.n_view_weights * self.basis.count * 3

    def shader_cost(self) -> dict[str, int]:
        """Work per pixel and light of the direct decode: texture fetches (RGBA texels) of
        per-texel data and of the global tables, and multiply-adds."""
        j, k = self.n_view_weights, self.basis.count
        jj = 3 if self.view_factor is None else j  # non-zero view weights
        if self.components is None:
            if self.view_factor is None:  # 3 views' channels, RGBA-packed
                per_texel = 3 * -(-k * 3 // 4)
            else:
                per_texel = -(-(jj * k * 3) // 4)
            return {"texel_fetches": per_texel, "table_fetches": 0, "macs": jj * k * 3 + k}
        m = self.components.shape[0]
        return {
            "texel_fetches": -(-m // 4),
            "table_fetches": (m + 1) * jj * k,
            "macs": (m + 1) * jj * k * 3 + m * 3,
        }

    # -- decoding ----------------------------------------------------------------------------
    def _vectors(self, flat: NDArray[np.intp]) -> F32:
        """Texel vectors (n, J*K*3) of flat texel indices."""
        h, w = self.size
        coef = np.asarray(self.coefficients).reshape(h * w, -1)[flat]
        c = dequantize(coef, self.offset, self.scale)
        if self.components is None:
            return c
        assert self.mean is not None
        return (c @ self.components + self.mean).astype(np.float32)

    def view_weights(self, view_dirs: ArrayLike) -> F32:
        """u of shape (n, J) for view directions (n, 3): barycentric among the enclosing samples."""
        idx, w = self.views.enclosing(view_dirs)
        if self.view_factor is None:
            u = np.zeros((len(idx), len(self.views)), np.float32)
            np.add.at(u, (np.arange(len(idx))[:, None], idx), w.astype(np.float32))
            return u
        return np.einsum("ni,nij->nj", w, self.view_factor[idx]).astype(np.float32)

    def _decode(self, e: F32) -> F32:
        e = np.ascontiguousarray(e, dtype=np.float32)
        if self.config.transfer == "srgb":
            _kernels.transfer(e, _kernels.DECODE, False)
        return np.maximum(e, 0.0)

    def evaluate(
        self, rows: ArrayLike, cols: ArrayLike, view_dirs: ArrayLike, light_dirs: ArrayLike
    ) -> F32:
        """Linear RGB at texels and continuous directions.

        Parameters
        ----------
        rows, cols : array_like of int, shape (n,)
        view_dirs, light_dirs : array_like of shape (n, 3)
            Directions in the tangent frame (normalized here).

        Returns
        -------
        ndarray of shape (n, 3), float32
        """
        h, w = self.size
        r = np.asarray(rows, dtype=np.intp).reshape(-1)
        c = np.asarray(cols, dtype=np.intp).reshape(-1)
        vd = np.asarray(view_dirs, dtype=np.float64).reshape(-1, 3)
        ld = np.asarray(light_dirs, dtype=np.float64).reshape(-1, 3)
        n = len(r)
        if not (len(c) == len(vd) == len(ld) == n):
            raise BtfquiltError("rows, cols, view_dirs and light_dirs differ in length")
        if n and (r.min() < 0 or r.max() >= h or c.min() < 0 or c.max() >= w):
            raise BtfquiltError(f"texel outside the {h}x{w} texture", field="rows, cols")
        out = np.empty((n, 3), np.float32)
        j, k = self.n_view_weights, self.basis.count
        for s in range(0, n, 4096):
            sl = slice(s, s + 4096)
            x = self._vectors(r[sl] * w + c[sl]).reshape(-1, j, k, 3)
            u = self.view_weights(vd[sl])
            y = self.basis(ld[sl]).astype(np.float32)
            out[sl] = np.einsum("nj,nk,njkc->nc", u, y, x, optimize=True)
        return self._decode(out)

    def view_vectors(self, v: int) -> F32:
        """The texels' (H*W, K, 3) coefficients at view sample ``v`` (weights one-hot)."""
        h, w = self.size
        j, k = self.n_view_weights, self.basis.count
        u = np.zeros(j, np.float32)
        if self.view_factor is None:
            u[v] = 1.0
        else:
            u = self.view_factor[v].astype(np.float32)
        coef = np.asarray(self.coefficients).reshape(h * w, -1)
        if self.components is None and self.view_factor is None:
            sl = slice(v * k * 3, (v + 1) * k * 3)  # only this view's channels
            return dequantize(coef[:, sl], self.offset[sl], self.scale[sl]).reshape(-1, k, 3)
        c = dequantize(coef, self.offset, self.scale)
        if self.components is None:
            return (c.reshape(-1, j, k * 3).transpose(0, 2, 1) @ u).reshape(-1, k, 3)
        assert self.mean is not None
        g = np.einsum("j,mjkc->mkc", u, self.components.reshape(-1, j, k, 3))
        mu = np.einsum("j,jkc->kc", u, self.mean.reshape(j, k, 3))
        return (c @ g.reshape(len(g), -1) + mu.reshape(-1)).reshape(-1, k, 3)

    def reconstruct_view(self, v: int, lights: DirectionSet | None = None) -> F32:
        """Linear RGB of view sample ``v`` under ``lights`` (default: the light samples):
        shape (L, H, W, 3)."""
        lights = self.lights if lights is None else lights
        h, w = self.size
        y = self.basis(lights.vectors).astype(np.float32)  # (L, K)
        a = self.view_vectors(v)  # (N, K, 3)
        e = y @ a.transpose(1, 0, 2).reshape(self.basis.count, -1)
        return self._decode(e).reshape(len(lights), h, w, 3)

    def reconstruct(self, lights: DirectionSet | None = None) -> BTF:
        """The dense BTF at every view sample and ``lights`` (default: the light samples)."""
        from ..btf import BTF  # here: Zarr, which reading a bundle does without

        lights = self.lights if lights is None else lights
        h, w = self.size
        data = np.empty((len(self.views), len(lights), h, w, 3), np.float32)
        for v in range(len(self.views)):
            data[v] = self.reconstruct_view(v, lights)
        prov = {"reconstructed_from": self.name, **self.provenance}
        return BTF(data, self.views, lights, self.name, provenance=prov)
