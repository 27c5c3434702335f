"""Compression of BTFs: light SH/HSH fits (the paper's method), view and texel PCA, quantization,
the decoder, the material bundle, and the metrics that measure them.

See :mod:`.config` for the stages and presets, :mod:`.model` for the decoded model (the shaders'
math), :mod:`.bundle` for the on-disk format (``docs/format-bundle.md``).

The compression itself and its metrics (which load Zarr) are imported on first use, so that
what only reads a bundle (``synthesize``, ``render``) starts without them.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from .._on_first_use import names_on_first_use
from .basis import BASES, Basis
from .bundle import FORMAT_VERSION, load_bundle, save_bundle
from .config import PRESETS, CompressionConfig, payload_bytes, preset
from .fit import fit_matrix, fit_values
from .hsh import hsh_eval
from .model import CompressedBTF
from .pca import PCA, LocalBlocks, fit_pca
from .sh import sh_eval, sh_index

if TYPE_CHECKING:
    from .memory import compress
    from .metrics import ErrorTable, holdout_split, interpolation_errors, model_errors

_LAZY = {
    "compress": "memory",
    "ErrorTable": "metrics",
    "holdout_split": "metrics",
    "interpolation_errors": "metrics",
    "model_errors": "metrics",
}

__all__ = [
    "BASES",
    "FORMAT_VERSION",
    "PCA",
    "PRESETS",
    "Basis",
    "CompressedBTF",
    "CompressionConfig",
    "ErrorTable",
    "LocalBlocks",
    "compress",
    "fit_matrix",
    "fit_pca",
    "fit_values",
    "holdout_split",
    "hsh_eval",
    "interpolation_errors",
    "load_bundle",
    "model_errors",
    "payload_bytes",
    "preset",
    "save_bundle",
    "sh_eval",
    "sh_index",
]


__getattr__ = names_on_first_use(__name__, _LAZY)
