"""The ``ccbf-manip`` command: robots, inspect, demo, run, bench, ``python -m ccbf_manip``."""

from __future__ import annotations

import os
import re
import signal
import socket
import subprocess
import sys
from pathlib import Path

import pytest

import ccbf_manip
from ccbf_manip.cli import main

ROOT = Path(__file__).resolve().parents[2]
#: the sys.path entry of the ccbf_manip under test (site-packages or the checkout): subprocesses
#: run the same package
PACKAGE_PARENT = str(Path(ccbf_manip.__file__).resolve().parents[1])


def test_robots_lists_the_registry(capsys):
    assert main(["robots"]) == 0
    out = capsys.readouterr().out
    lines = {ln.split()[0]: ln for ln in out.splitlines() if ln and not ln.startswith(("-", "name", "Load"))}
    assert lines["panda"].split()[1] == "7"  # fingers locked
    assert lines["ur5"].split()[1] == "6" and "example-robot-data" in lines["ur5"] and " yes " in lines["ur5"]
    assert " yes " in lines["ur10"]  # our generated collision matrix (robots/srdf/ur10.srdf)
    assert " no " in lines["point_2d"]  # no SRDF
    assert "9)" in lines["kinova"]  # nq 9 (continuous joints) for 6 DoF
    assert "ccbf_manip" in lines["planar_4dof"]


def test_inspect_panda(capsys):
    assert main(["inspect", "panda"]) == 0
    out = capsys.readouterr().out
    assert "nq = 7, nv = n = 7" in out
    assert "panda_joint7" in out and "[-2.897, +2.897]" in out
    assert "locked joints: panda_finger_joint1, panda_finger_joint2" in out
    assert "self-collision pairs:" in out and "SRDF-disabled" in out
    assert "n odd" in out and "kernel k = e_6" in out and "panda_joint7" in out
    assert "URDF check" in out
    # link 2's hub beside link 5: a plateau pair (terms/scaling.py), named with its lift
    assert "plateau pairs (flat at their largest distance; F lifted near it): panda_link2_0 | panda_link5_0" in out


def test_inspect_urdf_file_even_n(capsys):
    assert main(["inspect", str(ROOT / "robots" / "planar_4dof.urdf")]) == 0
    out = capsys.readouterr().out
    assert "n even" in out and "orthonormal" in out


def test_inspect_errors(capsys):
    assert main(["inspect", "no_such_robot"]) == 2
    assert "unknown robot" in capsys.readouterr().err


def test_demo_list_and_unknown(capsys):
    assert main(["demo", "--list"]) == 0
    out = capsys.readouterr().out
    for name in ("panda_wall", "ur5_pillar", "z1_wall", "teleop", "dodge"):
        assert name in out
    assert main(["demo", "nope"]) == 2
    assert "unknown demo" in capsys.readouterr().err


def test_demo_compare_table_plot_and_html(capsys, tmp_path):
    html, png = tmp_path / "ur5.html", tmp_path / "ur5.png"
    assert main(["demo", "ur5_pillar", "--quiet", "--duration", "12", "--html", str(html), "--plot", str(png)]) == 0
    out = capsys.readouterr().out
    assert "| CBF-QP | stuck |" in out and "| CCBF-QP | reached |" in out
    assert "spurious equilibrium" in out
    assert "β(D(q_goal))" in out
    assert png.stat().st_size > 10_000
    text = html.read_text()
    assert "MeshCat.Viewer" in text and "CCBF-QP: reached" in text and "CBF-QP: stuck" in text


def test_demo_single_controller(capsys):
    assert main(["demo", "panda_wall", "--no-circulation", "--quiet", "--duration", "2"]) == 0
    out = capsys.readouterr().out
    assert "| CBF-QP |" in out and "CCBF-QP" not in out.split("| run |")[1]


def test_run_scene_file(capsys, tmp_path):
    scene = tmp_path / "mine.toml"
    scene.write_text("""
[robot]
name = "planar_4dof"
[start]
q = [0.0, 0.0, 0.0, 0.0]
[goal]
q = [1.5707963, 0.0, 0.0, 0.0]
[field]
smoothing = 0.04
margin = 0.15
self_collision = false
squared = true
joint_limit_gain = 1.1459
[controller]
alpha = 0.5
beta = [0.6, 2.25]
velocity_limit = 1.0
[nominal]
gain = 0.4
power = 1.5
saturation = 0
[simulation]
duration = 3.0
[[obstacle]]
type = "cylinder"
name = "circle"
radius = 0.5
length = 1.0
position = [1.5, 1.3, 0.0]
""")
    assert main(["run", str(scene), "--ccbf", "--quiet"]) == 0
    out = capsys.readouterr().out
    assert "| CCBF-QP |" in out and "obstacles: circle" in out
    bad = tmp_path / "bad.toml"
    bad.write_text(scene.read_text().replace("[nominal]", "[nominal]\nspeed = 3"))
    assert main(["run", str(bad)]) == 2
    assert "[nominal] speed: unknown key" in capsys.readouterr().err
    assert main(["run", str(tmp_path / "missing.toml")]) == 2


def test_teleop_demo(capsys):
    assert main(["demo", "teleop", "--quiet", "--duration", "4", "--no-pace"]) == 0
    out = capsys.readouterr().out
    assert "teleop (CBF-QP)" in out and "achieved (Hz)" in out
    assert "in an unpaced loop" in out and "loop unpaced (--no-pace" in out and "ms budget" in out


