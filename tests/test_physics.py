"""Physics of the engine: statics against elasticity, energy, rigid motions, kernel vs NumPy."""

import numpy as np
import pytest

from conftest import PULLED, UNIAXIAL, make_case
from icepd.kernels import bond_forces
from icepd.kernels.reference import bond_forces_numpy
from icepd.model import build_model
from icepd.solvers import ForceField, solve_dynamic, solve_static


def interior_strain(model, u, margin):
    """Least-squares strains (eps_xx, eps_yy) of nodes farther than ``margin`` from every edge."""
    x, y = model.lattice.coordinates
    p = model.case.plate
    sel = model.lattice.real & (x > margin) & (x < p.lx - margin) & (y > margin) & (y < p.ly - margin)
    a = np.column_stack([x[sel], y[sel], np.ones(sel.sum())])
    gx = np.linalg.lstsq(a, u[0][sel], rcond=None)[0]
    gy = np.linalg.lstsq(a, u[1][sel], rcond=None)[0]
    return gx[0], gy[1]


def test_uniaxial_tension_matches_elasticity():
    """Interior strains of the calibrated plate (60 x 60, linear kinematics) against P / E and
    nu P / E: measured +0.99% and -0.63%; bounds 2% and 1.5%."""
    case = make_case(UNIAXIAL)
    model = build_model(case)
    res = solve_static(model, linear=True, tolerance=1e-8, quiet=True)
    assert res.converged and res.residual < 1e-8
    exx, eyy = interior_strain(model, res.u, 2 * case.horizon)
    P, E, nu = 1.0e6, case.material.E, 1.0 / 3.0
    assert eyy == pytest.approx(P / E, rel=0.02)
    assert -exx == pytest.approx(nu * P / E, rel=0.015)


def test_uncalibrated_lattice_is_measurably_too_soft():
    """Without the lattice-sum calibration (partial volumes on) the plate is about 14% too
    soft, so the elasticity test above can fail: measured 1.171 x P / E, bound 1.1."""
    case = make_case(UNIAXIAL, **{"material.calibrate": False})
    model = build_model(case)
    res = solve_static(model, linear=True, tolerance=1e-8, quiet=True)
    _, eyy = interior_strain(model, res.u, 2 * case.horizon)
    assert eyy > 1.1 * 1.0e6 / case.material.E


def test_undamaged_dynamics_conserves_energy_and_momentum():
    """Velocity Verlet at dt = 2e-9 s (1/11 of the stability bound), 5000 steps: the energy
    balance closes to 5.4e-8 of the largest elastic energy (measured); bound 2e-7."""
    case = make_case(PULLED)
    model = build_model(case)
    res = solve_dynamic(model, dt=2e-9, steps=5000, linear=False, breaking=False, history_every=50, quiet=True)
    h = res.history
    balance = h["kinetic_energy"] + h["elastic_energy"] + h["dissipated_energy"] - h["external_work"]
    assert h["elastic_energy"].max() > 0
    assert np.abs(balance).max() <= 2e-7 * h["elastic_energy"].max()
    # internal forces sum to zero (Newton's third law) at the final state
    f = ForceField(model, linear=False, breaking=False)(res.u).force
    scale = np.abs(f).sum()
    assert abs(f[0].sum()) < 1e-12 * scale and abs(f[1].sum()) < 1e-12 * scale


@pytest.mark.parametrize("motion", ["translation", "rotation"])
def test_rigid_motion_gives_zero_force(motion):
    case = make_case(PULLED, **{"grid.nx": 20, "grid.ny": 20})
    model = build_model(case)
    x, y = model.lattice.coordinates
    if motion == "translation":
        u = np.stack([np.full_like(x, 3e-4), np.full_like(y, -2e-4)])
    else:
        a = 0.3  # rad: a large rotation, exact (not linearised)
        u = np.stack([(np.cos(a) - 1) * x - np.sin(a) * y, np.sin(a) * x + (np.cos(a) - 1) * y])
    f = ForceField(model, linear=False, breaking=True)(u).force
    typical = model.constants["c1"] * 1e-3 * model.lattice.volume * 28  # force density of a 0.1% stretch
    assert np.abs(f).max() < 1e-9 * typical
    assert np.count_nonzero(model.bonds.code) == np.count_nonzero(model.bonds.initial_code)


