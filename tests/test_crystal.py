"""The crystal (two-family) bond model: energy equivalence, grain-boundary rule
(Eqs 13-17), grain-boundary strength (Eq 8) and the polycrystal on the grid."""

from __future__ import annotations

import copy
import math

import numpy as np
import pytest

from icepd.case import case_from_dict
from icepd.core import material
from icepd.model import build_model
from icepd.model.bonds import (
    KIND_GRAIN_BOUNDARY,
    KIND_TYPE1,
    KIND_TYPE2,
    direction_index,
    lattice_directions,
    neighbour_values,
)
from icepd.solvers import ForceField

TRACTION = [{"type": "traction", "edge": "top", "component": "y", "value": 600.0e6}]

GRAIN = {
    "plate": {"lx": 1.2e-3, "ly": 1.2e-3, "thickness": 1.0e-3},
    "grid": {"nx": 20, "ny": 20, "horizon_factor": 3.015},
    "material": {"model": "ice"},
    "grains": {"seeds": [[0.6e-3, 0.6e-3]], "theta_deg": 45.0},
    "solver": {"kind": "static", "kinematics": "linear"},
    "bc": TRACTION,
}

TWO_GRAINS = {
    "plate": {"lx": 2.4e-3, "ly": 1.2e-3, "thickness": 1.0e-3},
    "grid": {"nx": 24, "ny": 12, "horizon_factor": 3.015},
    "material": {"model": "ice"},
    "grains": {"seeds": [[0.6e-3, 0.6e-3], [1.8e-3, 0.6e-3]], "theta_deg": [-45.0, 45.0]},
    "solver": {"kind": "static", "kinematics": "linear"},
    "bc": TRACTION,
}


def case(base, **changes):
    """``base`` with ``table.key=value`` changes (None removes the key), validated."""
    data = copy.deepcopy(base)
    for key, value in changes.items():
        table, name = key.split(".")
        if value is None:
            data[table].pop(name, None)
        else:
            data[table][name] = value
    return case_from_dict(data)


# --------------------------------------------------------------------------- (a) energy equivalence

#: The 8 lattice directions of delta = 3.015 dx (degrees, mod 180).
LATTICE_DEG = [
    math.degrees(math.atan2(j, i)) % 180.0
    for i, j in [(1, 0), (2, 1), (1, 1), (1, 2), (0, 1), (-1, 2), (-1, 1), (-2, 1)]
]


def strain_states(theta):
    """Voigt strains [eps_xx, eps_yy, gamma_xy]: axial x, axial y, pure shear, along and across the c-axis."""
    c, s = math.cos(theta), math.sin(theta)
    e = 1e-3
    return {
        "xx": [e, 0.0, 0.0],
        "yy": [0.0, e, 0.0],
        "shear": [0.0, 0.0, e],
        "along c": [e * c * c, e * s * s, 2 * e * c * s],
        "across c": [e * s * s, e * c * c, -2 * e * c * s],
    }


def pd_energy_density(model, iy, ix, eps):
    """W_i = 1/2 sum_j 1/2 c s^2 |xi| w V with the model's own per-bond constants and s = n.eps.n."""
    st, lat = model.lattice.stencil, model.lattice
    c = model.bonds.c_table[model.bonds.code[:, iy, ix]]
    n = np.stack([st.di, st.dj]) / np.hypot(st.di, st.dj)
    s = n[0] ** 2 * eps[0] + n[1] ** 2 * eps[1] + n[0] * n[1] * eps[2]
    return 0.5 * np.sum(0.5 * c * s**2 * st.length * st.weight * lat.volume)


def test_lattice_has_the_eight_directions():
    model = build_model(case(GRAIN))
    assert np.allclose(np.degrees(lattice_directions(model.lattice)), sorted(LATTICE_DEG))


