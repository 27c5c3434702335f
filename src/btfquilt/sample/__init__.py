"""The virtual gonioreflectometer and its procedural materials (the paper's "3DCG software with a
virtual camera and a virtual light").

The names below are imported on first use, so that listing the materials does not load numba.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from .._on_first_use import names_on_first_use

if TYPE_CHECKING:
    from .gonioreflectometer import Gonioreflectometer, sample_material
    from .materials import MATERIALS, MaterialMaps, make_material

_LAZY = {
    "Gonioreflectometer": "gonioreflectometer",
    "sample_material": "gonioreflectometer",
    "MATERIALS": "materials",
    "MaterialMaps": "materials",
    "make_material": "materials",
}

__all__ = ["MATERIALS", "Gonioreflectometer", "MaterialMaps", "make_material", "sample_material"]


__getattr__ = names_on_first_use(__name__, _LAZY)
