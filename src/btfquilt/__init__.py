"""btfquilt: make, compress, synthesize and render bidirectional texture functions (BTFs).

The stages, each a subpackage that knows only the ones before it::

    directions -> btf (dense container, Zarr store) -> sample (virtual gonioreflectometer)

The names below are imported on first use, so that ``btfquilt --help`` does not load Zarr.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from ._on_first_use import names_on_first_use
from .errors import BtfquiltError

if TYPE_CHECKING:
    from .btf import BTF, BTFWriter, open_btf
    from .directions import DirectionSet, direction_set

__version__ = "0.1.0"

_LAZY = {
    "BTF": "btf",
    "BTFWriter": "btf",
    "open_btf": "btf",
    "DirectionSet": "directions",
    "direction_set": "directions",
}

__all__ = [
    "BTF",
    "BTFWriter",
    "BtfquiltError",
    "DirectionSet",
    "__version__",
    "direction_set",
    "open_btf",
]


__getattr__ = names_on_first_use(__name__, _LAZY)
