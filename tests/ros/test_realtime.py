"""ccbf_manip.ros.realtime: SCHED_FIFO for a control process, refused with a message naming the fix.

Every change of scheduling runs in a child process, so this test process stays SCHED_OTHER.
"""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap

import pytest

from ccbf_manip.ros.realtime import RealtimeUnavailableError, scheduling, set_realtime_priority

linux_only = pytest.mark.skipif(not hasattr(os, "sched_setscheduler"), reason="SCHED_FIFO is Linux-only")


def _child(code: str, *, drop_rt: bool = False) -> subprocess.CompletedProcess:
    """Run ``code`` in a fresh interpreter; ``drop_rt``: without the right to SCHED_FIFO (rlimit 0, not root)."""
    prelude = ""
    if drop_rt:
        prelude = textwrap.dedent(
            """
            import os, resource
            import ccbf_manip.ros.realtime  # imported first: nobody cannot read this interpreter's files
            resource.setrlimit(resource.RLIMIT_RTPRIO, (0, 0))
            if os.geteuid() == 0:  # root bypasses the rlimit (CAP_SYS_NICE): become nobody
                os.setgid(65534)
                os.setuid(65534)
            """
        )
    return subprocess.run([sys.executable, "-c", prelude + textwrap.dedent(code)], capture_output=True, text=True)


def _fifo_permitted() -> bool:
    return _child("from ccbf_manip.ros.realtime import set_realtime_priority as s; s(10)").returncode == 0


def test_zero_leaves_the_scheduling_as_it_is() -> None:
    before = scheduling()
    assert set_realtime_priority(0) == before == scheduling()
    assert before.startswith("SCHED_OTHER") or not hasattr(os, "sched_getscheduler")


@pytest.mark.parametrize("bad", [-1, 100, 1.5, True, "80", None, float("nan"), float("inf")])
def test_a_priority_outside_the_range_names_it(bad) -> None:
    with pytest.raises(ValueError, match="realtime priority must be"):
        set_realtime_priority(bad)
    assert scheduling() == "SCHED_OTHER" or not hasattr(os, "sched_getscheduler")


@linux_only
def test_permitted_fifo_covers_threads_started_afterwards() -> None:
    if not _fifo_permitted():
        pytest.skip("this user may not use SCHED_FIFO (rtprio limit 0, not root)")
    out = _child(
        """
        import threading
        from ccbf_manip.ros.realtime import scheduling, set_realtime_priority
        print(set_realtime_priority(20))
        seen = []
        t = threading.Thread(target=lambda: seen.append(scheduling()))
        t.start(); t.join()
        print(seen[0])
        """
    )
    assert out.returncode == 0, out.stderr
    assert out.stdout.split("\n")[:2] == ["SCHED_FIFO 20", "SCHED_FIFO 20"]


@linux_only
def test_refused_fifo_raises_and_names_the_fix() -> None:
    out = _child(
        """
        from ccbf_manip.ros.realtime import RealtimeUnavailableError, scheduling, set_realtime_priority
        try:
            set_realtime_priority(30)
        except RealtimeUnavailableError as exc:
            print("refused:", exc)
        print("now:", scheduling())
        """,
        drop_rt=True,
    )
    assert out.returncode == 0, out.stderr
    assert "refused: SCHED_FIFO priority 30 not permitted" in out.stdout
    assert "ulimit -r 30" in out.stdout and "limits.conf" in out.stdout
    assert "now: SCHED_OTHER" in out.stdout


def test_refusal_is_a_permission_error() -> None:
    assert issubclass(RealtimeUnavailableError, PermissionError)
