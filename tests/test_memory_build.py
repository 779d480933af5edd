"""The model build offset by offset: the same bond codes as all bonds at once, and memory that scales."""

from __future__ import annotations

import json
import subprocess
import sys
import tracemalloc
from pathlib import Path

import numpy as np
import pytest

import icepd
from icepd.model import bonds as bondlib
from icepd.model import build_model

ROOT = Path(__file__).resolve().parents[1]
CASES = [
    ("fracture.toml", ["grid.nx=60", "grid.ny=60"]),  # paper law, notches, no-fail layers
    ("fracture.toml", ["grid.nx=40", "grid.ny=40", "material.crystal=fitted"]),  # > 255 classes: uint16
    ("notched_plate.toml", []),
    ("polycrystal.toml", ["grid.nx=50", "grid.ny=50"]),
    (
        "fracture.toml",
        [
            "grid.nx=50",
            "grid.ny=50",
            "precrack.0.start=[3e-3, 7.5e-3]",  # horizontal, inside
            "precrack.0.end=[9e-3, 7.5e-3]",
        ],
    ),
    ("ice_cylinder.toml", ["grid.nx=45", "grid.ny=30"]),
]


def reference_bonds(model, law) -> bondlib.BondSet:
    """All bonds at once: per-bond float64 (c, s0, kind) arrays (assign_bonds), then compress."""
    lat, case = model.lattice, model.case
    segments = [(tuple(pc.start), tuple(pc.end)) for pc in case.precrack]
    cut = bondlib.precrack_cuts(lat, segments) if segments else np.zeros_like(lat.bond_exists)
    c, s0, kind = bondlib.assign_bonds(lat, law, cut, bondlib.region_bonds(lat, model.loads.no_fail))
    return bondlib.compress(c, s0, kind, geometric=lat.bond_exists, cut=cut)


@pytest.mark.parametrize("name, overrides", CASES)
def test_offset_build_gives_the_codes_of_the_all_bonds_path(name, overrides, monkeypatch):
    laws = []
    original = bondlib.build_bonds
    monkeypatch.setattr(
        bondlib, "build_bonds", lambda lat, law, *a, **k: laws.append(law) or original(lat, law, *a, **k)
    )
    model = build_model(icepd.load_case(ROOT / "cases" / name, overrides))
    ref = reference_bonds(model, laws[0])
    b = model.bonds
    for attr in ("code", "initial_code", "geometric", "precrack_cut", "c_table", "s0_table", "kind_table"):
        x, y = getattr(b, attr), getattr(ref, attr)
        assert x.dtype == y.dtype and np.array_equal(x, y), attr
    assert np.count_nonzero(b.code) > 0
    if "fitted" in " ".join(overrides):
        assert b.code.dtype == np.uint16


def test_build_makes_no_per_bond_float_temporaries():
    """Traced allocations while building the bonds stay near the final per-bond arrays
    (codes, initial codes, geometric bonds, cuts: 4 bytes a bond) plus per-node scratch;
    all bonds at once took 40+ bytes a bond."""
    case = icepd.load_case(ROOT / "cases" / "fracture.toml", ["grid.nx=150", "grid.ny=150"])
    build_model(icepd.load_case(ROOT / "cases" / "fracture.toml", ["grid.nx=20", "grid.ny=20"]))  # compile
    tracemalloc.start()
    model = build_model(case)
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    slots, nodes = model.bonds.code.size, model.lattice.shape[0] * model.lattice.shape[1]
    assert peak < 6 * slots + 400 * nodes, (peak / slots, slots, nodes)


@pytest.mark.slow
def test_memory_estimate_and_build_peak_at_1000():
    """N = 1000 in a fresh process: the build's peak at most twice the solver's resident
    memory, and memory_bytes within 25% of the run's peak resident memory."""
    proc = subprocess.run(
        [sys.executable, str(ROOT / "benchmarks" / "memory.py"), "--probe", "1000", "--steps", "10"],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert proc.returncode == 0, proc.stderr
    rec = json.loads(proc.stdout.strip().splitlines()[-1])
    assert rec["build_peak_bytes"] <= 2 * rec["solver_steady_bytes"]
    assert abs(rec["memory_bytes"] / rec["run_peak_bytes"] - 1) < 0.25


def test_fictitious_density_by_row_blocks_is_the_same(monkeypatch):
    """ADR's fictitious density in row blocks (no (K, NY, NX) float64 arrays) equals one block, bit for bit."""
    from icepd.solvers import adr

    model = build_model(icepd.load_case(ROOT / "cases" / "polycrystal.toml", ["grid.nx=40", "grid.ny=40"]))
    monkeypatch.setattr(adr, "LAMBDA_BLOCK_VALUES", 1 << 40)
    whole = adr.fictitious_density(model)
    for rows in (1, 7):
        monkeypatch.setattr(adr, "LAMBDA_BLOCK_VALUES", rows * model.lattice.stencil.size * model.lattice.shape[1])
        assert np.array_equal(adr.fictitious_density(model), whole)
