"""Rate-distortion of the codecs on one BTF: the paper's method, a per-view PCA baseline and ours.

Every point is a compression of the same data measured the same way (:mod:`.metrics`: PSNR on
clipped sRGB over all samples; the ratio is :func:`~.config.compression_ratio`, the dense size
at 8 bits per sample and channel over the codec's payload, :func:`~.config.payload_bytes`):

- ``paper``: light SH of each order in ``orders`` per texel and view sample, half floats;
- ``paper+texel PCA``: the same followed by texel PCA fitted to each budget of ``budgets``, the
  best SH order (over ``orders`` from 3 up) at that size: the paper's method at our sizes;
- ``per-view PCA``: Sattler, Sarlette, Klein 2003: for each view, PCA of its light images (each
  texel's L x 3 values, one row per texel) with M components, coefficients 8-bit with per-
  component scale and offset, basis and mean as half floats;
- ``ours``: the ``balanced`` preset's stages at each ratio of ``ratios``, and the named presets.

References
----------
.. [1] Sattler, Sarlette, Klein, "Efficient and realistic visualization of cloth", EGSR 2003.
"""

from __future__ import annotations

import os
import textwrap
from collections.abc import Callable, Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .._atomic import atomic_file
from .._blas import one_blas_thread
from .._read_ahead import iter_ahead
from ..btf import BTF
from . import _kernels
from .config import (
    RATIO_DEFINITION,
    CompressionConfig,
    compression_ratio,
    payload_bytes,
    preset,
    resolve,
)
from .memory import compress
from .metrics import ErrorTable, model_errors
from .model import CompressedBTF
from .quantize import dequantize, quantize

__all__ = [
    "per_view_pca_bytes",
    "per_view_pca_errors",
    "plot_rate_distortion",
    "rate_distortion",
    "side_by_side",
]


def per_view_pca_bytes(shape: Sequence[int], m: int) -> int:
    """Payload of per-view PCA with ``m`` components: per view N*M bytes of coefficients, and
    half floats for the basis (M x L*3), the mean (L*3) and the scale and offset (2 M)."""
    v, nl, h, w = shape[:4]
    return v * (h * w * m + 2 * ((m + 1) * nl * 3 + 2 * m))


def per_view_pca_errors(
    btf: BTF, components: Sequence[int], progress: bool | None = None
) -> dict[int, ErrorTable]:
    """Errors of per-view PCA (see the module docstring) with each count of ``components``."""
    v, nl, h, w, _ = btf.shape
    n = h * w
    top = max(components)
    if not 1 <= min(components) <= top <= nl * 3:
        raise ValueError(f"component counts must lie in 1..{nl * 3}")
    sums = {m: np.zeros((v, nl, 2)) for m in components}

    def view_sums(i: int) -> None:  # on the reading threads, one view each
        x = btf.view(i)
        rows = x.reshape(nl, n, 3).transpose(1, 0, 2).reshape(n, nl * 3)  # texel x (light, c)
        mean = rows.mean(axis=0, dtype=np.float64)
        c = rows - mean.astype(np.float32)
        vals, vecs = np.linalg.eigh((c.T @ c).astype(np.float64))
        basis = vecs[:, np.argsort(vals)[::-1][:top]].T.astype(np.float16).astype(np.float32)
        mean16 = mean.astype(np.float16).astype(np.float32)
        coef = (rows - mean16) @ basis.T
        ref = np.ascontiguousarray(x.reshape(nl, -1))
        for m in components:
            q = quantize(coef[:, :m], "uint8")
            rec = dequantize(q.data, q.offset, q.scale) @ basis[:m] + mean16
            rec = np.ascontiguousarray(rec.reshape(n, nl, 3).transpose(1, 0, 2).reshape(nl, -1))
            _kernels.error_sums(ref, np.maximum(rec, 0.0), _kernels.ENCODE, sums[m][i])

    with one_blas_thread():
        for _ in iter_ahead(view_sums, v, progress, "per-view PCA"):
            pass
    return {m: ErrorTable(btf.views, btf.lights, s, n * 3) for m, s in sums.items()}


