"""The paper-figure scripts (examples/paper_*.py) run headless and write real figures.

Each script is run through its ``main`` with reduced grids; every PNG it promises must
exist and show a drawing (not a blank canvas: many distinct colours, pixel variance).
"""

from __future__ import annotations

import importlib.util
import itertools
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def _main(name: str):
    spec = importlib.util.spec_from_file_location(f"example_{name}", EXAMPLES / f"{name}.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod.main


def _assert_drawn(path: Path) -> None:
    assert path.is_file(), f"{path.name} was not written"
    img = np.asarray(Image.open(path).convert("RGB"), dtype=float)
    assert img.shape[0] > 200 and img.shape[1] > 200, img.shape
    colours = np.unique(img.reshape(-1, 3)[::7], axis=0)
    assert len(colours) > 50, f"{path.name}: only {len(colours)} colours, looks blank"
    assert img.std() > 10.0, f"{path.name}: pixel std {img.std():.1f}, looks blank"


@pytest.mark.parametrize(
    "name, argv, figures",
    [
        ("paper_point", ["--nx", "4", "--ny", "3"], ["point_vector_field.png", "point_start_grid.png"]),
        (
            "paper_arm",
            ["--grid", "14", "--printed-horizon", "4"],
            ["arm_snapshots.png", "arm_cspace.png", "arm_D.png", "arm_printed_omega.png"],
        ),
        ("paper_drones", [], ["drones_ccbf.png", "drones_cbf.png", "drones_front.png", "drones_D.png"]),
    ],
)
def test_paper_figure_scripts(tmp_path, name, argv, figures):
    assert _main(name)([str(tmp_path), *argv]) in (0, None)
    for fig in figures:
        _assert_drawn(tmp_path / fig)


def test_drone_views_are_readable():
    """Tick labels ≥ 9 pt (≥ 11 px at the 90 dpi of save_figure), axis labels and legend ≥ 10 pt,
    and neighbouring tick labels do not overlap."""
    from types import SimpleNamespace

    from ccbf_manip import plots
    from ccbf_manip.scene import Box, Cylinder, Scene, Sphere

    t = np.linspace(0.0, 4.0, 41)
    q = np.stack([np.linspace(-2.0, 2.0, 41)] * 6, axis=1)  # two drones along the diagonal
    traj = SimpleNamespace(t=t, q=q)
    scene = Scene(
        [
            Box("wall", (0.5, 0.2, 2.0), pose=[0.0, 0.0, 1.0]),
            Cylinder("tree", 0.3, 3.0, pose=[1.0, -1.0, 1.5]),
            Sphere("ball", 0.3, pose=[-1.0, 1.0, 1.0]),
        ]
    )
    box = ([-3.0, -3.0, 0.0], [3.0, 3.0, 3.0])
    for views in (("top", "side"), ("front",)):
        fig = plots.plot_drone_views(
            traj,
            scene,
            n_drones=2,
            radius=0.15,
            goal=np.zeros(6),
            indices=[0, 20, 40],
            box=box,
            title="test",
            views=views,
        )
        fig.canvas.draw()
        renderer = fig.canvas.get_renderer()
        for ax in fig.axes:
            for labels in (ax.get_xticklabels(), ax.get_yticklabels()):
                shown = [lab for lab in labels if lab.get_visible() and lab.get_text()]
                assert shown
                for lab in shown:
                    assert lab.get_fontsize() >= 9, lab.get_fontsize()
                    assert lab.get_fontsize() * 90 / 72 >= 11
                boxes = [lab.get_window_extent(renderer) for lab in shown]
                for b1, b2 in itertools.pairwise(boxes):
                    assert not b1.overlaps(b2), (b1, b2)
            assert ax.xaxis.label.get_fontsize() >= 10 and ax.yaxis.label.get_fontsize() >= 10
        for legend in fig.legends:
            assert all(text.get_fontsize() >= 10 for text in legend.get_texts())
        plots.plt.close(fig)
