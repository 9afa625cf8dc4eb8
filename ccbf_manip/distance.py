"""Compatibility module: the distance field moved to :mod:`ccbf_manip.field` and its terms
to :mod:`ccbf_manip.terms` (issue 8). Every name importable from here before still is."""

from .field import DistanceField, Evaluation, softmin
from .terms.callable import CustomTerm
from .terms.collision import COAL_FAILED as _COAL_FAILED
from .terms.collision import EPA_MIN_TOLERANCE as _EPA_MIN_TOLERANCE
from .terms.collision import _cross
from .terms.collision import support_masks as _support_masks

__all__ = ["CustomTerm", "DistanceField", "Evaluation", "softmin"]