def _point(
    label: str, cfg: CompressionConfig, btf: BTF, progress: bool | None
) -> tuple[dict[str, Any], CompressedBTF]:
    model = compress(btf, cfg, progress=progress)
    size = payload_bytes(model.config, btf.shape)
    err = model_errors(model, btf, progress=progress)
    point = {
        "method": label,
        "config": resolve(cfg, btf.shape).as_dict(),
        "bytes": size,
        "ratio": compression_ratio(btf.shape, size),
        "psnr": round(err.psnr(), 3),
    }
    return point, model


def rate_distortion(
    btf: BTF,
    *,
    orders: Sequence[int] = (2, 3, 4, 5, 6),
    budgets: Sequence[float] = (130.0, 300.0),
    ratios: Sequence[float] = (60.0, 130.0, 300.0, 600.0),
    view_components: Sequence[int] = (1, 2, 3, 4, 6, 8, 12, 16),
    presets: Sequence[str] = ("paper", "balanced", "small"),
    progress: bool | None = None,
    load_below: int = 2**31,
) -> tuple[list[dict[str, Any]], dict[str, CompressedBTF]]:
    """The rate-distortion points (see the module docstring) and the preset models (by name),
    for :func:`side_by_side`. A store whose float32 data takes at most ``load_below`` bytes is
    read into memory once (every point reads it twice)."""
    if btf.is_lazy and np.prod(btf.shape) * 4 <= load_below:
        btf = btf.load()
    points: list[dict[str, Any]] = []
    models: dict[str, CompressedBTF] = {}
    paper = preset("paper")
    for n in orders:
        if n * n > len(btf.lights):
            continue
        p, _ = _point("paper", paper.with_(light_order=n), btf, progress)
        points.append({**p, "order": n})
    for budget in budgets:
        best: dict[str, Any] | None = None
        for n in (o for o in orders if o >= 3 and o * o <= len(btf.lights)):
            cfg = paper.with_(light_order=n, texel_stage="pca", target_ratio=budget)
            p, _ = _point("paper+texel PCA", cfg, btf, progress)
            p["order"] = n
            if best is None or p["psnr"] > best["psnr"]:
                best = p
        if best is not None:
            points.append({**best, "budget": budget})
    counts = [m for m in view_components if m <= len(btf.lights) * 3]
    for m, err in per_view_pca_errors(btf, counts, progress).items():
        size = per_view_pca_bytes(btf.shape, m)
        points.append({
            "method": "per-view PCA", "components": m, "bytes": size,
            "ratio": compression_ratio(btf.shape, size), "psnr": round(err.psnr(), 3),
        })  # fmt: skip
    balanced = preset("balanced")
    for r in ratios:
        p, _ = _point("ours (balanced stages)", replace(balanced, target_ratio=r), btf, progress)
        points.append({**p, "target_ratio": r})
    for name in presets:
        p, model = _point(f"preset {name}", preset(name), btf, progress)
        points.append({**p, "preset": name})
        models[name] = model
    return points, models


