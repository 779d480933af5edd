"""Compressive bond failure (``material.compressive_strength``) and the clearing of crushed ice
(``contact.clear_damage``): the breaking rule, its energies, the energy balance and resume."""

from __future__ import annotations

import signal

import numpy as np
import pytest

from conftest import make_case
from icepd.case import CaseError, case_from_dict
from icepd.core import softening
from icepd.driver.runner import run
from icepd.kernels.bond_force import half_stencil, partial_dissipation
from icepd.kernels.bond_state import damage
from icepd.model import build_model
from icepd.model.softening import softening_dissipation
from icepd.solvers import checkpoint
from icepd.solvers.forces import ForceField
from test_checkpoint import assert_same_results, signal_at

E, FT, FC = 9.584e9, 2.0e6, 10.0e6

BLOCK = {
    "plate": {"lx": 2.0e-3, "ly": 2.0e-3, "thickness": 1.0e-3},
    "grid": {"nx": 20, "ny": 20},
    "material": {"model": "isotropic", "E": E, "Gc": 1.0, "compressive_strength": FC},
    "solver": {"kind": "dynamic", "dt": 1e-8, "steps": 10},
    "bc": [{"type": "fixed", "edge": "left", "components": ["x", "y"]}],
}

# a 30 x 30 mm plate held on its left edge, a 12 mm flat face pushed into its right edge at
# 0.5 m/s: the ice at the face fails in compression and the crushed nodes are cleared
CRUSH = {
    "plate": {"lx": 0.03, "ly": 0.03, "thickness": 0.02},
    "grid": {"nx": 30, "ny": 30},
    "material": {
        "model": "isotropic",
        "E": E,
        "Gc": 1.0,
        "bond_law": "trilinear",
        "tensile_strength": 1.0e6,
        "compressive_strength": FC,
    },
    "solver": {"kind": "dynamic", "dt": 1.5e-7, "steps": 1500, "history_every": 10},
    "bc": [{"type": "fixed", "edge": "left", "components": ["x", "y"]}],
    "indenter": [
        {"shape": "flat", "center": [0.03, 0.015], "width": 0.012, "depth": 0.01, "velocity": [-0.5, 0.0], "ramp": 2e-5}
    ],
    "contact": {"clear_damage": 0.7},
    "output": {"figures": False, "vtu": False},
}


def stretches(model, u):
    """(K, NY, NX) linear stretch of every stored bond for displacements ``u``, and the pair energy
    factor ``|xi| w V^2 / 2`` per offset (m^...: times c s^2 gives J)."""
    lat, st = model.lattice, model.lattice.stencil
    out = np.zeros(model.bonds.code.shape)
    ny, nx = lat.shape
    for k in range(st.size):
        di, dj = int(st.di[k]), int(st.dj[k])
        for iy in range(max(0, -dj), min(ny, ny - dj)):
            ix = np.arange(max(0, -di), min(nx, nx - di))
            eta_x = u[0, iy + dj, ix + di] - u[0, iy, ix]
            eta_y = u[1, iy + dj, ix + di] - u[1, iy, ix]
            out[k, iy, ix] = (di * lat.dx * eta_x + dj * lat.dx * eta_y) / (st.length[k] ** 2)
    pair = 0.5 * st.length * st.weight * lat.volume**2
    return out, pair


def uniaxial_strain(model, strain_y):
    """u = (0, strain_y (y - y_mid)) on the whole grid (a homogeneous field)."""
    y = model.lattice.coordinates[1]
    return np.stack([np.zeros_like(y), strain_y * (y - y.mean())])


@pytest.mark.parametrize("over", [0.999, 1.002])
def test_bonds_break_in_compression_exactly_below_the_compressive_stretch(over):
    """Linear kinematics, a homogeneous strain eps_yy = -over f_c / E: exactly the bonds with
    s < -f_c / E break (the bonds along y first, at eps = f_c / E), and the energy the kernel
    counts for them is their elastic energy c s^2 |xi| w V^2 / 2 (brittle bonds), to round-off."""
    model = build_model(make_case(BLOCK))
    field = ForceField(model, linear=True, breaking=True)
    u = uniaxial_strain(model, -over * FC / E)
    s, pair = stretches(model, u)
    half = half_stencil(model.lattice.stencil.di, model.lattice.stencil.dj)
    code0 = model.bonds.code.copy()
    expect = (code0[half] != 0) & (s[half] < -FC / E)
    _, broken_energy, broken = field.evaluate(u)
    assert broken == int(expect.sum())
    assert (broken > 0) == (over > 1.0)
    assert np.array_equal(model.bonds.code[half] == 0, (code0[half] == 0) | expect)
    c = model.bonds.c_table[code0[half]]
    energy = float(np.sum(np.where(expect, c * s[half] ** 2, 0.0) * pair[half][:, None, None]))
    assert broken_energy == pytest.approx(energy, rel=1e-12, abs=0.0 if broken else 1e-300)