@pytest.mark.parametrize("theta_deg", LATTICE_DEG)
def test_interior_energy_density_equals_continuum(theta_deg):
    """The lattice energy of a full family equals the continuum's 1/2 eps.Q.eps: measured worst 0.51%
    over the 8 lattice angles x 5 strains (the lattice sum of c1 is calibrated on the isotropic
    plate, not per strain); bound 1%."""
    model = build_model(case(GRAIN, **{"grains.theta_deg": theta_deg}))
    theta = math.radians(theta_deg)
    assert model.grain_theta_snapped[0] == pytest.approx(theta, abs=1e-9)  # on a lattice direction: no snapping
    iy, ix = 10, 10  # 10 nodes from every edge: a full family
    assert model.grain[iy, ix] == 0 and np.count_nonzero(model.bonds.code[:, iy, ix]) == 28
    k = model.constants
    q = material.rotated_stiffness(material.reduced_stiffness(k["q11"], k["q22"], k["q12"], k["q12"]), theta)
    kinds = model.bonds.kind_table[model.bonds.code[:, iy, ix]]
    on_axis = direction_index(model.lattice) == np.argmin(np.abs(lattice_directions(model.lattice) - theta))
    assert np.array_equal(kinds == KIND_TYPE2, on_axis)  # type-2 bonds exactly along the c-axis
    for name, eps in strain_states(theta).items():
        eps = np.asarray(eps)
        w_pd = pd_energy_density(model, iy, ix, eps)
        w_continuum = 0.5 * eps @ q @ eps
        assert w_pd == pytest.approx(w_continuum, rel=0.01), name


def test_energy_without_type2_bonds_is_measurably_wrong():
    """The along-c energy needs the type-2 bonds: with c1 alone it is off by (Q11 - Q22)/Q11 = 18%."""
    model = build_model(case(GRAIN))
    iy, ix = 10, 10
    code = model.bonds.code[:, iy, ix]
    c = model.bonds.c_table[code]
    c1_only = np.where(model.bonds.kind_table[code] == KIND_TYPE2, model.constants["c1"], c)
    eps = np.asarray(strain_states(math.pi / 4)["along c"])
    st = model.lattice.stencil
    n = np.stack([st.di, st.dj]) / np.hypot(st.di, st.dj)
    s = n[0] ** 2 * eps[0] + n[1] ** 2 * eps[1] + n[0] * n[1] * eps[2]
    w = 0.25 * np.sum(c1_only * s**2 * st.length * st.weight * model.lattice.volume)
    k = model.constants
    q = material.rotated_stiffness(material.reduced_stiffness(k["q11"], k["q22"], k["q12"], k["q12"]), math.pi / 4)
    assert w < 0.9 * 0.5 * eps @ q @ eps


# --------------------------------------------------------------------------- (b) grain-boundary rule, Eqs 13-17


def test_grain_boundary_c2eq_each_branch_by_hand():
    c1, c2_i, c2_j = 3.0, 6.0, 2.0
    # Eq 14 (only i matches): k1 = c1 = 3, k2 = c1 + c2_i = 9 -> 2*27/12 - 3 = 1.5
    assert material.grain_boundary_c2eq(c1, c2_i, c2_j, True, False) == pytest.approx(1.5)
    # Eq 15 (only j matches): k1 = c1 + c2_j = 5, k2 = c1 = 3 -> 2*15/8 - 3 = 0.75
    assert material.grain_boundary_c2eq(c1, c2_i, c2_j, False, True) == pytest.approx(0.75)
    # Eq 16 (both match): k1 = 5, k2 = 9 -> 2*45/14 - 3 = 24/7
    assert material.grain_boundary_c2eq(c1, c2_i, c2_j, True, True) == pytest.approx(24.0 / 7.0)
    # Eq 17 (neither): exactly 0
    assert material.grain_boundary_c2eq(c1, c2_i, c2_j, False, False) == 0.0
    # elementwise on arrays, in the same order
    got = material.grain_boundary_c2eq(
        c1,
        np.full(4, c2_i),
        np.full(4, c2_j),
        np.array([True, False, True, False]),
        np.array([False, True, True, False]),
    )
    assert np.allclose(got, [1.5, 0.75, 24.0 / 7.0, 0.0]) and got[3] == 0.0
    # both match with equal c2: the harmonic mean of equal stiffnesses is the interior value
    assert material.grain_boundary_c2eq(c1, 4.0, 4.0, True, True) == pytest.approx(4.0)


def offset_index(model, di, dj):
    st = model.lattice.stencil
    return int(np.flatnonzero((st.di == di) & (st.dj == dj))[0])


