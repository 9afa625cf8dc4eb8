"""After a NON-editable install (CI: ``pip install ".[test]"``) our robots/ files ship as
package data: load them by name from a directory that is not the source tree.

Skipped (with the reason) when ccbf-manip is not installed in this interpreter, or is
installed editable (then the files are the repo's and nothing is being tested).
"""

from __future__ import annotations

import importlib.metadata
import json
import os
import site
import subprocess
import sys
import sysconfig
from pathlib import Path

import pytest

DIST = "ccbf-manip"
NAMES = ("planar_4dof", "point_2d", "drones5")


def _site_dirs() -> list[str]:
    dirs = [sysconfig.get_paths()["purelib"], sysconfig.get_paths()["platlib"]]
    try:
        dirs += site.getsitepackages()
    except AttributeError:  # some virtualenv flavours
        pass
    return list(dict.fromkeys(d for d in dirs if Path(d).is_dir()))


def _installed_location() -> Path:
    """site-packages directory holding the non-editable install, or pytest.skip.

    Only site-packages is searched: the source tree may hold a ccbf_manip.egg-info
    (setuptools' in-tree build), which a plain distribution() lookup would find first.
    """
    dists = [d for d in importlib.metadata.distributions(name=DIST, path=_site_dirs())]
    if not dists:
        pytest.skip(
            f"{DIST} is not installed in the site-packages of {sys.executable} "
            "(CI installs it non-editable with `pip install .[test]`)"
        )
    dist = dists[0]
    direct = dist.read_text("direct_url.json")
    if direct:
        info = json.loads(direct)
        if info.get("dir_info", {}).get("editable", False):
            pytest.skip(
                f"{DIST} is installed editable ({info.get('url')}): the package-data check needs `pip install .`"
            )
    files = [str(f) for f in (dist.files or [])]
    if not any(f.startswith("ccbf_manip/") and f.endswith(".py") for f in files):
        pytest.skip(f"{DIST} in site-packages does not contain the ccbf_manip package (editable/path install)")
    return Path(str(dist.locate_file(""))).resolve()


def test_robots_load_from_site_packages(tmp_path):
    site = _installed_location()
    code = f"""
import json
import ccbf_manip
from ccbf_manip import load_robot, registry
out = {{"module": ccbf_manip.__file__, "robots_dir": str(registry.own_robots_dir()), "robots": {{}}}}
for name in {NAMES!r}:
    r = load_robot(name)
    out["robots"][name] = {{"urdf": r.urdf_path, "nq": r.nq}}
print(json.dumps(out))
"""
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "PYTHONSAFEPATH")}
    proc = subprocess.run(
        [sys.executable, "-c", code], cwd=tmp_path, env=env, capture_output=True, text=True, timeout=120
    )
    assert proc.returncode == 0, proc.stderr
    out = json.loads(proc.stdout.strip().splitlines()[-1])

    def inside(path: str) -> bool:
        return Path(path).resolve().is_relative_to(site)

    assert inside(out["module"]), f"ccbf_manip imported from {out['module']}, not {site}"
    assert inside(out["robots_dir"]), out["robots_dir"]
    assert Path(out["robots_dir"]).name == "robots"
    for name in NAMES:
        info = out["robots"][name]
        assert inside(info["urdf"]), f"{name}: {info['urdf']} is not under {site}"
        assert Path(info["urdf"]).is_file()
    assert out["robots"]["point_2d"]["nq"] == 2
    assert out["robots"]["planar_4dof"]["nq"] == 4
    assert out["robots"]["drones5"]["nq"] == 15


def test_every_subpackage_is_packaged():
    """Every ccbf_manip subpackage on disk is in pyproject's setuptools package list (a missing
    one installs fine in editable mode and breaks only a real install)."""
    root = Path(__file__).resolve().parents[1]
    try:
        import tomllib
    except ModuleNotFoundError:  # Python 3.10
        import tomli as tomllib
    listed = set(tomllib.loads((root / "pyproject.toml").read_text())["tool"]["setuptools"]["packages"])
    on_disk = {".".join(p.parent.relative_to(root).parts) for p in (root / "ccbf_manip").rglob("__init__.py")}
    assert on_disk <= listed, sorted(on_disk - listed)
