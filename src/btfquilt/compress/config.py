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
"""

from __future__ import annotations

import dataclasses
from dataclasses import asdict, dataclass, replace
from typing import Any

from ..errors import BtfquiltError
from .basis import Basis
from .fit import DEFAULT_REGULARIZATION
from .quantize import QUANTIZATIONS

__all__ = ["PRESETS", "TRANSFERS", "CompressionConfig", "preset"]

TRANSFERS = ("linear", "srgb")
STAGES = ("none", "pca")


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
    # View weights cost the texel PCA few components: 16 measured 1.4 to 3.5 dB lower at 130:1
    # on the built-in materials (weave, whose highlights move across views, the most), for 5 s
    # less of 17. 48 measured weave 33.78 -> 34.22 dB (beetle, pebbles, leather within 0.05 dB)
    # but beetle's held-out lights 25.50 -> 25.21 dB, for 1.8-1.9x the dense input's memory
    # (40: 1.67-1.71x) and 1-2 s more (16-19 s at 40, shared machine).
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
            f"unknown preset {name!r}; expected one of {sorted(PRESETS)}", field="preset"
        ) from None
