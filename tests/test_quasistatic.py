"""Quasi-static fracture (solver.kind = 'quasistatic'): Griffith, elastic stiffness, load steps, bad input."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from icepd.case import CaseError, case_from_dict, load_case
from icepd.cli import main as cli_main
from icepd.driver.runner import run
from icepd.model import build_model

CASES = Path(__file__).resolve().parents[1] / "cases"
E, GC = 9.584e9, 2.6182


def griffith_stress(a: float, width: float) -> float:
    """Critical remote stress (Pa) of a central crack 2a in a strip of width W (plane stress),
    Feddersen's width correction K = sigma sqrt(pi a) sqrt(sec(pi a / W))."""
    return math.sqrt(E * GC / (math.pi * a)) / math.sqrt(1.0 / math.cos(math.pi * a / width))


def center_crack(nx: int, *extra: str):
    return load_case(CASES / "center_crack.toml", [f"grid.nx={nx}", f"grid.ny={2 * nx}", *extra])


def critical_stress(case) -> tuple[float, dict]:
    result = run(case)
    s = result.summary
    return s["peak_force"] / (case.plate.lx * case.plate.thickness), s


def test_griffith_coarse():
    """delta = a / 3.3 (nx = 40): the horizon is a third of the half crack, a coarse check that the
    solver, the crack and the strength measure hang together; measured 1.07x Griffith here, 1.13x at
    delta = a / 10 with delta = 3 dx, 0.98x with delta = 4 dx (docs/strength.md).  Bound: 20%."""
    case = center_crack(40)
    sigma, s = critical_stress(case)
    theory = griffith_stress(0.0125, case.plate.lx)
    assert s["strength"] == pytest.approx(sigma, rel=1e-12)  # strength.measure = tension, gross section
    assert abs(sigma / theory - 1.0) < 0.20, (sigma, theory)
    assert s["complete_failure"] and s["unstable_steps"], s  # a centre crack under fixed grips runs unstably


@pytest.mark.slow
@pytest.mark.xfail(
    strict=True,
    reason="measured 1.13x Griffith at delta = a/10 (1.129x at nx = 120, "
    "1.132x at nx = 124): the peak of brittle bonds on the m = 3 lattice exceeds LEFM (first "
    "bond failure at 1.04x, growth in jumps with arrests); the same with single-bond cascades; "
    "with delta = 4 dx it is 1.046x (next test); docs/strength.md 'Griffith'",
)
def test_griffith_fine():
    """delta <= a / 10 (nx = 124: delta = 1.236 mm, a = 12.5 mm): within 10% of Griffith (Feddersen)."""
    case = center_crack(124)
    assert case.horizon <= 0.0125 / 10
    sigma, _ = critical_stress(case)
    theory = griffith_stress(0.0125, case.plate.lx)
    assert abs(sigma / theory - 1.0) < 0.10, (sigma, theory)


@pytest.mark.slow
def test_griffith_fine_horizon_4dx():
    """delta = 4.015 dx <= a / 10 (nx = 162: delta = 1.239 mm): within 10% of Griffith; measured 1.046x
    (about 11 min on 2 cores).  The 13% of delta = 3 dx is the lattice's, not the solver's."""
    case = center_crack(162, "grid.horizon_factor=4.015")
    assert case.horizon <= 0.0125 / 10
    sigma, _ = critical_stress(case)
    theory = griffith_stress(0.0125, case.plate.lx)
    assert abs(sigma / theory - 1.0) < 0.10, (sigma, theory)


def test_peak_force_does_not_depend_on_the_load_step():
    """Failure events are found exactly between steps, so halving the load step (centre crack, 30 x 60)
    changes the peak by < 3%."""
    peaks = [run(center_crack(30, f"solver.load_steps={n}")).summary["peak_force"] for n in (20, 40)]
    assert abs(peaks[1] / peaks[0] - 1.0) < 0.03, peaks