def test_tension_limit_unchanged_by_a_compressive_strength():
    """Pulled (eps_yy = +1.5 s0), the same bonds break with and without f_c: it adds a limit, nothing else."""
    counts = []
    for fc in (None, FC):
        model = build_model(make_case(BLOCK, **{"material.compressive_strength": fc}))
        s0 = model.constants["s0_interior"]
        counts.append(ForceField(model, linear=True, breaking=True).evaluate(uniaxial_strain(model, 1.5 * s0))[1:])
    assert counts[0] == counts[1] and counts[0][1] > 0


@pytest.mark.parametrize("law", ["trilinear", "bilinear"])
def test_partial_dissipation_is_the_envelope_law(law):
    """The kernel's partial dissipation D(h) equals icepd.core.softening.dissipated_work from s0 to the
    final stretch (relative 1e-12 of the envelope area)."""
    s0 = FT / E
    shape = softening.shape_for(law, s0, 40.0 * s0**2)
    sf, a1, b1, a2, b2, _ = (float(t[1]) for t in softening.kernel_tables(np.array([np.inf, s0]), shape))
    h = np.linspace(0.0, sf * 0.9999, 301)
    ours = np.array([partial_dissipation(x, a1, b1, a2, b2) for x in h])
    ref = np.where(h > s0, softening.dissipated_work(np.maximum(h, s0), s0, shape), 0.0)
    assert np.max(np.abs(ours - ref)) <= 1e-12 * shape.area(s0)
    assert ours[-1] > 0.5 * shape.area(s0)


def test_softened_bond_broken_in_compression_takes_its_dissipation_along():
    """Bonds softened in tension and then crushed: the kernel's broken energy is their elastic
    energy at the break plus what they had dissipated, which leaves the intact bonds' share
    (softening_dissipation) -- no energy counted twice or lost."""
    case = make_case(BLOCK, **{"material.bond_law": "trilinear", "material.tensile_strength": FT})
    model = build_model(case)
    field = ForceField(model, linear=True, breaking=True)
    sf = float(model.bonds.break_table[1])
    field.evaluate(uniaxial_strain(model, 0.5 * (FT / E + sf)))  # past the strength, short of the tail
    dissipated_before = softening_dissipation(model.lattice, model.bonds)
    assert dissipated_before > 0
    code0 = model.bonds.code.copy()
    u = uniaxial_strain(model, -1.001 * FC / E)
    _, broken_energy, broken = field.evaluate(u)
    assert broken > 0
    half = half_stencil(model.lattice.stencil.di, model.lattice.stencil.dj)
    s, pair = stretches(model, u)
    gone = (code0[half] != 0) & (model.bonds.code[half] == 0)
    elastic = float(
        np.sum(np.where(gone, model.bonds.c_table[code0[half]] * s[half] ** 2, 0.0) * pair[half][:, None, None])
    )
    released = dissipated_before - softening_dissipation(model.lattice, model.bonds)
    assert released > 0
    assert broken_energy == pytest.approx(elastic + released, rel=1e-10)


def test_uniaxial_compression_fails_near_the_compressive_strength():
    """Dynamic uniaxial compression of a 2 x 2 mm block (edges driven at 0.2 m/s, eps-dot = 200/s):
    the peak stress is 0.93 f_c with brittle bonds (measured 9.34 MPa, f_c = 10 MPa; 9.33 MPa at
    40 x 40, docs/crushing.md); without f_c the block splits by lateral tension at 19.1 MPa."""
    peaks = []
    for fc in (FC, None):
        data = {
            **BLOCK,
            "material": {"model": "isotropic", "E": E, "Gc": 1.0, "compressive_strength": fc},
            "solver": {"kind": "dynamic", "dt": 1e-8, "steps": 1500, "history_every": 10},
            "bc": [
                {"type": "velocity", "edge": "bottom", "component": "y", "value": 0.2, "ramp": 1e-6},
                {"type": "velocity", "edge": "top", "component": "y", "value": -0.2, "ramp": 1e-6},
            ],
            "output": {"figures": False, "vtu": False},
        }
        if fc is None:
            del data["material"]["compressive_strength"]
        r = run(case_from_dict(data), None, background=None)
        stress = -np.array(r.history["reaction_top_y"]) / (2.0e-3 * 1.0e-3)
        peaks.append(float(np.max(-stress)))
    assert 0.9 * FC < peaks[0] < 0.96 * FC
    assert peaks[1] > 1.8 * FC


