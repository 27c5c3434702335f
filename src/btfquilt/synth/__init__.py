"""Synthesis: image quilting on feature images, stored as a Quilting Map (an index image into
the sample)."""

from .cut import cut_mask, seam_cut_mask, vertical_cut
from .features import btf_features, metric_features
from .quilt import RULES, quilt
from .quilting_map import QuiltingMap, sample_hash
from .search import PatchSearch

__all__ = [
    "RULES",
    "PatchSearch",
    "QuiltingMap",
    "btf_features",
    "cut_mask",
    "metric_features",
    "quilt",
    "sample_hash",
    "seam_cut_mask",
    "vertical_cut",
]