def test_equilibrium_energy_and_bond_state():
    """Reactions balance (no body force); Clapeyron's theorem at every step end: the elastic energy
    summed over the bonds (1/2 sum k e^2) equals half the control force times its displacement (the
    other prescribed components are held at 0), two computations that share only the solution: they
    differ by the CG residual (relative 1e-8) acting on the control dofs, measured 1.7e-7 of the largest
    energy (bound 1e-6); before the first bond breaks the path integral of the work equals that energy
    (the same bound); W >= U + D; and the model's bond state holds the broken bonds (damage and metrics
    see them)."""
    from icepd.analysis.metrics import broken_by_class

    case = center_crack(30, "solver.load_steps=20")
    result = run(case)
    h, s = result.history, result.summary
    total = h["reaction_top_y"] + h["reaction_bottom_y"]  # (the pin's node lies in the bottom layers)
    assert np.all(np.abs(total) <= 1e-6 * np.max(np.abs(h["reaction_top_y"]))), total
    assert np.allclose(h["force"], h["reaction_top_y"])
    bound = 1e-6 * h["elastic_energy"].max()
    assert np.abs(h["elastic_energy"] - 0.5 * h["force"] * h["displacement"]).max() < bound
    intact = (h["broken_interior"] + h["broken_grain_boundary"]) == 0
    assert intact[0] and not intact[-1]
    assert np.abs(h["external_work"][intact] - h["elastic_energy"][intact]).max() < bound
    assert np.all(h["external_work"] >= h["elastic_energy"] + h["dissipated_energy"] - 1e-12 * h["external_work"].max())
    gb, interior = broken_by_class(result.model)
    assert gb + interior == s["broken_bonds"] == h["broken_interior"][-1] > 0
    assert result.damage.max() > 0.3
    assert h["path_force"].max() == pytest.approx(s["peak_force"])


# ------------------------------------------------------------------ elastic stiffness: ADR and FEM

HOLE = {
    "plate": {"lx": 0.02, "ly": 0.04, "thickness": 0.01},
    "grid": {"nx": 30, "ny": 60},
    "material": {"model": "isotropic", "E": E},
    "solver": {"kind": "quasistatic", "kinematics": "linear", "load_steps": 1, "breaking": False},
    "bc": [
        {"name": "bottom", "type": "fixed", "edge": "bottom", "components": ["y"]},
        {"name": "pin", "type": "pin", "at": [0.01, 0.0], "components": ["x"]},
        {"name": "top", "type": "displacement", "edge": "top", "component": "y", "value": 1.0e-6},
    ],
    "cutout": [{"shape": "circle", "center": [0.01, 0.02], "radius": 0.005}],
}


def test_elastic_stiffness_matches_adr():
    """The force-displacement slope equals an ADR solve of the same specimen with the same prescribed
    displacement (the reaction on the top layers) to 1%."""
    from icepd.solvers import solve_static
    from icepd.solvers.quasistatic import conditions

    case = case_from_dict(HOLE)
    qs = run(case).summary
    model = build_model(case)
    res = solve_static(model, linear=True, tolerance=1e-9, quiet=True)
    assert res.converged
    from icepd.solvers.forces import ForceField

    f = ForceField(model, linear=True, breaking=False)(res.u).force
    top = next(c for c in conditions(model) if c.name == "top")
    reaction = -float(f[1][top.mask].sum()) * model.lattice.volume
    k_adr = reaction / 1.0e-6
    assert abs(qs["initial_stiffness"] / k_adr - 1.0) < 0.01, (qs["initial_stiffness"], k_adr)


