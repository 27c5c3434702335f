"""The settings of image quilting: what decides a Quilting Map, checked in one place."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import BtfquiltError
from .cut import CUT_COSTS

__all__ = [
    "CANDIDATES",
    "CUT_JUMP",
    "IMAGE_MARGIN",
    "IMAGE_OVERLAP_FRACTION",
    "IMAGE_SSD_WEIGHT",
    "IMAGE_USAGE_WEIGHT",
    "MAX_INDEX",
    "OVERLAP_FRACTIONS",
    "RULES",
    "QuiltOptions",
    "default_overlap",
    "image_overlap",
    "overlap_choices",
]

RULES = ("seam", "paper", "efros-freeman")
CANDIDATES = 16  # short list of the rule "seam"
#: The defaults of plain images (:func:`~.image.quilt_image`), chosen on the local fidelity
#: and tone of benchmarks/bench_quality.py: Efros and Freeman's overlap (a sixth of the patch),
#: the match's SSD and the sample's use priced beside the seam. BTFs keep the seam alone, which
#: their seam ratio measures.
IMAGE_OVERLAP_FRACTION = 1 / 6
IMAGE_SSD_WEIGHT = 0.15
IMAGE_USAGE_WEIGHT = 0.2
#: Plain images quilt no margin: there the first row and column continue the sample verbatim,
#: which the local fidelity favours.
IMAGE_MARGIN = False
CUT_JUMP = 0  # the seam cut moves freely from row to row
#: Overlaps the automatic choice tries, as fractions of the patch, narrowest (cheapest) first.
OVERLAP_FRACTIONS = (1 / 3, 1 / 2, 5 / 8, 3 / 4)
MAX_INDEX = 65535  # uint16 indices


def overlap_choices(patch: int) -> list[int]:
    """The overlaps :data:`OVERLAP_FRACTIONS` of ``patch``, distinct, narrowest first."""
    out: list[int] = []
    for fraction in OVERLAP_FRACTIONS:
        overlap = max(1, min(patch - 1, round(patch * fraction)))
        if not out or overlap > out[-1]:
            out.append(overlap)
    return out


def image_overlap(patch: int) -> int:
    """The overlap of plain images: :data:`IMAGE_OVERLAP_FRACTION` of ``patch``, at least 1."""
    return max(1, min(patch - 1, round(patch * IMAGE_OVERLAP_FRACTION)))


def default_overlap(patch: int) -> int:
    """The narrowest overlap of ``patch``-texel patches: a third of them."""
    return overlap_choices(patch)[0]


@dataclass(frozen=True, kw_only=True)
class QuiltOptions:
    """How :func:`~.quilt.quilt` makes a map; each is recorded in the map's ``meta``.

    The defaults give the lowest seam ratios on the built-in materials
    (``benchmarks/bench_synth.py``);
    ``overlap=round(patch / 6), rule="paper", cut_cost="overlap", cut_jump=1, margin=False``
    is the paper's method. Checked on construction; :meth:`check_fits` checks them against a
    sample and an output size.

    Parameters
    ----------
    patch, overlap : int
        Patch edge and overlap in texels. By default the overlap is chosen as the map is made: the
        narrowest of :data:`OVERLAP_FRACTIONS` of the patch (a third: twice Efros and Freeman's
        patch / 6) whose first rows of patches (:data:`~.quilt.TRIAL_PATCHES` of them) join
        within a seam ratio of :data:`~.quilt.TRIAL_SEAM_RATIO` on the cut features; else those
        rows are placed again with the next (when none passes, the widest is kept: first rows are
        too few to rank overlaps that all fail); the map's ``overlap_trials`` lists them. How
        wide an overlap must be depends on the material: the cut needs room to go around its
        elements, and a wider overlap costs more patches.
    rule : str
        How a patch is chosen among the candidates: ``"seam"`` (default) cuts the
        ``candidates`` best matches (by the SSD of equation 1) and places the one whose cut
        joins the least different texels (the ``cut_cost="seam"`` price, on the cut features);
        ``"paper"`` draws one at random among those within the tolerance p of equation (2) (the
        best when none is); ``"efros-freeman"`` among those within 1 + ``tolerance`` of the
        best. ``"seam"`` prices what shows; ``"paper"``'s p = 0.1 accepts hardly any candidate
        but the best.
    candidates : int
        Short list of the rule ``"seam"``: fewer find worse seams, more cost pricing for little
        gain. It is not pruned to the matches near the best SSD: the cheapest seam is often not
        among the closest matches.
    ssd_weight : float
        Rule ``"seam"``: a candidate's price is its seam's plus this times the SSD of its match
        (equation 1 over the overlap). 0 (default): the seam alone, what the seam ratio
        measures; above 0, how well the whole overlap agrees counts too, which keeps the
        output's neighbourhoods closer to the sample's (the local fidelity of
        ``benchmarks/bench_quality.py``; plain images default to :data:`IMAGE_SSD_WEIGHT`).
    usage_weight : float
        Rule ``"seam"``: a candidate's price is also multiplied by 1 + this times how much of
        its sample window the patches placed before it took, relative to uniform use (1 on
        average). 0 (default): off; above 0 the patches spread over the sample, so the output
        keeps the sample's tones instead of drifting to the parts that match most easily
        (plain images default to :data:`IMAGE_USAGE_WEIGHT`).
    p : float
        Tolerance of equation (2) (rule ``"paper"``).
    tolerance : float
        Tolerance of the rule ``"efros-freeman"``.
    seed : int
        Seeds the random choices; the same seed gives the same map, byte for byte.
    tileable : bool
        Make a toroidal map whose edges match each other.
    sample_wraps : bool
        The sample is periodic (as the built-in materials are): patches may be taken across its
        edges, so every texel can start one. Off by default: the sample's own continuation
        then matches every overlap perfectly, and the map becomes the sample tiled, seamless
        but repeating with the sample's period (with the continuation excluded, shifted
        copies of it take its place; excluding those too, the seam ratio is no better than
        without wrapping).
    cut : bool
        Join patches along a minimum-cost boundary cut (else the new patch covers the overlap).
    cut_cost : str
        What a cut costs: ``"seam"`` (default) the squared feature differences of the pairs of
        texels it joins, which is what the seam ratio measures; ``"overlap"`` the overlap error
        e of equation (3) at the texels either side (Kwatra et al. 2003's form of the paper's
        cut). ``"seam"`` prices exactly what shows, so its seams are smoother.
    cut_jump : int
        How many texels a seam cut may move from one row to the next: 1 as in equation (4),
        0 (default) any number (the texels it moves across are priced too): the cut follows
        the material more closely, at the same cost.
    margin : bool
        Quilt beyond the edges (a patch beyond the top and left, a patch step beyond the bottom
        and right) and leave that out of the map, so that every texel shown comes from a patch
        matched on two sides and covered where it was matched on none (default). Without it the
        first row and column of patches are matched on one side only and mostly continue their
        one neighbour, and the last show their unmatched bottom and right: strips of repeated
        fragments along the edges. Tileable maps have no edges; plain images default to
        :data:`IMAGE_MARGIN`.

    Raises
    ------
    BtfquiltError
        Naming the field that is out of range.
    """

    patch: int = 32
    overlap: int | None = None
    rule: str = "seam"
    candidates: int = CANDIDATES
    ssd_weight: float = 0.0
    p: float = 0.1
    tolerance: float = 0.1
    seed: int = 0
    tileable: bool = False
    sample_wraps: bool = False
    cut: bool = True
    cut_cost: str = "seam"
    cut_jump: int = CUT_JUMP
    usage_weight: float = 0.0
    margin: bool = True

    def __post_init__(self) -> None:
        patch, overlap = self.patch, self.overlap
        if patch < 2:
            raise BtfquiltError(f"expected at least 2, got {patch}", field="patch")
        if overlap is not None and not 0 <= overlap < patch:
            raise BtfquiltError(
                f"expected 0 <= overlap < patch ({patch}), got {overlap}", field="overlap"
            )
        if self.p < 0 or not np.isfinite(self.p):
            raise BtfquiltError(f"expected p >= 0, got {self.p}", field="p")
        if self.rule not in RULES:
            raise BtfquiltError(f"expected one of {RULES}, got {self.rule!r}", field="rule")
        if not (0 <= self.tolerance and np.isfinite(self.tolerance)):  # NaN fails too
            raise BtfquiltError(f"expected tolerance >= 0, got {self.tolerance}", field="tolerance")
        if self.cut_cost not in CUT_COSTS:
            raise BtfquiltError(
                f"expected one of {CUT_COSTS}, got {self.cut_cost!r}", field="cut_cost"
            )
        for name in ("ssd_weight", "usage_weight"):
            weight = getattr(self, name)
            if not (0 <= weight and np.isfinite(weight)):  # NaN fails too
                raise BtfquiltError(f"expected {name} >= 0, got {weight}", field=name)
        if self.candidates < 1:
            raise BtfquiltError(f"expected at least 1, got {self.candidates}", field="candidates")
        if self.cut_jump < 0:
            raise BtfquiltError(f"expected 0 (any) or more, got {self.cut_jump}", field="cut_jump")

    def check_fits(self, sample_shape: tuple[int, int], size: tuple[int, int]) -> None:
        """Check that patches of a sample of ``sample_shape`` can make a map of ``size``.

        Raises
        ------
        BtfquiltError
            Naming the field that does not fit (``patch``, ``sample``, ``size``, ``tileable``).
        """
        hs, ws = sample_shape
        patch = self.patch
        if patch > min(hs, ws):
            raise BtfquiltError(
                f"expected 2 to {min(hs, ws)} (the sample is {hs} x {ws}), got {patch}",
                field="patch",
            )
        if max(hs, ws) > MAX_INDEX + 1:
            raise BtfquiltError(
                f"a sample of {hs} x {ws} cannot be indexed with uint16", field="sample"
            )
        h, w = size
        if not (1 <= h <= MAX_INDEX + 1 and 1 <= w <= MAX_INDEX + 1):
            raise BtfquiltError(
                f"expected 1 to {MAX_INDEX + 1} texels per side, got {h} x {w}", field="size"
            )
        overlap = default_overlap(patch) if self.overlap is None else self.overlap
        if self.tileable and (overlap < 1 or min(h, w) < 2 * (patch - overlap)):
            raise BtfquiltError(
                f"a tileable map needs an overlap and at least {2 * (patch - overlap)} texels "
                "per side",
                field="tileable",
            )
