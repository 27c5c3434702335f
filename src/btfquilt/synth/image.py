"""Plain images as a special case: a BTF with one view and one light, quilted on its pixels."""

from __future__ import annotations

import os
from typing import Any

import numpy as np
from numpy.typing import NDArray
from PIL import Image

from .._atomic import kind_of
from ..errors import BtfquiltError
from ..quilting_map import QuiltingMap
from .quilt import quilt

__all__ = ["load_image", "quilt_image", "seam_overlay"]

SEAM_COLOUR = np.array([255, 40, 40], dtype=np.uint8)


def load_image(path: str | os.PathLike[str]) -> NDArray[np.uint8]:
    """An image file as (H, W, 3) uint8 (grey images are repeated on three channels)."""
    try:
        with Image.open(path) as im:
            return np.asarray(im.convert("RGB"))
    except FileNotFoundError:
        raise BtfquiltError("no such file", path=path) from None
    except Image.DecompressionBombError:
        raise BtfquiltError(
            f"too large: more than {2 * (Image.MAX_IMAGE_PIXELS or 0)} pixels", path=path
        ) from None
    except (OSError, ValueError):
        what = kind_of(path) or ("a folder" if os.path.isdir(path) else None)
        if what is None or what.endswith(" image"):
            why = "cannot be read as an image (damaged, or not PNG, JPEG, ...)"
        else:
            why = f"{what}, expected an image (PNG, JPEG, ...)"
        raise BtfquiltError(why, path=path) from None


def quilt_image(
    image: NDArray[np.uint8],
    size: tuple[int, int],
    patch: int = 32,
    overlap: int | None = None,
    **options: Any,
) -> tuple[NDArray[np.uint8], QuiltingMap]:
    """Quilt an (H, W, 3) image to ``size``; options as for :func:`~btfquilt.synth.quilt`.

    Matching runs on the encoded values (perceptually even steps); grey images on one channel.
    """
    pixels = np.asarray(image)
    grey = bool(np.all(pixels == pixels[..., :1]))
    features = (pixels[..., :1] if grey else pixels).astype(np.float32) / 255.0
    qm = quilt(features, size, patch, overlap, identity=pixels, **options)
    return qm.apply(pixels), qm


def seam_overlay(image: NDArray[np.uint8], qm: QuiltingMap) -> NDArray[np.uint8]:
    """``image`` (the synthesized output) with the seams drawn over it."""
    out = np.array(image, copy=True)
    out[qm.seam_mask()] = SEAM_COLOUR
    return out
