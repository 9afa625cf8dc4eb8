"""The compiled part's distribution, ccbf-manip-native (``native/``): its metadata pins the
libraries it was compiled against exactly, so that pip cannot install it beside other ones.

Skipped when ccbf-manip-native is not installed (the package runs without it), unless
``CCBF_MANIP_REQUIRE_COMPILED=1`` (set by .ci/run), which makes that a failure.
"""

from __future__ import annotations

import importlib
import os
import subprocess
import sys
import zipfile
from importlib import metadata

import pytest
from packaging.requirements import Requirement

DIST = "ccbf-manip-native"
REQUIRED = os.environ.get("CCBF_MANIP_REQUIRE_COMPILED", "") == "1"


def _requirements() -> dict[str, Requirement]:
    try:
        requires = metadata.requires(DIST) or []
    except metadata.PackageNotFoundError:
        if REQUIRED:
            pytest.fail(f"CCBF_MANIP_REQUIRE_COMPILED=1 but {DIST} is not installed")
        pytest.skip(f"{DIST} is not installed (pip install ./native)")
    reqs = [Requirement(r) for r in requires]
    return {r.name: r for r in reqs if r.marker is None}


def test_metadata_pins_the_installed_libraries_exactly():
    reqs = _requirements()
    for name in ("libpinocchio", "libcoal"):
        assert str(reqs[name].specifier) == f"=={metadata.version(name)}", reqs[name]
    boost = metadata.version("cmeel-boost")
    major, minor = boost.split(".")[:2]
    assert str(reqs["cmeel-boost"].specifier) == f"~={major}.{minor}.0"
    assert reqs["cmeel-boost"].specifier.contains(boost)
    assert {"pin", "coal"} <= reqs.keys()  # the bindings it talks to (they pin their libraries)


def test_the_module_reports_what_the_metadata_pins():
    reqs = _requirements()
    module = importlib.import_module("ccbf_manip_native")
    assert reqs["libpinocchio"].specifier.contains(module.PINOCCHIO_VERSION)
    assert reqs["libcoal"].specifier.contains(module.COAL_VERSION)
    assert isinstance(module.KERNEL_ABI, int)
    # every compiled twin at the interface this ccbf_manip calls (else the NumPy references answer)
    from ccbf_manip.fold import FOLD_ABI
    from ccbf_manip.scene.cloud import VOXEL_ABI
    from ccbf_manip.terms.cloud_compiled import CLOUD_SEARCH_ABI

    assert (module.FOLD_ABI, module.VOXEL_ABI, module.CLOUD_SEARCH_ABI) == (FOLD_ABI, VOXEL_ABI, CLOUD_SEARCH_ABI)


def _stand_in_wheel(directory, name: str, version: str):
    """A wheel holding only the metadata of ``name`` ``version``: another release of a library,
    for pip's resolver to choose from offline (``--dry-run`` reads metadata, installs nothing)."""
    stem = f"{name.replace('-', '_')}-{version}"
    path = directory / f"{stem}-py3-none-any.whl"
    files = {
        f"{stem}.dist-info/METADATA": f"Metadata-Version: 2.1\nName: {name}\nVersion: {version}\n",
        f"{stem}.dist-info/WHEEL": "Wheel-Version: 1.0\nGenerator: test\nRoot-Is-Purelib: true\nTag: py3-none-any\n",
    }
    with zipfile.ZipFile(path, "w") as zf:
        for arcname, text in files.items():
            zf.writestr(arcname, text)
        zf.writestr(f"{stem}.dist-info/RECORD", "".join(f"{a},,\n" for a in files) + f"{stem}.dist-info/RECORD,,\n")
    return path


def test_the_resolver_refuses_another_libpinocchio(tmp_path):
    """pip's resolver, offline, on the installed metadata: asked for ccbf-manip-native together
    with another libpinocchio (even a post-release of the same version) it reports a conflict
    that names the pin; with the same one it resolves."""
    reqs = _requirements()
    built = str(reqs["libpinocchio"].specifier)[2:]
    other = f"{built}.post999"
    _stand_in_wheel(tmp_path, "libpinocchio", other)
    pip = [sys.executable, "-m", "pip", "install", "--dry-run", "--no-index", "--find-links", str(tmp_path)]
    env = dict(os.environ, PIP_CONSTRAINT="", PIP_DISABLE_PIP_VERSION_CHECK="1")
    same = subprocess.run([*pip, DIST, f"libpinocchio=={built}"], capture_output=True, text=True, timeout=120, env=env)
    assert same.returncode == 0, same.stdout + same.stderr
    refused = subprocess.run(
        [*pip, DIST, f"libpinocchio=={other}"], capture_output=True, text=True, timeout=120, env=env
    )
    out = refused.stdout + refused.stderr
    assert refused.returncode != 0, out
    assert "conflict" in out.lower(), out
    assert f"libpinocchio=={built}" in out.replace(" ", ""), out
