"""The golden file of the restructuring (issue 8): same inputs, same outputs to 1e-12.

``tests/golden/record.py`` wrote ``golden.npz`` before the move; a behaviour change on
purpose re-records it in the same commit (the commit message says why). The comparison
runs in a fresh interpreter: Coal's results depend on what the process computed before at
the 1e-11 level (loading the registry robots first moves panda_wall's D by 1.5e-11).
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

RECORD = Path(__file__).resolve().parent / "golden" / "record.py"


def test_golden_outputs_unchanged():
    root = RECORD.parents[2]
    proc = subprocess.run(
        [sys.executable, str(RECORD), "--check"], capture_output=True, text=True, cwd=root, timeout=240
    )
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "identical" in proc.stdout
