"""Shared helpers for the tests: small cases built in code."""

from __future__ import annotations

import copy
import csv
from pathlib import Path

import pytest

from icepd.case import case_from_dict

UNIAXIAL = {
    "plate": {"lx": 1.0e-3, "ly": 1.0e-3, "thickness": 1.0e-3},
    "grid": {"nx": 60, "ny": 60},
    "material": {"model": "isotropic", "E": 9.584e9},
    "solver": {"kind": "static", "kinematics": "linear", "tolerance": 1e-8},
    "bc": [
        {"type": "fixed", "edge": "bottom", "components": ["y"]},
        {"type": "pin", "at": [0.5e-3, 0.0], "components": ["x"]},
        {"type": "traction", "edge": "top", "component": "y", "value": 1.0e6},
    ],
}

PULLED = {
    "plate": {"lx": 2.0e-3, "ly": 2.0e-3, "thickness": 1.0e-3},
    "grid": {"nx": 30, "ny": 30},
    "material": {"model": "isotropic"},
    "solver": {"kind": "dynamic", "dt": 2e-9, "steps": 100, "breaking": False},
    "bc": [
        {"type": "velocity", "edge": "left", "component": "x", "value": -0.5},
        {"type": "velocity", "edge": "right", "component": "x", "value": 0.5},
        {"type": "traction", "edge": "top", "component": "y", "value": 1.0e6},
    ],
}

# A 10 x 10 mm softening tension specimen, quasi-static to failure (tests/test_softening.py,
# tests/test_surface_correction.py): f_t = 2 MPa, Gc = 1 J/m^2, grips no-fail.
TENSION_F_T, TENSION_GC, TENSION_E = 2.0e6, 1.0, 9.584e9  # Pa, J/m^2, Pa
TENSION = {
    "plate": {"lx": 0.010, "ly": 0.010, "thickness": 0.001},
    "grid": {"nx": 25, "ny": 25},
    "material": {
        "model": "isotropic",
        "E": TENSION_E,
        "Gc": TENSION_GC,
        "bond_law": "trilinear",
        "tensile_strength": TENSION_F_T,
    },
    "solver": {"kind": "quasistatic", "kinematics": "linear", "load_steps": 40},
    "strength": {"measure": "tension"},
    "bc": [
        {"name": "bottom", "type": "fixed", "edge": "bottom", "components": ["y"], "no_fail": True},
        {"name": "pin", "type": "pin", "at": [0.005, 0.0002], "components": ["x"]},
        {"name": "top", "type": "displacement", "edge": "top", "component": "y", "value": 1.0e-5, "no_fail": True},
    ],
}


def tension_case(n: int, displacement: float = 1.0e-5, grip: str = "layers", **changes):
    """TENSION at n x n nodes (the pin at the bottom row's centre), the top pulled to ``displacement``
    (m), with dotted-key ``changes`` (as :func:`make_case`).  ``grip``: ``"layers"``, the held and
    pulled virtual layers (glued grips); ``"roller"``, ``layers = false``: the bottom and top real
    rows held and pulled in y only, free to contract (docs/softening.md)."""
    data = copy.deepcopy(TENSION)
    data["grid"] = {"nx": n, "ny": n}
    data["bc"][1]["at"] = [0.005, 0.5 * 0.010 / n]
    data["bc"][2]["value"] = displacement
    if grip == "roller":
        data["bc"][0]["layers"] = data["bc"][2]["layers"] = False
    elif grip != "layers":
        raise ValueError(f"grip must be 'layers' or 'roller', got {grip!r}")
    return make_case(data, **changes)


def tension_summary(n: int, displacement: float = 1.0e-5, grip: str = "layers", **changes) -> dict:
    """Run :func:`tension_case` to failure; returns the run's summary."""
    import icepd

    return icepd.run(tension_case(n, displacement, grip, **changes), figures=False).summary


def make_case(base: dict, **changes):
    """Copy ``base`` and set dotted keys, e.g. make_case(UNIAXIAL, **{"grid.nx": 40}); None removes the key."""
    data = copy.deepcopy(base)
    for key, value in changes.items():
        node = data
        parts = key.split(".")
        for p in parts[:-1]:
            node = node.setdefault(p, {})
        if value is None:
            node.pop(parts[-1], None)
        else:
            node[parts[-1]] = value
    return case_from_dict(data)


@pytest.fixture
def uniaxial_dict():
    return copy.deepcopy(UNIAXIAL)


# docs/fig16_table.csv was written by `icepd sweep sweeps/paper_fig16.toml`: a table the code wrote, so
# the tests compare with it as with a stored reference.  Its integer columns (broken-bond counts) are
# exact on every CPU.  Its float columns are derived from sums whose order depends on the vector width
# numba compiles for (AVX-512, AVX2, generic): measured to differ by one unit in the last place
# (80.66846067367473 against ...474, 1.2e-16 relative) between an AVX-512 and an AVX2 machine.  They are
# compared to FIG16_FLOAT_RTOL, a million times that and still far below any physical change (one bond
# more or less moves the fractions by 1e-4 and the crack speed by 1e-3 relative).
FIG16_TABLE = Path(__file__).resolve().parents[1] / "docs" / "fig16_table.csv"
FIG16_FLOAT_RTOL = 1e-9


def fig16_row(n: int, gbc: float) -> dict:
    """The docs/fig16_table.csv row of grid N x N and GBC ``gbc`` (values as the CSV's strings)."""
    with open(FIG16_TABLE) as f:
        return next(r for r in csv.DictReader(f) if int(r["grid.nx"]) == n and float(r["material.gbc"]) == gbc)


def assert_matches_table_float(value, cell: str, key: str) -> None:
    """``value`` equals the table's float ``cell`` to FIG16_FLOAT_RTOL; an empty cell means None."""
    if cell == "":
        assert value is None, key
    else:
        assert value == pytest.approx(float(cell), rel=FIG16_FLOAT_RTOL, abs=0.0), key
