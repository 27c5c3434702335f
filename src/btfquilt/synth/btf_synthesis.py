"""Synthesis of a compressed BTF: features, quilting, seam ratio, preview."""

from __future__ import annotations

import time
from collections.abc import Iterator, Sequence
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from .._blas import single_threaded
from .._progress import progress_bar
from ..color import to_uint8
from ..compress import CompressedBTF
from ..directions import DirectionSet, from_theta_phi
from ..errors import BtfquiltError
from ..quilting_map import QuiltingMap
from .features import FEATURES, btf_features, metric_features
from .quilt import quilt, random_tiling, seam_ratio_against_random
from .seam_visibility import seam_ratio

if TYPE_CHECKING:
    from PIL import Image

__all__ = [
    "PREVIEW_PAIRS",
    "SEAM_SAMPLES",
    "btf_seam_ratio",
    "btf_seam_ratio_against_random",
    "preview",
    "reconstructed_samples",
    "render_pair",
    "seam_samples",
    "synthesize",
]

MATCH_CHANNELS = 8  # leading metric features the search matches on

#: (label, view (theta, phi), light (theta, phi)) in degrees, for previews.
PREVIEW_PAIRS = (
    ("top view, light at 30°", (0, 0), (30, 45)),
    ("top view, grazing light", (0, 0), (75, 0)),
    ("45° view, mirror light", (45, 0), (45, 180)),
)


def synthesize(
    model: CompressedBTF,
    size: tuple[int, int],
    patch: int = 32,
    overlap: int | None = None,
    *,
    features: str = "metric",
    bands: int = 2,
    max_theta_deg: float = 30.0,
    channels: int = 16,
    match_channels: int | None = None,
    progress: bool | None = None,
    **options: Any,
) -> tuple[QuiltingMap, dict[str, Any]]:
    """Quilt ``model`` to ``size``; options as for :func:`quilt`.

    Parameters
    ----------
    features : str
        What the patches are matched and cut on: ``"metric"`` (default,
        :func:`~.features.metric_features`: every view and light sample weighs the same, as in
        the seam ratio) or ``"paper"`` (:func:`~.features.btf_features`, equation 1: the
        low-order light coefficients of the views within ``max_theta_deg``, the top view
        heaviest, ``bands`` bands). The metric features give lower seam ratios: the seam
        ratio weighs every view and light alike, the paper's features see the near-top views
        and the low orders only.
    channels : int
        Principal axes kept, for either kind: the cut is priced on all of them.
    match_channels : int, optional
        The leading axes the patch search matches on (default: 8 of the metric features, all
        of the paper's): the leading axes decide the match, the rest only the cut.

    Returns the map and a report: features used and seconds taken by each step.
    """
    if features not in FEATURES:
        raise BtfquiltError(f"expected one of {FEATURES}, got {features!r}", field="features")
    t0 = time.perf_counter()
    if features == "metric":
        feats = metric_features(model, channels=channels)
    else:
        feats = btf_features(model, bands=bands, max_theta_deg=max_theta_deg, channels=channels)
    t1 = time.perf_counter()
    full = feats.features
    n = match_channels
    if n is None:
        n = min(MATCH_CHANNELS, full.shape[-1]) if features == "metric" else full.shape[-1]
    if not 1 <= n <= full.shape[-1]:
        raise BtfquiltError(f"expected 1 to {full.shape[-1]}, got {n}", field="match_channels")
    if options.get("cut_features") is None and n < full.shape[-1]:
        options["cut_features"] = full  # the cut on every axis
    qm = quilt(
        np.ascontiguousarray(full[..., :n]),
        size,
        patch,
        overlap,
        identity=np.asarray(model.coefficients),
        progress=progress,
        **options,
    )
    t2 = time.perf_counter()
    described = {"kind": features, **feats.describe(), "match_channels": n}
    qm.meta["features"] = described
    report = {
        "features": described,
        "seconds_features": round(t1 - t0, 4),
        "seconds_quilt": round(t2 - t1, 4),
        "seconds": round(t2 - t0, 4),
    }
    return qm, report


#: The seam ratio of a BTF is measured on this many of its view samples and as many of its light
#: samples (all of a table that has fewer), spread evenly through each table
#: (:func:`seam_samples`): 16 x 16 of UBO2003's 81 x 81 pairs, a 64 x 64 sample in a fraction
#: of a second.
SEAM_SAMPLES = 16


def seam_samples(count: int, samples: int | None = SEAM_SAMPLES) -> NDArray[np.intp]:
    """Which of ``count`` direction samples the seam ratio is measured on: ``samples`` of them
    evenly spread through the table, the first and the last included (every one for None)."""
    if samples is None or samples >= count:
        return np.arange(count)
    if samples < 1:
        raise BtfquiltError(f"expected at least 1 sample, got {samples}", field="samples")
    return np.unique(np.linspace(0, count - 1, samples).round().astype(np.intp))