def test_crushed_ice_is_cleared_with_its_mass_and_energy():
    """The ice at the face is crushed and cleared: the cleared nodes have no bond left, no longer
    move and take no part in the contact; the mass is counted; the energy balance with the cleared
    energy closes to 1.5% (measured 0.0154 with 48 nodes cleared: the O(dt) overshoot of bonds
    breaking in compression, which halves with the step; docs/crushing.md)."""
    case = case_from_dict(CRUSH)
    r = run(case, None, background=None)
    h = r.history
    n = h["cleared_nodes"][-1]
    assert n >= 24
    model = r.model
    vol = model.lattice.volume
    assert h["cleared_mass"][-1] == pytest.approx(n * model.density * vol, rel=1e-12)
    assert h["cleared_energy"][-1] > 0
    assert max(h["indenter_0_load"]) > 0
    assert r.summary["energy_balance_error"] < 0.02
    cleared = damage(model.lattice, model.bonds) >= 0.999999
    assert int(np.count_nonzero(cleared & model.lattice.real)) >= n


def test_crushing_run_resumes_bit_for_bit(tmp_path):
    """Stopped by SIGTERM after some ice was cleared, the resumed run equals the straight one."""
    case = case_from_dict({**CRUSH, "solver": {**CRUSH["solver"], "steps": 900}})
    straight = run(case, tmp_path / "straight", background=None)
    assert straight.history["cleared_nodes"][-1] > 0
    out = tmp_path / "stopped"
    with pytest.raises(checkpoint.Interrupted):
        run(case, out, observers=[signal_at(600, signal.SIGTERM)], background=None)
    ck = checkpoint.load(checkpoint.checkpoint_path(out))
    assert ck.history["cleared_nodes"][-1] > 0
    run(case, out, resume=True, background=None)
    assert assert_same_results(tmp_path / "straight", out) > 20


@pytest.mark.parametrize(
    "changes, key",
    [
        ({"solver.breaking": False}, "material.compressive_strength"),
        ({"material.compressive_strength": -1.0}, "material.compressive_strength"),
        ({"contact.clear_damage": 1.5}, "contact.clear_damage"),
        ({"contact.clear_damage": 0.0}, "contact.clear_damage"),
        ({"contact.clear_every": 0}, "contact.clear_every"),
    ],
)
def test_bad_crushing_input_names_the_key(changes, key):
    with pytest.raises(CaseError, match=key.replace(".", r"\.")):
        make_case(CRUSH, **changes)


@pytest.mark.parametrize("name", ["center_crack", "uniaxial"])
def test_compressive_strength_refused_outside_dynamic_runs(name):
    """Quasi-static and static solves would ignore it: refused, naming the key and the solver."""
    import icepd

    with pytest.raises(CaseError, match=r"material\.compressive_strength: .*dynamic"):
        icepd.load_case(name, ["material.compressive_strength=1e7"])


# --------------------------------------------------------------------------- crushed bonds (material.crushed_strength)

FR = 2.0e6


def crushed_block(**changes):
    return make_case(BLOCK, **{"material.crushed_strength": FR, **changes})


def test_crushed_bond_is_elastic_perfectly_plastic_without_tension():
    """One strain path through the kernel (linear bonds): squeezed past -f_c/E the bonds along y are
    crushed, not broken (codes kept, damaged); squeezed further they carry the residual -f_r/E
    (force factor e / s), unloaded they go back elastically from their plastic stretch, and pulled
    open they carry nothing; the elastic energy is c e^2 |xi| w V^2 / 2 of the elastic stretch."""
    model = build_model(crushed_block())
    field = ForceField(model, linear=True, breaking=True)
    half = half_stencil(model.lattice.stencil.di, model.lattice.stencil.dj)
    code0 = model.bonds.code.copy()
    _, crushed_energy, crushed = field.evaluate(uniaxial_strain(model, -1.002 * FC / E))
    assert crushed > 0
    twin = model.bonds.classes  # crushed, not broken: both copies get their class's twin code
    assert np.array_equal(model.bonds.code, np.where(model.bonds.plastic < 0, code0 + twin, code0))
    hit = model.bonds.plastic[half] < 0
    assert int(hit.sum()) == crushed
    assert damage(model.lattice, model.bonds).max() > 0.0
    sr = FR / E
    s, pair = stretches(model, uniaxial_strain(model, -1.002 * FC / E))
    c = model.bonds.c_table[code0[half]]
    # the energy the crushing dissipated: what the bond held less what it keeps at the residual
    expect = float(np.sum(np.where(hit, c * (s[half] ** 2 - sr**2), 0.0) * pair[half][:, None, None]))
    assert crushed_energy == pytest.approx(expect, rel=1e-12)
    first = hit.copy()
    for strain, check in [
        (-1.5 * FC / E, lambda e: np.allclose(e, -sr, rtol=1e-12)),  # further: plastic flow at the residual
        (-1.4 * FC / E, lambda e: np.all((e > -sr) & (e < 0))),  # back a little: elastic from the plastic stretch
        (+0.5 * FC / E, lambda e: np.all(e == 0.0)),  # pulled open: no tension
    ]:
        before = model.bonds.plastic[half] < 0
        u = uniaxial_strain(model, strain)
        elastic, _, more = field.evaluate(u)  # more bonds, at angles, are crushed on the way
        s, pair = stretches(model, u)
        p = model.bonds.plastic[half]
        new = (p < 0) & ~before
        e = np.where(before, np.minimum(s[half] - p, 0.0), np.where(new, 0.0, s[half]))
        assert check(e[first])
        energy = float(np.sum(np.where(code0[half] != 0, c * e**2, 0.0) * pair[half][:, None, None]))
        assert elastic == pytest.approx(energy, rel=1e-10)


