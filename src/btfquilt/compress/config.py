"""What to compress with: the stages, their sizes, and the named presets.

A compressed BTF is the composition of up to four stages (each but the first optional):

1. **light**: per texel, view sample and channel, the function of the light direction fitted by
   regularized least squares onto ``basis`` (SH or HSH) of ``light_order`` (K = order**2
   coefficients), in the ``transfer`` domain (``linear`` radiance, the paper's PRT-style choice,
   or ``srgb``-encoded values: the fit then minimizes the error a viewer sees);
2. **view**: the V view samples of each coefficient replaced by J < V weights of a view basis
   found by (uncentred) PCA across the view axis, shared by all texels;
3. **texel**: each texel's J x K x 3 vector replaced by M coefficients of a PCA across texels;
4. **quantization** of the per-texel arrays: ``float16``, or ``uint8`` with per-channel scale and
   offset.

Every combination decodes per pixel as ``sum_j u_j(view) sum_k y_k(light) x_t[j, k, c]`` (see
:mod:`.model`), a fixed-size loop of multiply-adds.

A config is sized for a BTF by :func:`resolve`: ``target_ratio`` becomes the texel components
whose bundle arrays (:func:`payload_bytes`) fit that ratio of the dense 8-bit input.

The compression ratio is one definition, :func:`compression_ratio` (:data:`RATIO_DEFINITION`),
behind every ratio btfquilt shows: ``compress --json``, the rate-distortion points and plot,
the demo's report and the viewer.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import asdict, dataclass, replace
from typing import Any

import numpy as np

from ..errors import BtfquiltError, did_you_mean
from .basis import Basis
from .fit import DEFAULT_REGULARIZATION
from .quantize import QUANTIZATIONS

__all__ = [
    "PRESETS",
    "RATIO_DEFINITION",
    "TRANSFERS",
    "CompressionConfig",
    "compression_ratio",
    "payload_bytes",
    "preset",
    "resolve",
    "texel_components_for_ratio",
]

TRANSFERS = ("linear", "srgb")
STAGES = ("none", "pca")
MAX_TEXEL_COMPONENTS = 4096  # CompressionConfig's bound
#: Edge of the bundle's view lookup tables (``view_lut_*``, docs/format-bundle.md): a constant
#: of the bundle format, defined here because :func:`payload_bytes` counts those tables and the
#: bundle module imports this one.
LUT_RESOLUTION = 64


@dataclass(frozen=True)
class CompressionConfig:
    """The stages of a compression and their sizes (see the module docstring).

    ``view_components`` and ``texel_components`` are ignored when their stage is ``none``;
    ``target_ratio``, when set with the texel stage, replaces ``texel_components`` by the most
    components whose bundle stays within ``dense 8-bit bytes / target_ratio``.
    """

    basis: str = "sh"
    light_order: int = 4
    regularization: float = DEFAULT_REGULARIZATION
    transfer: str = "linear"
    view_stage: str = "none"
    view_components: int = 16
    texel_stage: str = "none"
    texel_components: int = 32
    quantization: str = "float16"
    target_ratio: float | None = None
    power_iters: int = 3
    seed: int = 0

    def __post_init__(self) -> None:
        Basis(self.basis, self.light_order)  # validates both
        if self.transfer not in TRANSFERS:
            raise BtfquiltError(
                f"unknown transfer {self.transfer!r}; expected one of {TRANSFERS}", field="transfer"
            )
        for name in ("view_stage", "texel_stage"):
            if getattr(self, name) not in STAGES:
                raise BtfquiltError(
                    f"expected one of {STAGES}, got {getattr(self, name)!r}", field=name
                )
        if self.quantization not in QUANTIZATIONS:
            raise BtfquiltError(
                f"unknown quantization {self.quantization!r}; expected one of {QUANTIZATIONS}",
                field="quantization",
            )
        for name in ("view_components", "texel_components"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < 1 or v > 4096:
                raise BtfquiltError(f"expected an integer from 1 to 4096, got {v!r}", field=name)
        if self.target_ratio is not None and not (
            isinstance(self.target_ratio, int | float) and 1.0 <= self.target_ratio <= 1e6
        ):
            raise BtfquiltError(
                f"expected a ratio from 1 to 1e6, got {self.target_ratio!r}", field="target_ratio"
            )
        if not isinstance(self.power_iters, int) or not 0 <= self.power_iters <= 20:
            raise BtfquiltError(f"expected 0 to 20, got {self.power_iters!r}", field="power_iters")

    @property
    def light_basis(self) -> Basis:
        return Basis(self.basis, self.light_order)

    def as_dict(self) -> dict[str, Any]:
        return asdict(self)

    def with_(self, **changes: Any) -> CompressionConfig:
        """A copy with ``changes`` (validated); ``None`` values are ignored."""
        return replace(self, **{k: v for k, v in changes.items() if v is not None})

    def check_shape(self, n_views: int, n_lights: int, n_texels: int) -> None:
        """Refuse sizes the data cannot support, naming the field."""
        k = self.light_basis.count
        if n_lights < k:
            raise BtfquiltError(
                f"{n_lights} light directions cannot determine the {k} coefficients of "
                f"{self.basis} order {self.light_order} (underdetermined fit); lower the light "
                f"order to at most {int(n_lights**0.5)}",
                field="light_order",
            )
        if self.view_stage == "pca" and self.view_components > n_views:
            raise BtfquiltError(
                f"expected at most {n_views} view components (the number of view samples), got "
                f"{self.view_components}",
                field="view_components",
            )
        if self.texel_stage == "pca":
            j = self.view_components if self.view_stage == "pca" else n_views
            limit = min(n_texels, j * k * 3)
            if self.texel_components > limit:
                raise BtfquiltError(
                    f"expected at most {limit} texel components (min of texels and the "
                    f"{j * k * 3} dimensions per texel), got {self.texel_components}",
                    field="texel_components",
                )


_BALANCED = CompressionConfig(
    basis="hsh",
    light_order=6,
    transfer="srgb",
    view_stage="pca",
    # View weights cost the texel PCA few components and pay most where highlights move across
    # views; past 40 they gain little for more memory and time.
    view_components=40,
    texel_stage="pca",
    quantization="uint8",
    target_ratio=130.0,  # the paper's own budget, 1 GB to 10 MB at 8 bits per sample
)

PRESETS: dict[str, CompressionConfig] = {
    # The paper: light SH of order 4 (16 coefficients) per texel, view sample and channel, in
    # linear radiance (PRT style), stored as half floats.
    "paper": CompressionConfig(basis="sh", light_order=4, transfer="linear"),
    "balanced": _BALANCED,
    "small": dataclasses.replace(_BALANCED, view_components=32, target_ratio=300.0),
}


def preset(name: str) -> CompressionConfig:
    """The named preset (``paper``, ``balanced``, ``small``)."""
    try:
        return PRESETS[name]
    except KeyError:
        raise BtfquiltError(
            f"unknown preset {name!r}; expected one of {sorted(PRESETS)}"
            + did_you_mean(name, PRESETS),
            field="preset",
        ) from None


# -- sizing a config for a BTF -------------------------------------------------------------------
def _pad4(n: int) -> int:
    return -(-n // 4) * 4


def payload_bytes(config: CompressionConfig, shape: Sequence[int]) -> int:
    """Bytes of the arrays of a bundle for a BTF of ``shape`` (V, L, H, W, 3) (the manifest,
    a few kB, not counted)."""
    v, _, h, w = shape[:4]
    k = config.light_basis.count
    j = config.view_components if config.view_stage == "pca" else v
    d = j * k * 3
    c = config.texel_components if config.texel_stage == "pca" else d
    per = 1 if config.quantization == "uint8" else 2
    total = h * w * _pad4(c) * per + 2 * _pad4(c) * 4
    if config.view_stage == "pca":
        total += v * j * 2
    if config.texel_stage == "pca":
        total += (c + 1) * j * k * 4 * 2
    return total + LUT_RESOLUTION * LUT_RESOLUTION * 4 * (2 + 2)


#: What a compression ratio means, stated wherever one is shown.
RATIO_DEFINITION = (
    "dense 8-bit bytes (views x lights x rows x cols x 3 channels, one byte each) : payload "
    "bytes (the bundle's arrays, not its manifest or a Quilting Map)"
)


def compression_ratio(shape: Sequence[int], payload: int) -> float:
    """The compression ratio of a BTF of ``shape`` (V, L, H, W, 3) held in ``payload`` bytes
    (:data:`RATIO_DEFINITION`; of a bundle, :func:`payload_bytes`), to 2 decimals.

    >>> compression_ratio((81, 81, 64, 64, 3), 600_000)
    134.37
    """
    return round(math.prod(int(n) for n in shape) / max(int(payload), 1), 2)


def texel_components_for_ratio(
    config: CompressionConfig, shape: Sequence[int], ratio: float
) -> int:
    """The most texel components M whose payload is at most ``dense 8-bit bytes / ratio``
    (at least 1, at most the texels, the vector size or :data:`MAX_TEXEL_COMPONENTS`)."""
    dense = int(np.prod(shape))
    budget = dense / ratio
    v, _, h, w = shape[:4]
    k = config.light_basis.count
    j = config.view_components if config.view_stage == "pca" else v
    lo, hi = 1, min(h * w, j * k * 3, MAX_TEXEL_COMPONENTS)
    while lo < hi:
        mid = (lo + hi + 1) // 2
        cfg = config.with_(texel_stage="pca", texel_components=mid)
        if payload_bytes(cfg, shape) <= budget:
            lo = mid
        else:
            hi = mid - 1
    return lo


def resolve(config: CompressionConfig, shape: Sequence[int]) -> CompressionConfig:
    """``config`` with ``texel_components`` set from ``target_ratio`` (when both apply)."""
    if config.texel_stage != "pca" or config.target_ratio is None:
        return config
    m = texel_components_for_ratio(config, shape, config.target_ratio)
    return config.with_(texel_components=m)