def reconstructed_samples(
    model: CompressedBTF, samples: int | None = SEAM_SAMPLES, *, progress: bool | None = False
) -> Iterator[NDArray[np.float32]]:
    """``model``'s view/light samples reconstructed, view by view (``samples`` of the views and
    of the lights, as :func:`seam_samples` picks them; None: all): blocks of (H, W, 3 L'),
    what the seam ratio is measured on. ``progress``: a bar over the views (None: on a
    terminal)."""
    h, w = model.size
    lights = model.lights
    chosen = seam_samples(len(lights), samples)
    if len(chosen) < len(lights):
        lights = DirectionSet(f"{lights.name}[{len(chosen)}]", lights.vectors[chosen])
    views = seam_samples(len(model.views), samples)
    for v in progress_bar(views, desc="seam ratio", unit="view", enabled=progress):
        img = model.reconstruct_view(int(v), lights)  # (L', H, W, 3)
        yield img.transpose(1, 2, 0, 3).reshape(h, w, -1)


@single_threaded  # many small products, each waiting for a thread team on a busy machine
def btf_seam_ratio(
    model: CompressedBTF, qm: QuiltingMap, samples: int | None = SEAM_SAMPLES
) -> float:
    """The seam ratio over the reconstructed view/light samples (``samples`` of each, as
    :func:`seam_samples` picks them; None: all)."""
    return seam_ratio(qm, reconstructed_samples(model, samples))


@single_threaded
def btf_seam_ratio_against_random(
    model: CompressedBTF,
    qm: QuiltingMap,
    samples: int | None = SEAM_SAMPLES,
    *,
    progress: bool | None = False,
) -> tuple[float, float]:
    """The seam ratio of ``qm`` and that of random tiling of its grid
    (:func:`~.quilt.seam_ratio_against_random`) over the reconstructed view/light samples, as
    :func:`btf_seam_ratio` measures it; ``progress``: a bar (None: on a terminal)."""
    return seam_ratio_against_random(qm, reconstructed_samples(model, samples, progress=progress))


def render_pair(
    model: CompressedBTF, view: tuple[float, float], light: tuple[float, float]
) -> NDArray[np.float32]:
    """The sample (Hs, Ws, 3) at one view and light direction, given as (theta, phi) degrees."""
    h, w = model.size
    rows, cols = np.divmod(np.arange(h * w), w)
    vd = np.broadcast_to(from_theta_phi(*np.radians(view)), (h * w, 3))
    ld = np.broadcast_to(from_theta_phi(*np.radians(light)), (h * w, 3))
    return model.evaluate(rows, cols, vd, ld).reshape(h, w, 3)


def preview(
    model: CompressedBTF,
    qm: QuiltingMap,
    pairs: Sequence[Any] = PREVIEW_PAIRS,
    random_seed: int = 0,
) -> Image.Image:
    """Rows: the synthesized texture, the same with its seams, random tiling of the same sample
    (no matching, no cut); columns: view/light pairs. One exposure for all."""
    from PIL import Image, ImageDraw, ImageFont  # only where a preview is drawn

    from .image import SEAM_COLOUR

    samples = [render_pair(model, v, li) for _, v, li in pairs]
    exposure = 0.9 / max(
        float(np.percentile(np.concatenate([s.ravel() for s in samples]), 99.5)), 1e-6
    )
    baseline = random_tiling(
        qm.sample_shape, qm.size, qm.meta["patch"], qm.meta["overlap"], random_seed
    )
    seams = qm.seam_mask()
    h, w = qm.size
    cell_w = max(w, 160)
    top, left, gap = 26, 150, 6
    sheet = Image.new(
        "RGB", (left + len(pairs) * (cell_w + gap), top + 3 * (h + gap)), (24, 24, 24)
    )
    draw = ImageDraw.Draw(sheet)
    font = ImageFont.load_default(size=13)
    for r, label in enumerate(("synthesized", "seams (cut paths)", "random tiling")):
        draw.text((8, top + r * (h + gap) + h // 2 - 8), label, fill=(230, 230, 230), font=font)
    for c, ((label, _, _), s) in enumerate(zip(pairs, samples, strict=True)):
        x = left + c * (cell_w + gap)
        draw.text((x, 6), label, fill=(230, 230, 230), font=font)
        out = to_uint8(qm.apply(s), exposure)
        drawn = out.copy()
        drawn[seams] = SEAM_COLOUR
        for r, img in enumerate((out, drawn, to_uint8(baseline.apply(s), exposure))):
            sheet.paste(Image.fromarray(img), (x, top + r * (h + gap)))
    return sheet
