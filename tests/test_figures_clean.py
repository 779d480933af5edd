"""Figures are drawn without a single warning (empty legends, library warnings)."""

import warnings
from pathlib import Path

import pytest

import icepd
from icepd.case import case_from_dict
from icepd.figures.run import plot_run_dir

ROOT = Path(__file__).resolve().parents[1]

ISOTROPIC = {  # no notch, no grains: nothing for the crack and grain-boundary panels to show
    "name": "iso",
    "plate": {"lx": 1.0e-3, "ly": 1.0e-3},
    "grid": {"nx": 16, "ny": 16},
    "material": {"model": "isotropic"},
    "solver": {"kind": "dynamic", "dt": 2e-9, "steps": 30, "history_every": 10},
    "bc": [
        {"type": "velocity", "edge": "left", "component": "x", "value": -2.0},
        {"type": "velocity", "edge": "right", "component": "x", "value": 2.0},
    ],
}


def draw_without_warnings(case, out):
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        icepd.run(case, out)
        redrawn = plot_run_dir(out)  # icepd plot RUN_DIR draws them again
    return sorted(p.name for p in out.glob("*.png")), sorted(p.name for p in redrawn)


def test_isotropic_dynamic_figures(tmp_path):
    written, redrawn = draw_without_warnings(case_from_dict(ISOTROPIC), tmp_path / "iso")
    assert "fracture_history.png" in written and written == redrawn


def test_isotropic_traction_only_figures(tmp_path):
    """No loaded layers: no reaction forces to draw."""
    data = dict(
        ISOTROPIC,
        bc=[
            {"type": "traction", "edge": "top", "component": "y", "value": 1e6},
            {"type": "traction", "edge": "bottom", "component": "y", "value": -1e6},
        ],
    )
    written, _ = draw_without_warnings(case_from_dict(data), tmp_path / "trac")
    assert "fracture_history.png" in written


def test_ice_fracture_figures(tmp_path):
    case = icepd.load_case(
        ROOT / "cases" / "fracture.toml", ["grid.nx=30", "grid.ny=30", "solver.steps=60", "solver.history_every=20"]
    )
    written, redrawn = draw_without_warnings(case, tmp_path / "ice")
    assert {"damage.png", "fracture_history.png", "history.png"} <= set(written) and written == redrawn


@pytest.mark.parametrize("name", ["uniaxial", "single_grain"])
def test_static_figures(tmp_path, name):
    case = icepd.load_case(ROOT / "cases" / f"{name}.toml", ["grid.nx=20", "grid.ny=20", "solver.tolerance=1e-4"])
    written, _ = draw_without_warnings(case, tmp_path / name)
    assert "convergence.png" in written
