"""PEP 517 build backend of ccbf-manip: setuptools, plus the compiled Coal reader.

``pyproject.toml`` names this module as its build backend (``backend-path``). It is
setuptools' own backend; its only addition is :class:`BuildExt`, which compiles the top-level
module ``ccbf_manip_native`` (``coal_reader.cpp``, next to this file) against the headers and
libraries of the libpinocchio, libcoal, cmeel-boost and cmeel-eigen wheels installed in the
build environment (``[build-system] requires``). They all unpack into one ``cmeel.prefix``
directory of site-packages.

The extension is optional: without a C++ compiler, or when those wheels are missing, the
build prints why and installs the package without it, and
:mod:`ccbf_manip.terms.coal_results` reads Coal's results through the Python bindings
(same results, ~3–4 µs more per queried pair).
"""

from __future__ import annotations

import sys
from importlib import metadata
from pathlib import Path

from setuptools import build_meta as _setuptools
from setuptools.build_meta import *  # noqa: F403  (the PEP 517 hooks)
from setuptools.command.build_ext import build_ext

__all__ = [*_setuptools.__all__, "BuildExt"]

#: the compile definitions of the pinocchio::pinocchio_collision and coal::coal CMake targets
#: (cmeel.prefix/lib/cmake/{pinocchio,coal}/*Targets.cmake): they fix the layout of
#: GeometryData and of Coal's result types, which must match the installed libraries
DEFINES = [
    ("PINOCCHIO_ENABLE_TEMPLATE_INSTANTIATION", None),
    ("PINOCCHIO_WITH_COLLISION", None),
    ("PINOCCHIO_WITH_HPP_FCL", None),
    ("BOOST_MPL_LIMIT_LIST_SIZE", "30"),
    ("BOOST_MPL_LIMIT_VECTOR_SIZE", "30"),
    ("BOOST_MPL_CFG_NO_PREPROCESSED_HEADERS", None),
    ("BOOST_FUSION_INVOKE_MAX_ARITY", "12"),
    ("COAL_BACKWARD_COMPATIBILITY_WITH_HPP_FCL", None),
    ("COAL_HAS_OCTOMAP", None),
    ("COAL_HAVE_OCTOMAP", None),
]


def cmeel_prefix() -> Path | None:
    """The ``cmeel.prefix`` directory holding libpinocchio's headers, or None."""
    try:
        prefix = Path(str(metadata.distribution("libpinocchio").locate_file("cmeel.prefix")))
    except metadata.PackageNotFoundError:
        return None
    return prefix if (prefix / "include" / "pinocchio").is_dir() else None


class BuildExt(build_ext):
    """build_ext that points the Coal reader at the cmeel prefix (or skips it, saying why)."""

    def build_extensions(self) -> None:
        prefix = cmeel_prefix()
        eigen = prefix / "include" / "eigen3" if prefix is not None else None
        if prefix is None or eigen is None or not eigen.is_dir():
            print(
                "ccbf-manip: libpinocchio / cmeel-eigen headers not found in the build environment; "
                "installing without the compiled Coal reader (Coal results are read through the "
                "Python bindings instead)",
                file=sys.stderr,
            )
            self.extensions.clear()
            return
        python_lib = f"boost_python{sys.version_info.major}{sys.version_info.minor}"
        for ext in self.extensions:
            ext.include_dirs += [str(prefix / "include"), str(eigen)]
            ext.library_dirs += [str(prefix / "lib")]
            ext.libraries += ["pinocchio_collision", "pinocchio_default", "coal", python_lib]
            ext.define_macros += DEFINES
            ext.extra_compile_args += ["-std=c++17", "-O3", "-g0", "-Wno-deprecated-declarations"]
            # installed in site-packages next to cmeel.prefix; `import pinocchio` (always first)
            # has loaded these libraries already, which also serves editable installs
            ext.extra_link_args += ["-s", "-Wl,-rpath,$ORIGIN/cmeel.prefix/lib"]
        super().build_extensions()
