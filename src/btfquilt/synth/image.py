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
from .options import IMAGE_MARGIN, IMAGE_SSD_WEIGHT, IMAGE_USAGE_WEIGHT, image_overlap
from .quilt import quilt

__all__ = ["load_image", "quilt_image", "seam_overlay"]

SEAM_COLOUR = np.array([255, 40, 40], dtype=np.uint8)


# Modes that PIL converts to RGB faithfully (8 bits a sample; palette and bilevel expanded).
_TO_RGB = {"1", "L", "P", "RGB", "CMYK", "YCbCr", "RGBX"}
# Modes with alpha, kept as a fourth channel where it is not opaque everywhere.
_TO_RGBA = {"LA", "La", "PA", "RGBA", "RGBa"}


def load_image(path: str | os.PathLike[str]) -> NDArray[np.uint8]:
    """An image file as 8-bit samples: (H, W, 3), or (H, W, 4) where its alpha is not opaque
    everywhere (grey images are repeated on three channels).

    16-bit images are scaled to 8 bits (PIL reads 16-bit grey as integers it would clip, and
    16-bit colour PNGs already as 8 bits); float images are refused, since their values carry
    no encoding the output PNG could keep (linear or not, and on what scale).
    """
    try:
        with Image.open(path) as im:
            im.load()
            mode = im.mode
            if mode in _TO_RGBA or (mode in ("P", "L", "RGB") and "transparency" in im.info):
                return _drop_opaque_alpha(np.asarray(im.convert("RGBA")))
            if mode in _TO_RGB:
                return np.asarray(im.convert("RGB"))
            if mode.startswith("I"):
                return _grey16_to_rgb(np.asarray(im), mode, path)
            if mode == "F":
                raise BtfquiltError(
                    "32-bit float samples, expected 8- or 16-bit integer samples (an image of "
                    "floats says nothing of how its values map to 0-255: convert it, e.g. to a "
                    "16-bit PNG)",
                    path=path,
                )
            return np.asarray(im.convert("RGB"))  # LAB, HSV: PIL converts or raises ValueError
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


def _drop_opaque_alpha(rgba: NDArray[np.uint8]) -> NDArray[np.uint8]:
    return rgba[..., :3] if bool(np.all(rgba[..., 3] == 255)) else rgba


def _grey16_to_rgb(
    values: NDArray[Any], mode: str, path: str | os.PathLike[str]
) -> NDArray[np.uint8]:
    """Grey integer samples (PIL's I;16 modes, or I: 16-bit PNGs in older PIL, TIFFs) as 8 bits."""
    if values.size and (int(values.min()) < 0 or int(values.max()) > 65535):
        raise BtfquiltError(
            f"integer samples from {int(values.min())} to {int(values.max())} (mode {mode}), "
            "expected 8- or 16-bit samples (0-65535)",
            path=path,
        )
    # Round to the nearest 8-bit level: 65535 -> 255 exactly, 257 * k -> k.
    grey = ((values.astype(np.uint32) * 255 + 32767) // 65535).astype(np.uint8)
    return np.repeat(grey[..., None], 3, axis=-1)


def quilt_image(
    image: NDArray[np.uint8],
    size: tuple[int, int],
    patch: int = 32,
    overlap: int | None = None,
    **options: Any,
) -> tuple[NDArray[np.uint8], QuiltingMap]:
    """Quilt an (H, W, 3) or (H, W, 4) image to ``size``; options as for
    :func:`~btfquilt.synth.quilt`.

    Matching runs on the encoded values (perceptually even steps); grey images on one channel.
    The defaults are those of plain images (:data:`~.options.IMAGE_SSD_WEIGHT`): ``overlap``
    :func:`~.options.image_overlap`, ``ssd_weight``, ``usage_weight`` and ``margin``.
    """
    pixels = np.asarray(image)
    overlap = image_overlap(patch) if overlap is None else overlap
    defaults = {
        "ssd_weight": IMAGE_SSD_WEIGHT,
        "usage_weight": IMAGE_USAGE_WEIGHT,
        "margin": IMAGE_MARGIN,
    }
    for name, value in defaults.items():
        if options.get(name) is None:
            options[name] = value
    grey = bool(np.all(pixels == pixels[..., :1]))
    # Integer samples of any depth on 0-1 (a library caller may pass 16-bit pixels).
    scale = np.iinfo(pixels.dtype).max if pixels.dtype.kind in "ui" else 1.0
    features = (pixels[..., :1] if grey else pixels).astype(np.float32) / scale
    qm = quilt(features, size, patch, overlap, identity=pixels, **options)
    return qm.apply(pixels), qm


def seam_overlay(image: NDArray[np.uint8], qm: QuiltingMap) -> NDArray[np.uint8]:
    """``image`` (the synthesized output) with the seams drawn over it."""
    out = np.array(image, copy=True)
    seams = qm.seam_mask()
    out[seams, :3] = SEAM_COLOUR
    out[seams, 3:] = 255  # drawn opaque over a transparent part too
    return out