def test_teleop_demo_is_paced_at_100_hz_by_default(capsys):
    assert main(["demo", "teleop", "--quiet", "--duration", "1"]) == 0
    out = capsys.readouterr().out
    assert "in a loop paced at 100 Hz" in out
    m = re.search(r"loop paced at 100 Hz: achieved ([0-9.]+) Hz; worst step ([0-9.]+) ms of the 10 ms budget", out)
    assert m, out
    assert 80.0 <= float(m.group(1)) <= 105.0  # behaviour, not a benchmark: paced, not 1700-2200 Hz


def test_bench_is_forwarded(capsys):
    pytest.importorskip("ccbf_manip.bench")
    with pytest.raises(SystemExit) as exc:
        main(["bench", "--help"])
    assert exc.value.code == 0
    assert "--steps" in capsys.readouterr().out


def test_python_dash_m(tmp_path):
    env = dict(os.environ, PYTHONPATH=PACKAGE_PARENT + os.pathsep + os.environ.get("PYTHONPATH", ""))
    r = subprocess.run(
        [sys.executable, "-m", "ccbf_manip", "--help"],
        capture_output=True,
        text=True,
        env=env,
        cwd=tmp_path,
        timeout=120,
    )
    assert r.returncode == 0
    for cmd in ("robots", "inspect", "demo", "run", "bench"):
        assert cmd in r.stdout


# ------------------------------------------------------------------ the viewer demo ends with its server
def _start_viewer_demo(tmp_path):
    """Start the real ``python -m ccbf_manip demo ur5_pillar --viewer``; return (process, web port, server pids)."""
    psutil = pytest.importorskip("psutil")
    env = dict(os.environ, PYTHONPATH=PACKAGE_PARENT + os.pathsep + os.environ.get("PYTHONPATH", ""))
    proc = subprocess.Popen(
        [sys.executable, "-m", "ccbf_manip", "demo", "ur5_pillar", "--viewer", "--quiet"],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        env=env,
        cwd=tmp_path,
    )
    port = None
    for line in proc.stdout:  # "meshcat viewer: http://127.0.0.1:7000/static/  (open it in a browser)"
        if line.startswith("meshcat viewer: http://127.0.0.1:"):
            port = int(line.split(":")[3].split("/")[0])
            break
    assert port is not None, f"no viewer URL printed (exit code {proc.poll()})"
    with socket.create_connection(("127.0.0.1", port), timeout=10):
        pass  # the server accepts connections
    children = psutil.Process(proc.pid).children(recursive=True)
    assert children, "the demo should have started a meshcat server process"
    return proc, port, children


def _assert_server_gone(children, port, timeout=15.0):
    psutil = pytest.importorskip("psutil")
    _, alive = psutil.wait_procs(children, timeout=timeout)
    alive = [p for p in alive if p.is_running() and p.status() != psutil.STATUS_ZOMBIE]
    left = [(p.pid, p.cmdline()) for p in alive]
    for p in alive:  # do not leak a server into the next tests when this fails
        p.kill()
    assert not left, f"left running: {left}"
    with pytest.raises(ConnectionRefusedError):
        socket.create_connection(("127.0.0.1", port), timeout=5).close()


def test_viewer_demo_sigterm_stops_its_server(tmp_path):
    proc, port, children = _start_viewer_demo(tmp_path)
    try:
        proc.send_signal(signal.SIGTERM)
        assert proc.wait(timeout=30) == 128 + signal.SIGTERM
    finally:
        proc.kill()
        proc.stdout.close()
    _assert_server_gone(children, port)


def test_viewer_demo_sigkill_still_stops_its_server(tmp_path):
    # SIGKILL cannot be handled: the server notices that its parent is gone (stdin pipe, ppid)
    proc, port, children = _start_viewer_demo(tmp_path)
    try:
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=30)
    finally:
        proc.stdout.close()
    _assert_server_gone(children, port)


def test_dodge_demo_prints_the_four_filters_side_by_side(capsys):
    """Moving obstacles: with the velocity term min distance > 0, the quasi-static filters penetrate."""
    assert main(["demo", "dodge", "--quiet"]) == 0
    out = capsys.readouterr().out
    assert re.search(r"CBF-QP \+ dD/dt\s+0\.\d+\s+no", out), out
    assert re.search(r"CCBF-QP \+ dD/dt\s+0\.\d+\s+no", out), out
    assert re.search(r"CBF-QP, quasi-static\s+-0\.\d+\s+yes", out), out
    assert re.search(r"CCBF-QP, quasi-static\s+-0\.\d+\s+yes", out), out
    assert "the box absorbs" in out


def test_srdf_hint_keeps_package_dir_and_inspect_reports_reach(capsys, tmp_path):
    """The "use it:" line of ``srdf`` repeats --package-dir; ``inspect`` prints D(q0), the
    largest D with self-collision on, the terms capping it and the Coal reader."""
    from ccbf_manip.registry import erd_share_dir

    share = erd_share_dir()
    urdf = share / "example-robot-data/robots/z1_description/urdf/z1.urdf"
    out = tmp_path / "z1.srdf"
    assert main(["srdf", str(urdf), "-o", str(out), "--package-dir", str(share), "--samples", "300", "--quiet"]) == 0
    text = capsys.readouterr().out
    assert f"package_dirs=[{str(share)!r}]" in text and f"--package-dir {share}" in text.split("use it:")[1]
    assert main(["inspect", str(urdf), "--srdf", str(out), "--package-dir", str(share)]) == 0
    text = capsys.readouterr().out
    assert "D with self-collision on, no obstacle: D(q0) = +" in text  # q0 off the joint limits
    assert "terms that cap it" in text and "Coal reader:" in text
    assert "locked joints: jointGripper" in text  # the gripper, locked by default