def crossing_bond(model, di, dj):
    """(k, iy, ix) of a bond from the left grain to the right grain with offset (di, dj), mid-height."""
    k = offset_index(model, di, dj)
    ny, nx = model.lattice.shape
    iy = ny // 2
    gi = model.grain[iy]
    gj = model.grain[iy + dj]
    for ix in range(max(0, -di), min(nx, nx - di)):
        if gi[ix] == 0 and gj[ix + di] == 1:
            return k, iy, ix
    raise AssertionError("no crossing bond")


def test_grain_boundary_constants_on_a_two_grain_model():
    model = build_model(case(TWO_GRAINS, **{"material.gbc": 0.5}))
    b = model.bonds
    c1 = model.constants["c1"]
    c2 = np.asarray(model.constants["c2_by_direction"])
    dirs = np.degrees(lattice_directions(model.lattice))
    d45, d135 = int(np.argmin(np.abs(dirs - 45))), int(np.argmin(np.abs(dirs - 135)))
    assert np.degrees(model.grain_theta_snapped) == pytest.approx([135.0, 45.0])

    def constants(di, dj):
        k, iy, ix = crossing_bond(model, di, dj)
        code = b.code[k, iy, ix]
        return b.c_table[code], b.kind_table[code], b.s0_table[code]

    # +45 deg bond from grain 0 (-45 deg) into grain 1 (+45 deg): only grain 1's axis matches (Eq 14/15)
    c, kind, s0 = constants(1, 1)
    assert kind == KIND_GRAIN_BOUNDARY and s0 == pytest.approx(model.constants["s0_grain_boundary"])
    assert c == pytest.approx(c1 + (2 * c1 * (c1 + c2[d45]) / (2 * c1 + c2[d45]) - c1))
    assert c1 < c < c1 + c2[d45]
    # -45 deg (135 deg) bond across: only grain 0's axis matches, same harmonic value (c2 is per direction)
    c, kind, _ = constants(1, -1)
    assert kind == KIND_GRAIN_BOUNDARY
    assert c == pytest.approx(c1 + 2 * c1 * (c1 + c2[d135]) / (2 * c1 + c2[d135]) - c1)
    # horizontal bond across: neither axis matches, Eq 17c, c2eq = 0
    c, kind, _ = constants(1, 0)
    assert kind == KIND_GRAIN_BOUNDARY and c == c1
    # both copies of every bond agree, and interior bonds keep their grain's constants
    k = offset_index(model, 1, 1)
    iy, ix = 5, 2  # deep inside grain 0 (-45 deg): a +45 bond is type 1
    assert b.kind_table[b.code[k, iy, ix]] == KIND_TYPE1 and b.c_table[b.code[k, iy, ix]] == c1
    k135 = offset_index(model, -1, 1)
    assert b.kind_table[b.code[k135, iy, ix]] == KIND_TYPE2
    assert b.c_table[b.code[k135, iy, ix]] == pytest.approx(c1 + c2[d135])
    st = model.lattice.stencil
    for k in range(st.size):
        kk = st.opposite[k]
        ny, nx = model.lattice.shape
        for iy in range(max(0, -st.dj[k]), min(ny, ny - st.dj[k])):
            row, twin = b.code[k, iy], b.code[kk, iy + st.dj[k]]
            lo, hi = max(0, -st.di[k]), min(nx, nx - st.di[k])
            assert np.array_equal(row[lo:hi], twin[lo + st.di[k] : hi + st.di[k]])


def test_grain_boundary_between_equal_orientations_is_interior_stiffness():
    """Eq 16 with both axes along the bond and equal c2: c = c1 + c2, but still a GB bond (s0_GB)."""
    model = build_model(case(TWO_GRAINS, **{"grains.theta_deg": [45.0, 45.0], "material.gbc": 2.0}))
    b = model.bonds
    c1, c2 = model.constants["c1"], np.asarray(model.constants["c2_by_direction"])
    d45 = int(np.argmin(np.abs(np.degrees(lattice_directions(model.lattice)) - 45)))
    k, iy, ix = crossing_bond(model, 1, 1)
    code = b.code[k, iy, ix]
    assert b.kind_table[code] == KIND_GRAIN_BOUNDARY
    assert b.c_table[code] == pytest.approx(c1 + c2[d45])
    assert b.s0_table[code] == pytest.approx(2.0 * model.constants["s0_interior"])


