"""Dynamic-metadata provider of ccbf-manip-native: the exact library pins of this build.

``coal_reader.cpp`` compiles against the headers of the libpinocchio, libcoal and cmeel-boost
wheels installed in the build environment and links their shared libraries; a different
version at run time means other class layouts. So the wheel requires exactly what it was built
against, read here from the build environment's installed distributions (the same ones CMake
finds through ``python -m cmeel cmake``):

* ``libpinocchio==V``, ``libcoal==V``: the exact versions (pin and coal follow: each pins its
  library exactly);
* ``cmeel-boost~=X.Y.0``: Boost keeps its ABI within a minor release (pin's own pin).

scikit-build-core calls :meth:`Provider.dynamic_metadata` (``[[tool.dynamic-metadata]]`` in
``pyproject.toml``) when it writes metadata, after the build requirements are installed. The
sdist marks ``Requires-Dist`` as ``Dynamic`` (:meth:`Provider.dynamic_wheel`): a wheel built
from it pins the libraries of *its* build environment.
"""

from __future__ import annotations

from collections.abc import Mapping
from importlib import metadata
from typing import Any

#: (distribution, how it is pinned): "==" exact, "~=" same minor release
PINNED = (("libpinocchio", "=="), ("libcoal", "=="), ("cmeel-boost", "~="))
#: the Python bindings the module talks to (their own exact pins select the matching release)
UNPINNED = ("pin", "coal")


def pin(name: str, how: str) -> str:
    """The requirement on ``name`` for the version installed in the build environment."""
    try:
        version = metadata.version(name)
    except metadata.PackageNotFoundError:
        raise RuntimeError(
            f"{name} is not installed in the build environment ([build-system] requires names it): "
            "cannot record which version ccbf_manip_native is built against"
        ) from None
    if how == "~=":
        major, minor = version.split(".")[:2]
        return f"{name}~={major}.{minor}.0"
    return f"{name}=={version}"


def requirements() -> list[str]:
    """The run-time requirements of the wheel being built."""
    return [*UNPINNED, *(pin(name, how) for name, how in PINNED)]


class Provider:
    """``[[tool.dynamic-metadata]]`` provider: fills ``dependencies``."""

    def dynamic_metadata(self, settings: Mapping[str, Any], project: Mapping[str, Any]) -> dict[str, Any]:
        """The ``dependencies`` field: the pins of the libraries this build compiled against."""
        if settings:
            raise RuntimeError(f"ccbf_pins takes no settings, got {sorted(settings)}")
        return {"dependencies": requirements()}

    def dynamic_wheel(self, settings: Mapping[str, Any]) -> dict[str, bool]:
        """The pins may differ between the sdist and a wheel built from it later."""
        return {"dependencies": True}
