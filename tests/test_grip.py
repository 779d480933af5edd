"""Roller grips (``bc.I.layers = false``): a tension specimen's strength is the ice's, not the grip's.

The softening tension specimen of tests/conftest.py (10 x 10 mm, trilinear, f_t = 2 MPa, Gc = 1 J/m^2)
held and pulled through virtual layers (``grip = "layers"``) fails near a grip corner: the layers are
rows of material held at one u_y, and through their bonds they restrain the Poisson contraction of
the rows next to them.  With ``layers = false`` the conditions act on the bottom and top real rows
(``grip = "roller"``), which contract freely.  Numbers and commands: docs/softening.md, "Roller grips".
"""

from __future__ import annotations

import copy

import numpy as np
import pytest

from conftest import TENSION, TENSION_F_T, TENSION_GC, make_case, tension_case, tension_summary
from icepd.case import CaseError
from icepd.model import build_model
from icepd.solvers.quasistatic import unit_solution
from icepd.solvers.quasistatic_problem import set_up

CORRECTED = {"grid.surface_correction": True}


def first_failure(case) -> tuple[float, float, tuple[float, float]]:
    """The linear specimen up to its first bond failure (one solve on the intact bonds):
    ``(strength, concentration, position)``: the force (over the width x thickness) at which the
    most stretched bond reaches its strength stretch, over f_t; that bond's stretch over the mean
    stretch of the vertical bonds of the 3 x 3 nodes at the centre; the bond's first node (x, y), m."""
    model = build_model(case)
    problem = set_up(
        model,
        load_steps=1,
        break_band=0.0,
        max_solves=1,
        stop_force_fraction=0.0,
        breaking=True,
        snapshot_every=0,
        cascade="global",
    )
    bonds = problem.bonds
    unit = unit_solution(problem, np.ones(bonds.count, dtype=bool))
    stretch = unit.elongation * problem.inverse_length
    ratio = stretch * problem.inverse_critical_stretch
    worst = int(np.argmax(ratio))
    force = abs(unit.force) / ratio[worst]
    st, (ny, nx) = model.lattice.stencil, model.lattice.shape
    centre = (st.di[bonds.k] == 0) & (st.dj[bonds.k] == 1)
    centre &= (np.abs(bonds.iy - ny // 2) <= 1) & (np.abs(bonds.ix - nx // 2) <= 1)
    x, y = model.lattice.coordinates
    where = (float(x.ravel()[bonds.i[worst]]), float(y.ravel()[bonds.i[worst]]))
    strength = force / (case.plate.lx * case.plate.thickness) / TENSION_F_T
    return strength, float(stretch[worst] / stretch[centre].mean()), where


# --------------------------------------------------------------------------- the condition


def test_roller_grip_acts_on_the_real_rows_without_layers():
    """``layers = false`` on the bottom (fixed y) and top (displacement y) conditions: no virtual
    layers at those edges (the lattice is the 25 x 25 real nodes), the conditions hold the bottom and
    top real rows, only in y (u_x of the rows is free), their bonds are no-fail, and the run reports
    the rows' reactions, which balance."""
    case = tension_case(25, grip="roller")
    model = build_model(case)
    lat, loads = model.lattice, model.loads
    assert lat.shape == (25, 25) and lat.real.all()
    bottom, top = loads.condition("bottom").mask, loads.condition("top").mask
    assert np.array_equal(bottom, lat.edge_row("bottom")) and np.array_equal(top, lat.edge_row("top"))
    assert loads.displaced[1][top].all() and not loads.displaced[0].any()
    assert loads.held[1][bottom].all() and np.count_nonzero(loads.held[0]) == 1  # the pin
    assert loads.no_fail[bottom].all() and loads.no_fail[top].all()
    assert loads.reaction_edges == ()
    layered = build_model(tension_case(25))
    assert layered.lattice.shape == (31, 25) and layered.loads.reaction_edges == ("bottom", "top")


@pytest.mark.parametrize(
    "condition, message",
    [
        (
            {"type": "traction", "edge": "left", "component": "x", "value": 1.0e3},
            r"bc\.3\.layers: only for type = 'fixed', 'velocity' or 'displacement' on an edge .* type = 'traction'",
        ),
        (
            {"type": "fixed", "region": {"box": [0.0, 0.001, 0.004, 0.006]}, "components": ["x"]},
            r"bc\.3\.layers: .* not for type = 'fixed' on a region",
        ),
    ],
)
def test_layers_only_for_kinematic_conditions_on_an_edge(condition, message):
    """``layers`` on a traction (it acts on the real row anyway) or on a region: refused, naming the key."""
    data = copy.deepcopy(TENSION)
    data["bc"].append({**condition, "layers": False})
    with pytest.raises(CaseError, match=message):
        make_case(data)


def test_one_edge_has_layers_or_not():
    """Two conditions on one edge, one on its layers and one on its real row: refused, naming both."""
    data = copy.deepcopy(TENSION)
    data["bc"][0]["layers"] = False
    data["bc"].append({"type": "fixed", "edge": "bottom", "components": ["x"]})
    with pytest.raises(CaseError, match=r"bc\.3\.layers: true here but false for bc\.0 on the same bottom edge"):
        make_case(data)


# --------------------------------------------------------------------------- the grip's corner


def test_layered_grip_concentrates_at_its_corner_the_roller_does_not():
    """The first bond to fail, linear solves, surface correction on.  Layers: a vertical bond 2-3
    nodes from a corner where a free edge meets the pulled layers; the force at its failure 0.9735 /
    0.9529 f_t at 25^2 / 50^2 (100^2: 0.9392), its stretch 1.0195 / 1.0437 (1.0603) x the centre's:
    the concentration sharpens with the grid.  Rollers: 1.0028 / 0.9905 f_t (100^2: 0.9836), 1.0054 /
    1.0113 (1.0155) x the centre's."""
    layered = [first_failure(tension_case(n, **CORRECTED)) for n in (25, 50)]
    rollers = [first_failure(tension_case(n, grip="roller", **CORRECTED)) for n in (25, 50)]
    assert [s for s, _, _ in layered] == pytest.approx([0.97348, 0.95289], abs=2e-4)
    assert [c for _, c, _ in layered] == pytest.approx([1.01952, 1.04372], abs=2e-4)
    assert [s for s, _, _ in rollers] == pytest.approx([1.00277, 0.99047], abs=2e-4)
    assert [c for _, c, _ in rollers] == pytest.approx([1.00545, 1.01129], abs=2e-4)
    for (_, _, (x, y)), n in zip(layered, (25, 50)):  # within 3 cells of the top right grip corner
        dx = 0.010 / n
        assert 0.010 - x < 3 * dx and 0.010 - y < 3 * dx
    assert layered[1][1] - layered[0][1] > 2 * (rollers[1][1] - rollers[0][1])


# --------------------------------------------------------------------------- the strength goal


def test_roller_tension_strength_is_f_t():
    """Quasi-static to complete failure, 25 x 25 (delta = 1.2 mm), roller grips: 1.00277 f_t with the
    surface correction (layers: 0.98490), 0.93730 f_t without (layers: 0.94594; the free sides' skin
    effect, apparent modulus 0.92 E).  The peak is the first bond failure (the linear solve above)."""
    on = tension_summary(25, 2.0e-5, "roller", **CORRECTED, **{"solver.load_steps": 80})
    off = tension_summary(25, 1.0e-5, "roller")
    assert on["strength"] / TENSION_F_T == pytest.approx(1.00277, abs=5e-4)
    assert off["strength"] / TENSION_F_T == pytest.approx(0.93730, abs=5e-4)
    assert on["complete_failure"] and off["complete_failure"]
    assert on["dissipated_energy"] >= TENSION_GC * 0.010 * 0.001


def test_shipped_roller_case_is_the_specimen():
    """cases/tension_softening.toml is this specimen with the correction: the same 1.00277 f_t."""
    from icepd.case import load_case
    from icepd.driver.runner import run

    s = run(load_case("tension_softening")).summary
    assert s["strength"] / TENSION_F_T == pytest.approx(1.00277, abs=5e-4)
    assert s["complete_failure"]


@pytest.mark.slow
def test_roller_tension_strength_at_half_and_a_quarter_of_the_horizon():
    """dx and delta halved twice (50^2, 100^2 nodes; delta = 0.6, 0.3 mm), surface correction on:
    0.99047 and 0.98363 f_t (25^2: 1.00277), all within 5% of f_t and the three within 2% of each
    other (layers: 0.98490 / 0.96373 / 0.94115, the 100^2 one outside 5%).  About 4.5 min."""
    strengths = [
        tension_summary(n, 2.0e-5, "roller", **CORRECTED, **{"solver.load_steps": 80})["strength"] / TENSION_F_T
        for n in (50, 100)
    ]
    assert strengths == pytest.approx([0.99047, 0.98363], abs=5e-4)
    assert all(abs(s - 1.0) < 0.05 for s in strengths)
    assert max(strengths + [1.00277]) / min(strengths + [1.00277]) < 1.02


def test_dynamic_runs_drive_the_real_rows():
    """A dynamic run (conftest's PULLED plate, 30 x 30) pulled apart by its left and right real
    columns at -/+0.5 m/s (``layers = false``): no virtual layers, the columns move at exactly their
    velocity (u_x = v t), the history reports their reactions by edge name (the force the plate exerts on them,
    as for layers), and the energy balance
    holds (measured error 1.56e-5)."""
    from conftest import PULLED

    data = copy.deepcopy(PULLED)
    data["bc"] = [
        {"type": "velocity", "edge": "left", "component": "x", "value": -0.5, "layers": False},
        {"type": "velocity", "edge": "right", "component": "x", "value": 0.5, "layers": False},
    ]
    case = make_case(data, **{"solver.steps": 200})
    from icepd.driver.runner import run

    res = run(case)
    assert res.model.lattice.shape == (30, 30) and np.all(res.region == 0)
    t = case.solver.steps * case.solver.dt
    right = res.x[:, 0] == res.x[:, 0].max()
    assert res.u[right, 0] == pytest.approx(0.5 * t, rel=1e-12)
    assert {"reaction_left_x", "reaction_right_x"} <= set(res.history)
    # the force the plate exerts on each pulled column (the layers' sign): inwards
    assert res.history["reaction_right_x"][-1] < 0 < res.history["reaction_left_x"][-1]
    assert res.summary["energy_balance_error"] < 1e-4