# --------------------------------------------------------------------------- (c) grain-boundary strength, Eq 8


def first_breaks(gbc):
    """Stretch both grains uniformly, u = s x (every bond has stretch s), in small steps, with the
    force kernel; return (s at the first break, kinds of the bonds broken then, s0 interior)."""
    s0 = 1e-3
    model = build_model(case(TWO_GRAINS, **{"material.gbc": gbc, "material.critical_stretch": s0}))
    field = ForceField(model, linear=False, breaking=True)
    x, y = model.lattice.coordinates
    initial = model.bonds.initial_code.copy()
    for s in np.linspace(0.0, 3.0 * s0, 61)[1:] + 1e-6 * s0:  # never exactly on a critical stretch
        field(np.stack([s * x, s * y]))
        broken = (initial != 0) & (model.bonds.code == 0)
        if broken.any():
            return s, np.unique(model.bonds.kind_table[initial[broken]]), s0
    raise AssertionError("nothing broke")


def test_weak_grain_boundary_breaks_first():
    s, kinds, s0 = first_breaks(0.5)
    assert list(kinds) == [KIND_GRAIN_BOUNDARY]
    assert 0.5 * s0 < s < 0.6 * s0  # at s0_GB = GBC s0, well before the interior's s0


def test_strong_grain_boundary_breaks_last():
    s, kinds, s0 = first_breaks(2.0)
    assert KIND_GRAIN_BOUNDARY not in kinds and set(kinds) <= {KIND_TYPE1, KIND_TYPE2}
    assert s0 < s < 1.1 * s0


# --------------------------------------------------------------------------- (d) the polycrystal on the grid

POLY = {
    "plate": {"lx": 12.0e-3, "ly": 12.0e-3, "thickness": 1.0e-3},
    "grid": {"nx": 60, "ny": 60, "horizon_factor": 3.015},
    "material": {"model": "ice"},
    "grains": {"count": 100, "seed": 3},
    "solver": {"kind": "static", "kinematics": "linear"},
    "bc": [{"type": "fixed", "edge": "bottom", "components": ["x", "y"]}] + TRACTION,
}


def test_same_seed_same_polycrystal_and_grains_cover_the_plate():
    a, b = build_model(case(POLY)), build_model(case(POLY))
    assert np.array_equal(a.polycrystal.seeds, b.polycrystal.seeds)
    assert np.array_equal(a.polycrystal.theta, b.polycrystal.theta)
    assert np.array_equal(a.grain, b.grain) and np.array_equal(a.bonds.code, b.bonds.code)
    other = build_model(case(POLY, **{"grains.seed": 4}))
    assert not np.array_equal(a.polycrystal.seeds, other.polycrystal.seeds)
    # the same seed gives the same grains at another resolution (grains are geometric)
    fine = build_model(case(POLY, **{"grid.nx": 80, "grid.ny": 80}))
    assert np.array_equal(a.polycrystal.seeds, fine.polycrystal.seeds)
    # every node, real and virtual, has the grain of its nearest seed; every grain has nodes
    lat = a.lattice
    x, y = lat.coordinates
    assert a.polycrystal.count == 100 and a.grain.min() >= 0
    pts = np.column_stack([x[lat.exists], y[lat.exists]])
    d2 = ((pts[:, None, :] - a.polycrystal.seeds[None, :, :]) ** 2).sum(axis=2)
    assert np.array_equal(a.grain[lat.exists], np.argmin(d2, axis=1))
    assert set(np.unique(a.grain[lat.real])) == set(range(100))
    # snapped angles are lattice directions, at most half the widest gap (26.57 / 2 deg) away
    diff = np.abs(np.mod(a.polycrystal.theta - a.grain_theta_snapped + np.pi / 2, np.pi) - np.pi / 2)
    assert np.degrees(diff).max() <= 0.5 * math.degrees(math.atan2(1, 2)) + 1e-9
    # bonds between nodes of different grains, and only those, are grain-boundary bonds
    kinds = a.bonds.kind_table[a.bonds.code]
    alive = a.bonds.code != 0
    far_grain = neighbour_values(lat, a.grain, fill=-1)
    assert np.array_equal((kinds == KIND_GRAIN_BOUNDARY) & alive, (far_grain != a.grain[None]) & alive)
