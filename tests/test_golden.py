"""The golden file of the restructuring: same inputs, same outputs to 1e-12.

``tests/golden/record.py`` wrote ``golden.npz`` before the move; a behaviour change on
purpose re-records it in the same commit (the commit message says why). The comparison
runs in a fresh interpreter: Coal's results depend on what the process computed before at
the 1e-11 level (loading the registry robots first moves panda_wall's D by 1.5e-11).
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

import ccbf_manip

RECORD = Path(__file__).resolve().parent / "golden" / "record.py"


@pytest.mark.parametrize("compiled", ["1", "0"], ids=["compiled-reader", "python-reader"])
def test_golden_outputs_unchanged(compiled):
    """Both Coal readers (terms/coal_results.py) reproduce the golden file."""
    root = RECORD.parents[2]
    under_test = str(Path(ccbf_manip.__file__).resolve().parents[1])  # the same package as this process
    env = dict(os.environ, CCBF_MANIP_COMPILED=compiled, CCBF_MANIP_UNDER_TEST=under_test)
    proc = subprocess.run(
        [sys.executable, str(RECORD), "--check"], capture_output=True, text=True, cwd=root, timeout=240, env=env
    )
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "identical" in proc.stdout
