"""Strength measures of a quasi-static run (``analysis/strength.py``) against the textbook formulas,
computed here independently of the code: the flexure formula sigma = M c / I for a simply supported
beam under a central load, and force over the carrying section in tension."""

from __future__ import annotations

from pathlib import Path

import pytest

from icepd.analysis.strength import strength_of
from icepd.case import load_case
from icepd.driver.runner import run

CASES = Path(__file__).resolve().parents[1] / "cases"


def flexure_stress(force: float, span: float, width: float, depth: float) -> float:
    """Largest bending stress (Pa) of a simply supported beam under a central load ``force`` (N):
    M = F L / 4 at mid-span, I = b h^3 / 12, the outer fibre at c = h / 2, sigma = M c / I."""
    moment = force * span / 4.0
    inertia = width * depth**3 / 12.0
    return moment * (depth / 2.0) / inertia


def bending_case(*overrides: str):
    return load_case(CASES / "three_point_bending.toml", list(overrides))


def test_three_point_bending_is_the_flexure_formula():
    """The shipped beam (span 80 mm, b = h = 20 mm): sigma_f = 3 F L / (2 b h^2) equals M c / I to
    rounding (1e-12), for either sign of the force (the nose pushes down: F < 0), with h = plate.ly
    by default; 275.709 N (docs/strength.md) gives 4.14 MPa."""
    case = bending_case()
    for force in (275.709, -275.709):
        out = strength_of(case, force, control_axis=1)
        assert out["strength_measure"] == "three_point_bending"
        assert out["span"] == 0.08 and out["depth"] == case.plate.ly == 0.02
        assert out["strength"] == pytest.approx(flexure_stress(275.709, 0.08, 0.02, 0.02), rel=1e-12)
    assert out["strength"] == pytest.approx(4.135635e6, rel=1e-6)


def test_notched_beam_uses_the_net_section_depth():
    """A notched beam's net-section stress: ``strength.depth`` = h - a (here a 5 mm notch in the 20 mm
    beam) replaces h in the flexure formula, so the strength rises by (20 / 15)^2 at the same force."""
    plain = strength_of(bending_case(), 100.0, control_axis=1)["strength"]
    notched = strength_of(bending_case("strength.depth=0.015"), 100.0, control_axis=1)
    assert notched["depth"] == 0.015
    assert notched["strength"] == pytest.approx(flexure_stress(100.0, 0.08, 0.02, 0.015), rel=1e-12)
    assert notched["strength"] / plain == pytest.approx((20.0 / 15.0) ** 2, rel=1e-12)


def test_tension_is_force_over_the_carrying_section():
    """Tension: |F| / (ligament x thickness), the ligament by default the plate's width across the
    load (lx when loaded along y, ly along x), or ``strength.ligament``."""
    case = load_case(CASES / "center_crack.toml")
    p = case.plate
    along_y = strength_of(case, -500.0, control_axis=1)
    assert along_y["ligament"] == p.lx and along_y["strength"] == pytest.approx(500.0 / (p.lx * p.thickness))
    assert strength_of(case, 500.0, control_axis=0)["ligament"] == p.ly
    net = strength_of(load_case(CASES / "center_crack.toml", ["strength.ligament=0.02"]), 500.0, control_axis=1)
    assert net["ligament"] == 0.02 and net["strength"] == pytest.approx(500.0 / (0.02 * p.thickness), rel=1e-12)


def test_no_measure_or_no_peak_reports_no_strength():
    out = strength_of(load_case(CASES / "center_crack.toml", ["strength.measure=none"]), 500.0, control_axis=1)
    assert out == {"strength_measure": "none"}
    assert strength_of(bending_case(), None, control_axis=1) == {"strength_measure": "three_point_bending"}


def test_bending_run_reports_the_flexure_stress_of_its_peak():
    """A coarse run of the shipped beam (50 x 10 nodes, 20 load steps, 4 s): the summary's strength
    is the flexure stress of its own peak force with the case's span, width and depth (to 1e-12)."""
    result = run(bending_case("grid.nx=50", "grid.ny=10", "solver.load_steps=20"))
    s = result.summary
    assert s["strength_measure"] == "three_point_bending" and s["peak_force"] < 0 < s["broken_bonds"]
    assert s["strength"] == pytest.approx(flexure_stress(-s["peak_force"], 0.08, 0.02, 0.02), rel=1e-12)