@pytest.mark.parametrize("linear", [False, True])
def test_numba_kernel_matches_numpy_reference(linear):
    case = make_case(PULLED, **{"grid.nx": 16, "grid.ny": 16})
    model = build_model(case)
    rng = np.random.default_rng(1)
    s0 = model.bonds.s0_table.copy()
    s0[1:] = 2e-3
    u = rng.normal(scale=2e-3 * case.dx, size=(2,) + model.lattice.shape)
    ff = ForceField(model, linear=linear, breaking=True)
    outs = []
    for kernel in (bond_forces, bond_forces_numpy):
        code = model.bonds.initial_code.copy()
        ny, nx = model.lattice.shape
        fx, fy = np.zeros((ny, nx)), np.zeros((ny, nx))
        e, eb, nb = np.zeros(ny), np.zeros(ny), np.zeros(ny, dtype=np.int64)
        kernel(
            u[0],
            u[1],
            code,
            ff.c_table,
            s0,
            ff.di,
            ff.dj,
            ff.xi_x,
            ff.xi_y,
            ff.xi_len,
            ff.weight_volume,
            linear,
            fx,
            fy,
            e,
            eb,
            nb,
        )
        outs.append((fx, fy, code, e, eb, nb))
    (fx, fy, code, e, eb, nb), (rfx, rfy, rcode, re, reb, rnb) = outs
    assert 0 < nb.sum() < np.count_nonzero(model.bonds.initial_code)  # some, not all, bonds broke
    assert np.array_equal(code, rcode) and np.array_equal(nb, rnb)
    scale = np.abs(rfx).max()
    assert np.allclose(fx, rfx, rtol=1e-12, atol=1e-12 * scale) and np.allclose(fy, rfy, rtol=1e-12, atol=1e-12 * scale)
    assert np.allclose(e, re, rtol=1e-12) and np.allclose(eb, reb, rtol=1e-12)


def test_time_step_above_bound_is_refused():
    from icepd.solvers.explicit import StabilityError

    case = make_case(PULLED)
    model = build_model(case)
    bound = model.stable_time_step()
    with pytest.raises(StabilityError, match="solver.dt"):
        solve_dynamic(model, dt=1.5 * bound, steps=1, quiet=True)


def test_velocity_ramp_moves_the_layer_by_the_integral_and_balances_energy():
    """A layer ramped over T moves u = v0 t^2 / (2 T) up to T and v0 (t - T/2) after; the
    energy balance holds as for a step start (measured 1.0e-5 of the external work; bound 3e-5);
    ramp = 0 is the step start, bit for bit."""
    ramp = 80 * 2e-9
    bc = [dict(b) for b in PULLED["bc"]]
    velocity_bcs = [b for b in bc if b["type"] == "velocity"]
    for b in velocity_bcs:
        b["ramp"] = ramp
    model = build_model(make_case(PULLED, **{"bc": bc, "solver.steps": 200}))
    left = model.loads.driven[0] & model.lattice.layer_mask("left")[None][0]
    seen = {}

    def layer_position(model, state):
        seen[state.step] = float(np.mean(state.u[0][left]))
        return {}

    res = solve_dynamic(model, dt=2e-9, steps=200, history_every=10, observers=[layer_position], quiet=True)
    for step, u in seen.items():
        t = step * 2e-9
        expected = -0.5 * (t * t / (2 * ramp) if t <= ramp else t - ramp / 2)
        assert u == pytest.approx(expected, rel=1e-9, abs=1e-18), step
    h = res.history
    balance = h["kinetic_energy"] + h["elastic_energy"] + h["dissipated_energy"] - h["external_work"]
    assert np.abs(balance).max() < 3e-5 * h["external_work"].max() and h["external_work"].max() > 0
    for b in velocity_bcs:
        b["ramp"] = 0.0
    step_start = [
        solve_dynamic(build_model(make_case(PULLED, **extra)), dt=2e-9, steps=50, quiet=True)
        for extra in ({"bc": bc}, {})
    ]
    assert np.array_equal(step_start[0].u, step_start[1].u)


@pytest.mark.parametrize(
    "bad,message",
    [
        ({"ramp": -1e-9}, "ramp: must be a finite time >= 0"),
        ({"type": "fixed", "components": ["x"], "ramp": 1e-9}, "only for type = 'velocity'"),
    ],
)
def test_bad_ramp_is_refused(bad, message):
    from icepd.case import CaseError

    bc = [dict(PULLED["bc"][0], **bad)] + [dict(b) for b in PULLED["bc"][1:]]
    if bad.get("type") == "fixed":
        bc[0].pop("component"), bc[0].pop("value")
    with pytest.raises(CaseError, match=message):
        make_case(PULLED, **{"bc": bc})