def plot_rate_distortion(
    points: Sequence[dict[str, Any]],
    path: str | os.PathLike[str],
    *,
    title: str = "",
    force: bool = False,
) -> Path:
    """PSNR against compression ratio (log scale), one curve per method, presets as markers."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(8, 5), dpi=120)
    curves = ["paper", "paper+texel PCA", "per-view PCA", "ours (balanced stages)"]
    styles = {"paper": "o-", "paper+texel PCA": "s--", "per-view PCA": "^-",
              "ours (balanced stages)": "D-"}  # fmt: skip
    for name in curves:
        pts = sorted((p for p in points if p["method"] == name), key=lambda p: p["ratio"])
        if pts:
            ax.plot([p["ratio"] for p in pts], [p["psnr"] for p in pts], styles[name], label=name)
            for p in pts:
                tag = p.get("order", p.get("components"))
                if tag is not None and name != "paper+texel PCA":
                    ax.annotate(str(tag), (p["ratio"], p["psnr"]), fontsize=7,
                                xytext=(3, 3), textcoords="offset points")  # fmt: skip
    for p in points:
        if p["method"].startswith("preset "):
            ax.plot(p["ratio"], p["psnr"], "*", markersize=12, markeredgecolor="black",
                    label=f"{p['method']} ({p['ratio']:.2f}:1, {p['psnr']:.2f} dB)")  # fmt: skip
    for budget in sorted({p["budget"] for p in points if "budget" in p}):
        ax.axvline(budget, color="0.7", linewidth=0.8, linestyle=":")
    ax.set_xscale("log")
    ax.set_xlabel("compression ratio: " + textwrap.fill(RATIO_DEFINITION, 90))
    ax.set_ylabel("PSNR, dB (clipped sRGB, all samples)")
    ax.set_title(title or "rate-distortion")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8, loc="best", framealpha=0.8)
    fig.tight_layout()
    path = Path(path)
    with atomic_file(path, force) as tmp:
        fig.savefig(tmp, format="png")
    plt.close(fig)
    return path


def side_by_side(
    btf: BTF,
    models: dict[str, CompressedBTF],
    path: str | os.PathLike[str],
    *,
    pairs: Sequence[tuple[int, int]] | None = None,
    display: Callable[[NDArray[np.float32]], NDArray[np.uint8]] | None = None,
    tile: int = 256,
    force: bool = False,
) -> Path:
    """A PNG grid: one row per (view, light) sample pair, the reference then each model's
    reconstruction, labelled, each image about ``tile`` pixels across (nearest-neighbour
    zoom). ``display`` turns the images of a row, linear (n, H, W, 3), into 8-bit sRGB, one
    exposure for the row so that they compare (``render.exposure.exposed``); default: the
    values as they are (:func:`~btfquilt.color.to_uint8`)."""
    from PIL import Image, ImageDraw, ImageFont

    from .._png import save_png
    from ..color import to_uint8

    if pairs is None:
        th_v = np.degrees(btf.views.theta)
        th_l = np.degrees(btf.lights.theta)
        pick = [(0.0, 0.0), (45.0, 30.0), (60.0, 75.0)]  # normal, oblique, grazing light
        pairs = [(int(np.argmin(np.abs(th_v - a))), int(np.argmin(np.abs(th_l - b))))
                 for a, b in pick]  # fmt: skip
    rows = [
        np.stack([btf.read(vi, li), *(m.reconstruct_view(vi)[li] for m in models.values())])
        for vi, li in pairs
    ]
    shown = [(display or to_uint8)(row.astype(np.float32)) for row in rows]
    zoom = max(1, tile // max(btf.size))
    h, w = btf.size[0] * zoom, btf.size[1] * zoom
    cols = ["reference", *models]
    font = ImageFont.load_default(size=16)
    pad, label = 6, 22
    sheet = Image.new(
        "RGB", (len(cols) * (w + pad) + pad, label + len(pairs) * (h + pad + label) + pad), "white"
    )
    draw = ImageDraw.Draw(sheet)
    for c, name in enumerate(cols):
        draw.text((pad + c * (w + pad), 2), name, fill="black", font=font)
    for r, (vi, li) in enumerate(pairs):
        tv, tl = np.degrees(btf.views.theta[vi]), np.degrees(btf.lights.theta[li])
        y = label + pad + r * (h + pad + label)
        draw.text((pad, y), f"view theta {tv:.0f}°, light theta {tl:.0f}°", fill="black",
                  font=font)  # fmt: skip
        for c in range(len(cols)):
            img = Image.fromarray(shown[r][c])
            sheet.paste(
                img.resize((w, h), Image.Resampling.NEAREST), (pad + c * (w + pad), y + label)
            )
    return save_png(sheet, path, force)
