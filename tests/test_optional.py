"""Optional dependencies (``ccbf_manip._optional``): a missing one names the extra that installs it."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

import ccbf_manip
from ccbf_manip._optional import MissingExtraError, require


def _run(code: str, tmp_path: Path) -> subprocess.CompletedProcess:
    """``code`` in a fresh interpreter, importing the same ccbf_manip as this process."""
    parent = str(Path(ccbf_manip.__file__).resolve().parents[1])
    env = dict(os.environ, PYTHONPATH=parent + os.pathsep + os.environ.get("PYTHONPATH", ""))
    return subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=120, cwd=tmp_path, env=env
    )


def test_a_present_module_is_returned():
    import numpy

    assert require("numpy", extra="plots", needed_by="x") is numpy


def test_a_missing_module_names_the_extra():
    with pytest.raises(MissingExtraError, match=r"the thing needs no_such_pkg_ccbf, which is not installed: "
                       r"pip install 'ccbf-manip\[viewer\]'") as exc:  # fmt: skip
        require("no_such_pkg_ccbf.sub", extra="viewer", needed_by="the thing")
    assert isinstance(exc.value, ImportError) and exc.value.name == "no_such_pkg_ccbf"


def test_a_broken_dependency_of_the_module_is_not_translated(tmp_path, monkeypatch):
    (tmp_path / "ccbf_broken_pkg.py").write_text("import ccbf_missing_inner\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    with pytest.raises(ModuleNotFoundError) as exc:
        require("ccbf_broken_pkg", extra="viewer", needed_by="x")
    assert not isinstance(exc.value, MissingExtraError) and exc.value.name == "ccbf_missing_inner"


@pytest.mark.parametrize(
    ("blocked", "module", "extra"),
    [
        ("meshcat", "import ccbf_manip.viewer", "viewer"),
        ("matplotlib", "import ccbf_manip.plots", "plots"),
        ("ompl", "from ccbf_manip.escape.oracle import plan; plan(None, time_limit=1)", "escape"),
    ],
)
def test_the_application_modules_name_their_extra(blocked, module, extra, tmp_path):
    """The real modules, in a fresh interpreter where ``blocked`` cannot be imported."""
    code = f"import sys\nsys.modules[{blocked!r}] = None\n{module}\n"
    proc = _run(code, tmp_path)
    assert proc.returncode != 0
    assert "MissingExtraError" in proc.stderr and f"pip install 'ccbf-manip[{extra}]'" in proc.stderr, proc.stderr


def test_the_core_imports_without_the_application_packages(tmp_path):
    code = (
        "import sys\n"
        "for m in ('meshcat', 'matplotlib', 'ompl', 'distributed', 'dask'):\n    sys.modules[m] = None\n"
        "import ccbf_manip as cm\n"
        "robot = cm.load_robot('planar_4dof')\n"
        "field = cm.DistanceField(robot, cm.Scene([cm.Sphere('s', 0.1, pose=[1.0, 0.5, 0.0])]))\n"
        "u, info = cm.CCBFController(field, velocity_limit=1.0).filter(robot.q0, [0.1] * robot.nv)\n"
        "print(info.status)\n"
    )
    proc = _run(code, tmp_path)
    assert proc.returncode == 0, proc.stderr
