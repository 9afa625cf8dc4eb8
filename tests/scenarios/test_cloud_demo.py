"""The cloud demo: headless, short; the filter sees only the camera cloud and never penetrates."""

from __future__ import annotations

from ccbf_manip.cli import main
from ccbf_manip.scenarios.cloud_demo import run_cloud_demo


def test_cloud_demo_headless_is_safe():
    res, scene, robot = run_cloud_demo(duration=1.5)
    assert res.steps == 75 and res.points_per_frame > 100
    assert res.penetrations == 0 and res.min_true_distance > 0.0
    assert scene["camera"].revision > 5  # the camera fed the cloud at 10 Hz
    assert res.statuses == {"ok"}


def test_cli_runs_the_cloud_demo(capsys):
    assert main(["demo", "cloud", "--duration", "0.4"]) == 0
    out = capsys.readouterr().out
    assert "penetrations 0" in out and "points per frame" in out
