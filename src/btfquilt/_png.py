"""PNG outputs, written atomically (:mod:`btfquilt._atomic`)."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
from numpy.typing import NDArray
from PIL import Image

from ._atomic import atomic_file

__all__ = ["save_png"]


def save_png(
    image: NDArray[np.uint8] | Image.Image, path: str | os.PathLike[str], force: bool = False
) -> Path:
    """Write 8-bit pixels ((H, W, 3) or (H, W)) or a PIL image as a PNG file, atomically.

    An existing ``path`` is replaced only with ``force`` (:func:`~btfquilt._atomic.atomic_file`).
    """
    picture = image if isinstance(image, Image.Image) else Image.fromarray(image)
    with atomic_file(path, force) as tmp:
        picture.save(tmp, format="PNG")
    return Path(path)
