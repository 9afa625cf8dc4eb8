"""Compatibility module: the distance field moved to :mod:`ccbf_manip.field` and its terms
to :mod:`ccbf_manip.terms` (issue 8). Every name importable from here before still is."""

from .field import DistanceField, Evaluation, softmin
from .terms.callable import CustomTerm

__all__ = ["CustomTerm", "DistanceField", "Evaluation", "softmin"]