def fem_stiffness(model, displacement: float) -> float:
    """Plane-stress FEM (scikit-fem; bilinear quads on the cells of the real nodes that exist, biquadratic
    ones differ by 0.3% at nx = 60; E, nu = 1/3): u_y = 0 at y = 0, u_y = ``displacement`` at y = ly,
    u_x pinned at one bottom node; returns the reaction on the top edge over the displacement (N/m)."""
    from skfem import Basis, BilinearForm, ElementQuad1, ElementVector, MeshQuad, asm, condense, solve

    lat, b = model.lattice, model.case.plate.thickness
    cells = lat.real & lat.exists
    iy, ix = np.nonzero(cells)
    iy, ix = iy - lat.offset_y, ix - lat.offset_x
    corners = {}
    quads = []
    for y, x in zip(iy, ix):
        quad = []
        for cy, cx in ((y, x), (y, x + 1), (y + 1, x + 1), (y + 1, x)):
            quad.append(corners.setdefault((cy, cx), len(corners)))
        quads.append(quad)
    pts = np.array(list(corners.keys()), dtype=float)[:, ::-1] * lat.dx  # (x, y)
    mesh = MeshQuad(pts.T, np.array(quads).T)
    basis = Basis(mesh, ElementVector(ElementQuad1()))
    nu = 1.0 / 3.0
    c = E / (1.0 - nu * nu)

    @BilinearForm
    def stiffness(u, v, w):
        eu, ev = 0.5 * (u.grad + u.grad.transpose((1, 0, 2, 3))), 0.5 * (v.grad + v.grad.transpose((1, 0, 2, 3)))
        tr_u, tr_v = eu[0, 0] + eu[1, 1], ev[0, 0] + ev[1, 1]
        shear = eu[0, 0] * ev[0, 0] + eu[1, 1] * ev[1, 1] + 2 * eu[0, 1] * ev[0, 1]
        return c * ((1 - nu) * shear + nu * tr_u * tr_v) * b

    K = asm(stiffness, basis)
    ly = model.case.plate.ly
    top = basis.get_dofs(lambda p: np.isclose(p[1], ly)).all("u^2")
    bottom = basis.get_dofs(lambda p: np.isclose(p[1], 0.0)).all("u^2")
    corner = np.flatnonzero(np.isclose(mesh.p[1], 0.0))
    pin = basis.nodal_dofs[0][corner[np.argmin(np.abs(mesh.p[0, corner] - model.case.plate.lx / 2))]]
    u = np.zeros(basis.N)
    u[top] = displacement
    u = solve(*condense(K, np.zeros(basis.N), x=u, D=np.concatenate([bottom, top, [pin]])))
    return float((K @ u)[top].sum()) / displacement


def test_elastic_stiffness_matches_fem_with_a_hole():
    """The holed specimen in plane-stress FEM (the same cells): stiffness within 3% at 90 x 180 nodes.

    PD is softer near free surfaces (no surface correction; bonds missing within a horizon of the
    edges and of the hole), an error of first order in delta / W: measured 6.6%, 3.5% and 2.5% at
    nx = 30, 60 and 90 with the hole, 1.7% at nx = 90 without it (docs/strength.md)."""
    case = case_from_dict({**HOLE, "grid": {"nx": 90, "ny": 180}})
    qs = run(case).summary
    k_fem = fem_stiffness(build_model(case), 1.0e-6)
    assert abs(qs["initial_stiffness"] / k_fem - 1.0) < 0.03, (qs["initial_stiffness"], k_fem)


def test_static_run_with_displacement_control_only():
    """solver.kind = 'static' with only a displacement condition (ADR): accepted, and its displacements
    equal the quasi-static (sparse direct) solution of the same specimen and condition, an independent
    solver: measured 1.8e-6 of max |u| after 1320 ADR iterations to tolerance 1e-9 (bound 1e-5)."""
    import copy

    data = copy.deepcopy(HOLE)
    data["solver"] = {"kind": "static", "kinematics": "linear", "tolerance": 1e-9, "max_iterations": 400000}
    static = run(case_from_dict(data))
    assert static.summary["converged"]
    quasistatic = run(case_from_dict(HOLE))  # load_steps = 1, no breaking: the elastic solution at u_top
    scale = np.abs(quasistatic.u).max()
    assert np.abs(static.u - quasistatic.u).max() < 1e-5 * scale


# ------------------------------------------------------------------ bad input


