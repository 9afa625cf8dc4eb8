"""The paper-figure scripts (examples/paper_*.py) run headless and write real figures.

Each script is run through its ``main`` with reduced grids; every PNG it promises must
exist and show a drawing (not a blank canvas: many distinct colours, pixel variance).
"""

from __future__ import annotations

import importlib.util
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
        ("paper_arm", ["--grid", "14", "--printed-horizon", "4"],
         ["arm_snapshots.png", "arm_cspace.png", "arm_D.png", "arm_printed_omega.png"]),
        ("paper_drones", [], ["drones_ccbf.png", "drones_cbf.png", "drones_front.png", "drones_D.png"]),
    ],
)
def test_paper_figure_scripts(tmp_path, name, argv, figures):
    assert _main(name)([str(tmp_path)] + argv) in (0, None)
    for fig in figures:
        _assert_drawn(tmp_path / fig)
