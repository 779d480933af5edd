"""Shared helpers for the tests: small cases built in code."""

from __future__ import annotations

import copy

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


def make_case(base: dict, **changes):
    """Copy ``base`` and set dotted keys, e.g. make_case(UNIAXIAL, **{"grid.nx": 40})."""
    data = copy.deepcopy(base)
    for key, value in changes.items():
        node = data
        parts = key.split(".")
        for p in parts[:-1]:
            node = node.setdefault(p, {})
        node[parts[-1]] = value
    return case_from_dict(data)


@pytest.fixture
def uniaxial_dict():
    return copy.deepcopy(UNIAXIAL)
