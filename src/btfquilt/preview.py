"""Contact sheets: a BTF as a grid of images, rows of views and columns of lights, labelled.

Views run down the rows from the top view to grazing (at phi = 0); lights run along the columns
from overhead to grazing at phi = 180 (so the diagonal is the mirror configuration, where
highlights and iridescent colours show), then grazing from two other sides (cast shadows).
Below the grid, a few single images enlarged. One exposure for the whole sheet, so brightness
compares across cells.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path

import numpy as np
from PIL import Image, ImageDraw, ImageFont

from ._png import save_png
from .btf import BTF
from .color import to_uint8
from .directions import DirectionSet, from_theta_phi

__all__ = ["contact_sheet", "save_contact_sheet"]

RINGS = (0, 15, 30, 45, 60, 75)
EXTRA_LIGHTS = ((75, 0), (75, 90))
BACKGROUND = (24, 24, 24)
INK = (230, 230, 230)
DIM = (150, 150, 150)


def _pick(dirs: DirectionSet, wanted: Sequence[tuple[float, float]]) -> list[int]:
    """Nearest set directions to (theta, phi) degree pairs, without repeats, in order."""
    idx = dirs.nearest(from_theta_phi(*np.radians(np.array(wanted, dtype=float)).T))
    return list(dict.fromkeys(int(i) for i in idx))


def _label(d: DirectionSet, i: int) -> str:
    return f"{np.degrees(d.theta[i]):.0f}°/{np.degrees(d.phi[i]):.0f}°"


def _font(size: int) -> ImageFont.FreeTypeFont | ImageFont.ImageFont:
    return ImageFont.load_default(size=size)


def _resize(img: Image.Image, edge: int) -> Image.Image:
    """Scale to ``edge`` pixels wide: nearest by an integer factor (crisp texels), else Lanczos."""
    w, h = img.size
    if edge >= w and edge % w == 0:
        return img.resize((edge, edge * h // w), Image.Resampling.NEAREST)
    return img.resize((edge, round(edge * h / w)), Image.Resampling.LANCZOS)


def contact_sheet(btf: BTF, cell: int | None = None, exposure: float | None = None) -> Image.Image:
    """The contact sheet of ``btf`` as an RGB image.

    Parameters
    ----------
    btf : BTF
        In memory or lazy; only the images shown are read.
    cell : int, optional
        Edge of one grid cell in pixels (default: about 128).
    exposure : float, optional
        Multiplier of the linear values (default: the 99.5th percentile of the shown values
        maps to 0.9).
    """
    views = _pick(btf.views, [(t, 0) for t in RINGS])
    lights = _pick(btf.lights, [(t, 180) for t in RINGS] + list(EXTRA_LIGHTS))
    grid = {(v, li): btf.read(v, li) for v in views for li in lights}
    singles = [
        ("overhead light", (0, 0), (0, 0)),
        ("grazing light: shadows", (0, 0), (75, 0)),
        ("60° view: parallax, masking", (60, 0), (45, 180)),
        ("45° mirror: highlight", (45, 0), (45, 180)),
    ]
    enlarged = []
    for text, vd, ld in singles:
        v, li = _pick(btf.views, [vd])[0], _pick(btf.lights, [ld])[0]
        img = grid.get((v, li))
        enlarged.append((text, v, li, btf.read(v, li) if img is None else img))
    if exposure is None:
        shown = np.concatenate([g.reshape(-1, 3) for g in grid.values()])
        exposure = 0.9 / max(float(np.percentile(shown.max(axis=1), 99.5)), 1e-6)

    h, w = btf.size
    cell = cell or (max(1, 128 // w) * w if w <= 128 else 128)
    gap, left, top = 4, 78, 66
    cell_h = round(cell * h / w)
    big = max(2 * cell + gap, 224)
    width = max(left + len(lights) * (cell + gap), left + 2 * (big + gap))
    n_big = (width - left) // (big + gap)
    rows_big = -(-len(enlarged) // n_big)
    big_h = round(big * h / w)
    height = top + len(views) * (cell_h + gap) + 40 + rows_big * (big_h + 40)
    sheet = Image.new("RGB", (width, height), BACKGROUND)
    draw = ImageDraw.Draw(sheet)
    f13, f16 = _font(13), _font(16)
    draw.text(
        (8, 6),
        f"{btf.name}  ·  {btf.shape[2]}x{btf.shape[3]} texels  ·  {len(btf.views)} "
        f"views x {len(btf.lights)} lights ({btf.views.name})",
        fill=INK,
        font=f16,
    )
    draw.text((8, 30), "rows: view theta/phi    columns: light theta/phi", fill=DIM, font=f13)
    for c, li in enumerate(lights):
        draw.text(
            (left + c * (cell + gap) + 4, top - 18), _label(btf.lights, li), fill=INK, font=f13
        )
    for r, v in enumerate(views):
        y = top + r * (cell_h + gap)
        draw.text((8, y + cell_h // 2 - 8), _label(btf.views, v), fill=INK, font=f13)
        for c, li in enumerate(lights):
            tile = Image.fromarray(to_uint8(grid[(v, li)], exposure))
            sheet.paste(_resize(tile, cell), (left + c * (cell + gap), y))
    y0 = top + len(views) * (cell_h + gap) + 16
    for k, (text, v, li, img) in enumerate(enlarged):
        x = left + (k % n_big) * (big + gap)
        y = y0 + (k // n_big) * (big_h + 40)
        draw.text((x, y), text, fill=INK, font=f13)
        draw.text(
            (x, y + 16),
            f"view {_label(btf.views, v)}, light {_label(btf.lights, li)}",
            fill=DIM,
            font=f13,
        )
        sheet.paste(_resize(Image.fromarray(to_uint8(img, exposure)), big), (x, y + 34))
    return sheet


def save_contact_sheet(
    btf: BTF, path: str | os.PathLike[str], *, force: bool = False, cell: int | None = None
) -> Path:
    """Write the contact sheet of ``btf`` as a PNG, atomically."""
    return save_png(contact_sheet(btf, cell=cell), path, force)
