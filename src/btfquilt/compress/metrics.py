"""How faithful a compressed BTF is: PSNR, RMSE, errors by direction, held-out lights.

PSNR is measured as a viewer sees the values: linear RGB clipped to [0, 1], sRGB-encoded, then
``10 log10(1 / MSE)`` over every sample (view, light, texel, channel). RMSE is in linear units.
Held-out lights: the codec fits a subset of the light samples and is evaluated at the rest; the
*raw-interpolation ceiling* next to it is what the dense data itself gives there when the fitted
lights' values are interpolated (barycentric among the 3 enclosing fitted lights), i.e. the
quality of simply keeping the raw samples.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .._blas import one_blas_thread
from .._read_ahead import iter_ahead
from ..btf import BTF
from ..directions import DirectionSet
from . import _kernels
from ._arithmetic import subset_lights
from .model import CompressedBTF

__all__ = [
    "ErrorTable",
    "holdout_split",
    "interpolation_errors",
    "model_errors",
    "psnr",
]

F32 = NDArray[np.float32]


def psnr(mse: float) -> float:
    """``10 log10(1 / mse)`` in dB (inf for 0)."""
    return float("inf") if mse <= 0 else float(10.0 * np.log10(1.0 / mse))


class ErrorTable:
    """Sums of squared error per (view, light) pair, and summaries of them.

    Parameters
    ----------
    views, lights : DirectionSet
        Of the evaluated pairs.
    sums : ndarray of shape (V, L, 2)
        Squared error, sRGB (clipped) and linear, summed over texels and channels.
    count : int
        Values per pair (texels x 3).
    """

    def __init__(self, views: DirectionSet, lights: DirectionSet, sums: NDArray[Any], count: int):
        self.views, self.lights, self.sums, self.count = views, lights, sums, count

    def psnr(self) -> float:
        return psnr(float(self.sums[..., 0].sum()) / (self.sums[..., 0].size * self.count))

    def rmse(self) -> float:
        return float(np.sqrt(self.sums[..., 1].sum() / (self.sums[..., 1].size * self.count)))

    def by_elevation(self, axis: str) -> list[dict[str, Any]]:
        """PSNR per ring of equal theta (rounded to 0.5 degree) of the ``view`` or ``light``."""
        d = self.views if axis == "view" else self.lights
        s = self.sums[..., 0].sum(axis=1 if axis == "view" else 0)
        theta = np.round(np.degrees(d.theta) * 2) / 2
        rows = []
        for t in np.unique(theta):
            sel = theta == t
            n = int(sel.sum()) * self.count * self.sums.shape[0 if axis == "light" else 1]
            rows.append(
                {"theta_deg": float(t), "count": int(sel.sum()), "psnr": psnr(s[sel].sum() / n)}
            )
        return rows

    def summary(self) -> dict[str, Any]:
        return {
            "psnr": round(self.psnr(), 3),
            "rmse_linear": round(self.rmse(), 6),
            "psnr_by_light_theta": [
                {**r, "psnr": round(r["psnr"], 2)} for r in self.by_elevation("light")
            ],
            "psnr_by_view_theta": [
                {**r, "psnr": round(r["psnr"], 2)} for r in self.by_elevation("view")
            ],
        }


def _errors(
    btf: BTF,
    lights: NDArray[np.intp],
    predict: Callable[[int, F32], F32],
    progress: bool | None,
    desc: str,
) -> ErrorTable:
    v, _, h, w, _ = btf.shape
    sums = np.zeros((v, len(lights), 2))

    def view_sums(i: int) -> None:  # on the reading threads, one view each
        full = btf.view(i)
        ref = np.ascontiguousarray(full[lights]).reshape(len(lights), -1)
        rec = np.ascontiguousarray(predict(i, full), dtype=np.float32).reshape(len(lights), -1)
        _kernels.error_sums(ref, rec, _kernels.ENCODE, sums[i])

    with one_blas_thread():
        for _ in iter_ahead(view_sums, v, progress, desc):
            pass
    return ErrorTable(btf.views, subset_lights(btf.lights, lights.tolist()), sums, h * w * 3)


def model_errors(
    model: CompressedBTF,
    btf: BTF,
    light_index: NDArray[np.intp] | None = None,
    progress: bool | None = None,
) -> ErrorTable:
    """Errors of ``model`` against ``btf`` at every view sample and at the light samples of
    ``light_index`` (default all), decoded at those directions."""
    idx = np.arange(btf.shape[1]) if light_index is None else np.asarray(light_index)
    dirs = subset_lights(btf.lights, idx.tolist())

    def predict(v: int, _full: F32) -> F32:
        return model.reconstruct_view(v, dirs)

    return _errors(btf, idx, predict, progress, "evaluate")


def holdout_split(
    lights: DirectionSet, every: int = 4
) -> tuple[NDArray[np.intp], NDArray[np.intp]]:
    """(fit, held-out) light indices: every ``every``-th light strictly inside the set's
    outermost ring and off the pole is held out, so that each held-out light is enclosed by
    fitted ones (an interpolation, not an extrapolation, for both codec and ceiling)."""
    theta = np.round(np.degrees(lights.theta), 3)
    inner = np.flatnonzero((theta < theta.max() - 1e-6) & (theta > theta.min() + 1e-6))
    held = inner[::every]
    fit = np.setdiff1d(np.arange(len(lights)), held)
    return fit, held


def interpolation_errors(
    btf: BTF,
    fit: NDArray[np.intp],
    held: NDArray[np.intp],
    progress: bool | None = None,
) -> ErrorTable:
    """Errors at the ``held`` lights of interpolating the raw data of the ``fit`` lights
    (barycentric among the 3 enclosing fitted lights): the raw-interpolation ceiling."""
    fitted = subset_lights(btf.lights, fit.tolist())
    idx, wt = fitted.enclosing(btf.lights.vectors[held])
    src = fit[idx]  # (n_held, 3) indices into the full light axis

    def predict(_v: int, full: F32) -> F32:
        return np.einsum("li,lihwc->lhwc", wt.astype(np.float32), full[src])

    return _errors(btf, held, predict, progress, "interpolate")
