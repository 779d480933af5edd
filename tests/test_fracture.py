"""Dynamic fracture case (paper section 5.4): set-up, measures, outputs."""

import json
from pathlib import Path

import h5py
import numpy as np
import pytest

import icepd
from icepd.analysis.metrics import crack_speeds, rayleigh_speed
from icepd.model import build_model
from icepd.model.bonds import KIND_GRAIN_BOUNDARY

FRACTURE = Path(__file__).resolve().parents[1] / "cases" / "fracture.toml"


def fracture_case(n, *extra):
    return icepd.load_case(FRACTURE, [f"grid.nx={n}", f"grid.ny={n}", *extra])


def test_fracture_case_end_to_end(tmp_path):
    # a short stiff-boundary run: weak grain boundaries so that bonds break within 300 steps
    case = fracture_case(50, "solver.steps=300", "material.gbc=0.5", "solver.history_every=20")
    out = tmp_path / "frac"
    result = icepd.run(case, out)
    s = json.loads((out / "summary.json").read_text())
    for key in (
        "intergranular_fraction",
        "gb_bond_share",
        "damaged_area_fraction",
        "broken_bonds",
        "max_crack_speed",
        "energy_balance_error",
        "wall_seconds",
        "bond_updates_per_second",
    ):
        assert key in s
    assert s["broken_bonds"] > 0 and 0 < s["gb_bond_share"] < 1
    assert s["energy_balance_error"] < 0.003  # measured 8.2e-4 with 957 broken bonds
    # the velocity layers moved at v0 the whole time
    t = case.solver.steps * case.solver.dt
    left, right = result.region == 1, result.region == 2
    assert np.allclose(result.u[left, 0], -1.5 * t, rtol=1e-12) and np.allclose(result.u[right, 0], 1.5 * t, rtol=1e-12)
    assert np.allclose(result.v[left, 0], -1.5) and np.allclose(result.v[right, 0], 1.5)
    # no bond touching a velocity layer ever broke
    model = result.model
    nofail_bonds = model.bonds.s0_table[model.bonds.initial_code] == np.inf
    alive0 = model.bonds.initial_code != 0
    assert np.all(model.bonds.code[nofail_bonds & alive0] != 0)
    assert np.count_nonzero(nofail_bonds & alive0) > 0
    with h5py.File(out / "result.h5") as f:
        h = f["history"]
        for key in (
            "broken_grain_boundary",
            "broken_interior",
            "reaction_left_x",
            "reaction_right_x",
            "crack_extension_0",
            "crack_extension_1",
            "dissipated_energy",
        ):
            assert len(h[key]) == len(h["time"])
        assert f["grain"].shape == f["damage"].shape
        assert len(f["grain_theta_snapped"]) == len(f["grain_seeds"]) == 170
    assert (out / "fracture_history.png").is_file()


@pytest.mark.parametrize("n", [50, 75])
def test_precracks_remove_the_right_bonds(n):
    """Each notch removes the bonds crossing x = 7.5 mm within 1.2 mm of its edge, and no others."""
    model = build_model(fracture_case(n))
    lat, st = model.lattice, model.lattice.stencil
    x, y = lat.coordinates
    cut = model.bonds.precrack_cut
    xb = x[None] + st.di[:, None, None] * lat.dx
    yb = y[None] + st.dj[:, None, None] * lat.dx
    # where the segment meets x = 7.5 mm (nodes on the line count as on the +x side)
    a_side, b_side = x[None] >= 7.5e-3 - 1e-12, xb >= 7.5e-3 - 1e-12
    crossing = (a_side != b_side) & lat.bond_exists
    with np.errstate(invalid="ignore", divide="ignore"):
        t = (7.5e-3 - x[None]) / (xb - x[None])
    y_cross = y[None] + t * (yb - y[None])
    in_notch = (y_cross >= 13.8e-3 - 1e-12) | (y_cross <= 1.2e-3 + 1e-12)
    assert np.array_equal(cut, crossing & in_notch)
    assert np.all(model.bonds.initial_code[cut] == 0)
    assert np.count_nonzero(cut) > 0


def test_rayleigh_speed_and_crack_speed():
    c_r = rayleigh_speed(9.584e9, 917.0)
    assert 1700 < c_r < 1900  # DESIGN.md: about 1.8 km/s
    t = np.linspace(0, 5e-6, 101)
    ext = np.clip(t - 1e-6, 0, None) * 1000.0  # a crack running at 1 km/s from t = 1 us
    v = crack_speeds(t, ext, 0.5e-6)
    assert np.nanmax(v) == pytest.approx(1000.0, rel=1e-9)
    assert np.isnan(v[0])


def test_grain_boundary_share_counts_cross_grain_bonds():
    model = build_model(fracture_case(40))
    from icepd.analysis.metrics import grain_boundary_share
    from icepd.model.bonds import neighbour_values

    g_j = neighbour_values(model.lattice, model.grain, fill=-1)
    alive = model.bonds.initial_code != 0
    expected = np.count_nonzero(alive & (g_j != model.grain[None]) & (g_j >= 0)) / np.count_nonzero(alive)
    assert grain_boundary_share(model) == pytest.approx(expected)
    kinds = model.bonds.kind_table[model.bonds.initial_code]
    assert np.array_equal(kinds == KIND_GRAIN_BOUNDARY, alive & (g_j != model.grain[None]))


def test_broken_by_class_counts_pairs_broken_since_t0():
    """The compiled census agrees with NumPy masks; pre-crack bonds are not counted."""
    from icepd.analysis.metrics import broken_by_class

    model = build_model(fracture_case(40))
    b = model.bonds
    rng = np.random.default_rng(5)
    pick = (rng.random(b.code.shape) < 0.02) & (b.code != 0)
    b.code[pick | model.lattice.stencil.mirror(pick)] = 0  # break both copies of each picked bond
    broken = (b.initial_code != 0) & (b.code == 0)
    gb = b.kind_table[b.initial_code] == KIND_GRAIN_BOUNDARY
    n_gb, n_int = broken_by_class(model)
    assert n_gb == np.count_nonzero(broken & gb) // 2 > 0
    assert n_int == np.count_nonzero(broken & ~gb) // 2 > 0
    assert np.count_nonzero(b.precrack_cut) > 0  # cut at t = 0, so not "broken during the run"


@pytest.mark.slow
@pytest.mark.parametrize("gbc,bound", [(0.5, "above"), (2.0, "below")])
def test_intergranular_targets_at_n200(tmp_path, gbc, bound):
    """Issue target: at N = 200 the intergranular fraction is at least twice the plate's
    share of grain-boundary bonds for GBC = 0.5 and at most half of it for GBC = 2."""
    result = icepd.run(fracture_case(200, f"material.gbc={gbc}"), None)
    s = result.summary
    if bound == "above":
        assert s["intergranular_fraction"] >= 2 * s["gb_bond_share"]
    else:
        assert s["intergranular_fraction"] <= 0.5 * s["gb_bond_share"]
    assert s["energy_balance_error"] < 0.02
