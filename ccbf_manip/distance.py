"""Deprecated import path of the distance field; import from :mod:`ccbf_manip.field` and :mod:`ccbf_manip.terms`.

Importing this module warns (:class:`DeprecationWarning`); every name it offered still works.
"""

from __future__ import annotations

import warnings

from .field import DistanceField, Evaluation, softmin
from .terms.callable import CustomTerm

warnings.warn(
    "ccbf_manip.distance is deprecated: import DistanceField, Evaluation and softmin from ccbf_manip.field, "
    "CustomTerm from ccbf_manip.terms (or all four from ccbf_manip)",
    DeprecationWarning,
    stacklevel=2,
)

__all__ = ["CustomTerm", "DistanceField", "Evaluation", "softmin"]
