"""Synthesis: image quilting on feature images, stored as a Quilting Map (an index image into
the sample, :mod:`btfquilt.quilting_map`)."""

from .cut import cut_mask, seam_cut_mask, vertical_cut
from .features import btf_features, metric_features
from .options import RULES, QuiltOptions
from .quilt import quilt
from .search import PatchSearch

__all__ = [
    "RULES",
    "PatchSearch",
    "QuiltOptions",
    "btf_features",
    "cut_mask",
    "metric_features",
    "quilt",
    "seam_cut_mask",
    "vertical_cut",
]