def test_confined_block_keeps_a_residual_strength_and_the_energy_balance():
    """Confined compression of the block (sides held across the load, 0.2 m/s at the top and
    bottom): after crushing at f_c (peak 10.95 MPa at 5.4 us) the block still carries 2.9-5.2 MPa
    from 12 us on (f_r = 2 MPa on the bonds along the load; the lateral bonds carry the rest) where
    broken bonds leave -1.8 to 2.5 MPa; the energy balance with the plastic work closes to 4.7e-3."""
    data = {
        **BLOCK,
        "material": {**BLOCK["material"], "crushed_strength": FR},
        "solver": {"kind": "dynamic", "dt": 4e-9, "steps": 5000, "history_every": 20},
        "bc": [
            {"type": "velocity", "edge": "bottom", "component": "y", "value": 0.2, "ramp": 1e-6},
            {"type": "velocity", "edge": "top", "component": "y", "value": -0.2, "ramp": 1e-6},
            {"type": "fixed", "edge": "left", "components": ["x"]},
            {"type": "fixed", "edge": "right", "components": ["x"]},
        ],
        "output": {"figures": False, "vtu": False},
    }
    r = run(case_from_dict(data), None, background=None)
    stress = np.array(r.history["reaction_top_y"]) / (2.0e-3 * 1.0e-3)
    late = stress[np.array(r.history["time"]) > 12e-6]
    assert stress.max() > 0.9 * FC
    assert 1.0 * FR < late.min() and late.max() < 0.6 * FC
    assert r.summary["energy_balance_error"] < 6e-3


def test_crushing_with_crushed_bonds_resumes_bit_for_bit(tmp_path):
    """The plastic stretches are state: a run stopped after bonds were crushed resumes to the same bits."""
    data = {**CRUSH, "material": {**CRUSH["material"], "crushed_strength": FR}, "contact": {}}
    data["solver"] = {**CRUSH["solver"], "steps": 900}
    case = case_from_dict(data)
    straight = run(case, tmp_path / "straight", background=None)
    assert straight.summary["broken_bonds"] > 0
    out = tmp_path / "stopped"
    with pytest.raises(checkpoint.Interrupted):
        run(case, out, observers=[signal_at(600, signal.SIGTERM)], background=None)
    run(case, out, resume=True, background=None)
    assert assert_same_results(tmp_path / "straight", out) > 20


@pytest.mark.parametrize(
    "changes, key",
    [
        ({"material.compressive_strength": None}, "material.crushed_strength"),
        ({"material.crushed_strength": 2 * FC}, "material.crushed_strength"),
        ({"solver.precision": "float32"}, "material.crushed_strength"),
    ],
)
def test_bad_crushed_strength_names_the_key(changes, key):
    with pytest.raises(CaseError, match=key.replace(".", r"\.")):
        crushed_block(**changes)


def test_crushing_frequency_and_load_drops_of_a_known_record():
    """A saw-tooth load of 400 Hz over 50 ms on a rising trend: frequency 400 Hz (the trend and
    the record length do not count), 20 drops; a constant load: no drops."""
    from icepd.analysis.contact import crushing_frequency, load_drops

    dt = 1e-5
    t = np.arange(5000) * dt
    load = 1000.0 + 2e4 * t + 500.0 * ((t * 400.0) % 1.0)
    assert crushing_frequency(load, dt) == pytest.approx(400.0, rel=0.01)
    assert load_drops(load) == 20 - 1  # the last tooth's peak ends the record
    assert load_drops(np.full(100, 5.0)) == 0
