"""The golden file of the restructuring (issue 8): same inputs, same outputs to 1e-12.

``tests/golden/record.py`` wrote ``golden.npz`` before the move; a behaviour change on
purpose re-records it in the same commit (the commit message says why).
"""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pytest

HERE = Path(__file__).resolve().parent / "golden"


def _recorder():
    spec = importlib.util.spec_from_file_location("golden_record", HERE / "record.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.fixture(scope="module")
def golden_pair():
    mod = _recorder()
    return dict(np.load(mod.GOLDEN)), mod.compute()


@pytest.mark.parametrize("key", ["D", "grad", "u_ccbf", "u_cbf"])
def test_numbers_unchanged(golden_pair, key):
    old, new = golden_pair
    names = sorted({k.split("/")[0] for k in old})
    for name in names:
        np.testing.assert_array_equal(new[f"{name}/q"], old[f"{name}/q"])
        np.testing.assert_allclose(new[f"{name}/{key}"], old[f"{name}/{key}"], rtol=0, atol=1e-12,
                                   err_msg=f"{name}/{key}")


def test_statuses_unchanged(golden_pair):
    old, new = golden_pair
    for k in old:
        if "/status" in k:
            assert list(new[k]) == list(old[k]), k