def _qs_case(**changes):
    import copy

    data = copy.deepcopy(HOLE)
    for key, value in changes.items():
        node = data
        *parts, last = key.split(".")
        for p in parts:
            node = node[int(p)] if isinstance(node, list) else node.setdefault(p, {})
        if value is None:
            node.pop(last)
        else:
            node[last] = value
    return data


@pytest.mark.parametrize(
    "changes, key",
    [
        (
            {
                "bc": [
                    {"type": "fixed", "edge": "bottom", "components": ["y"]},
                    {"type": "force", "region": {"box": [0.0, 0.02, 0.035, 0.04]}, "component": "y", "value": 10.0},
                ]
            },
            "bc",
        ),
        ({"solver.kinematics": "nonlinear"}, "solver.kinematics"),
        ({"solver.load_steps": 0}, "solver.load_steps"),
        ({"solver.precision": "float32"}, "solver.precision"),
        ({"solver.break_band": 0.7}, "solver.break_band"),
        ({"strength": {"measure": "three_point_bending"}}, "strength.span"),
        ({"strength": {"measure": "tension", "span": 0.1}}, "strength.span"),
    ],
)
def test_bad_quasistatic_input_names_the_key(changes, key):
    with pytest.raises(CaseError) as err:
        case_from_dict(_qs_case(**changes))
    assert str(err.value).startswith(key), str(err.value)


def test_quasistatic_without_displacement_control_message():
    data = _qs_case(
        **{
            "bc": [
                {"type": "fixed", "edge": "bottom", "components": ["y"]},
                {"type": "traction", "edge": "top", "component": "y", "value": 1e6},
            ]
        }
    )
    with pytest.raises(
        CaseError, match="quasi-static runs are displacement-controlled: add a \\[\\[bc\\]\\] type = 'displacement'"
    ):
        case_from_dict(data)


def test_velocity_condition_refused_in_quasistatic():
    data = _qs_case()
    data["bc"].append({"type": "velocity", "edge": "left", "component": "x", "value": 1.0})
    with pytest.raises(CaseError, match=r"^bc\.3\.type: 'velocity' is not supported in quasi-static runs"):
        case_from_dict(data)


def test_cli_exit_2_without_run_directory(tmp_path, capsys):
    out = tmp_path / "run"
    status = cli_main(
        ["run", str(CASES / "center_crack.toml"), "--set", "solver.kinematics=nonlinear", "--out", str(out)]
    )
    assert status == 2
    assert "solver.kinematics" in capsys.readouterr().err
    assert not out.exists()


@pytest.mark.parametrize("cascade", ["global", "local"])
def test_every_step_ends_without_an_overstretched_bond(cascade):
    """Both cascade modes end in an equilibrium where no intact bond is over its critical stretch."""
    from icepd.solvers.quasistatic import solve_quasistatic
    from icepd.solvers.stiffness import bond_list

    case = center_crack(30, f"solver.cascade={cascade}")
    model = build_model(case)
    res = solve_quasistatic(model, load_steps=10, stop_force_fraction=0.0, cascade=cascade)
    bonds = bond_list(model)  # the bonds intact at the end
    u = np.stack([res.u[0].ravel(), res.u[1].ravel()], axis=1).ravel()
    ratio = (bonds.B @ u) / bonds.length / bonds.s0
    assert ratio.max() < 1.0 - 0.5 * case.solver.break_band
    assert res.summary["unstable_steps"] and res.history["broken_interior"][-1] > 0


def test_solve_cap_stops_the_run_with_a_message():
    """solver.max_solves caps the solves of one load step: the run stops there and says why."""
    from icepd.driver.report import quasistatic_lines as report_lines

    result = run(center_crack(30, "solver.max_solves=2"))
    s = result.summary
    assert s["stopped"] is not None and "solver.max_solves = 2" in s["stopped"], s["stopped"]
    assert s["steps_done"] < s["load_steps"] and not s["complete_failure"]
    assert any(line.startswith("STOPPED: ") for line in report_lines(s))
