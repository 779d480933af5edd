"""The fitted crystal law (material.crystal = "fitted", issue 11): bond constants per
lattice direction at the grains' exact angles, fitted to the nearest Cauchy tensor."""

from __future__ import annotations

import copy
import math
from pathlib import Path

import numpy as np
import pytest

import icepd
import test_crystal
from conftest import assert_matches_table_float, fig16_row
from icepd.case import CaseError, case_from_dict
from icepd.core import material
from icepd.driver.runner import info
from icepd.model import build_model, crystal_fit
from icepd.model.bonds import KIND_GRAIN_BOUNDARY, KIND_TYPE1, direction_index, lattice_directions

TRACTION = test_crystal.TRACTION
# the crystal tests' one- and two-grain plates with the fitted law (and angles off the lattice)
GRAIN = {
    **test_crystal.GRAIN,
    "material": {"model": "ice", "crystal": "fitted"},
    "grains": {"seeds": [[0.6e-3, 0.6e-3]], "theta_deg": 30.0},
}
TWO_GRAINS = {
    **test_crystal.TWO_GRAINS,
    "material": {"model": "ice", "crystal": "fitted"},
    "grains": {"seeds": [[0.6e-3, 0.6e-3], [1.8e-3, 0.6e-3]], "theta_deg": [-45.0, 17.0]},
}
case = test_crystal.case


def node_energy(model, iy, ix, eps):
    """W_i = 1/2 sum_j 1/2 c s^2 |xi| w V with the model's own per-bond constants and s = n.eps.n."""
    st, lat = model.lattice.stencil, model.lattice
    c = model.bonds.c_table[model.bonds.code[:, iy, ix]]
    n = np.stack([st.di, st.dj]) / np.hypot(st.di, st.dj)
    s = n[0] ** 2 * eps[0] + n[1] ** 2 * eps[1] + n[0] * n[1] * eps[2]
    return 0.5 * np.sum(0.5 * c * s**2 * st.length * st.weight * lat.volume)


def target(model, theta):
    return material.rotated_stiffness(material.reduced_stiffness(*model.constants["q_represented"]), theta)


def strains(theta):
    c, s, e = math.cos(theta), math.sin(theta), 1e-3
    return [
        [e, 0, 0],
        [0, e, 0],
        [0, 0, e],
        [e * c * c, e * s * s, 2 * e * c * s],
        [e * s * s, e * c * c, -2 * e * c * s],
        [0.7 * e, -0.2 * e, 0.5 * e],
    ]


# --------------------------------------------------------------------------- energy equivalence


def test_interior_energy_density_equals_the_fitted_tensor_at_20_angles():
    """Issue: within 0.5 % for 20 angles in [0, pi); the fit is exact: measured worst 6.3e-11, bound
    1e-9 (the floor for derived floats on other CPUs)."""
    worst = 0.0
    for theta_deg in np.linspace(0.0, 180.0, 20, endpoint=False) + 1.3:  # 1.3, 10.3, ...: off the lattice
        model = build_model(case(GRAIN, **{"grains.theta_deg": float(theta_deg)}))
        theta = math.radians(theta_deg)
        iy, ix = 10, 10
        assert np.count_nonzero(model.bonds.code[:, iy, ix]) == 28
        q = target(model, theta)
        for eps in map(np.asarray, strains(theta)):
            w_pd, w_q = node_energy(model, iy, ix, eps), 0.5 * eps @ q @ eps
            worst = max(worst, abs(w_pd / w_q - 1.0))
    assert worst < 1e-9, worst


@pytest.mark.parametrize("factor, family", [(4.015, 48), (5.015, 80)])
def test_fitted_law_at_larger_horizons(factor, family):
    """At delta = 4.015 dx and 5.015 dx (more lattice directions, more bonds per family) the fitted
    constants still give the target tensor's energy at 20 off-lattice angles x 6 strains: measured
    worst 3.6e-11 and 2.3e-11 (6.3e-11 at 3.015 dx; the fit's own residual is 3.3e-11 and 2.0e-11);
    bound 1e-9, the floor for derived floats on other CPUs."""
    worst = 0.0
    for theta_deg in np.linspace(0.0, 180.0, 20, endpoint=False) + 1.3:
        model = build_model(case(GRAIN, **{"grid.horizon_factor": factor, "grains.theta_deg": float(theta_deg)}))
        assert model.constants["fit_residual_max"] < 1e-9
        iy, ix = 10, 10  # 10 nodes from every edge: a full family for delta <= 5.015 dx
        m2 = factor * factor
        full = sum(1 for i in range(-5, 6) for j in range(-5, 6) if 0 < i * i + j * j <= m2)
        assert np.count_nonzero(model.bonds.code[:, iy, ix]) == full == family
        theta = math.radians(theta_deg)
        q = target(model, theta)
        for eps in map(np.asarray, strains(theta)):
            worst = max(worst, abs(node_energy(model, iy, ix, eps) / (0.5 * eps @ q @ eps) - 1.0))
    assert worst < 1e-9, worst


def test_represented_q_is_the_nearest_cauchy_tensor_of_gammon_ice():
    model = build_model(case(GRAIN))
    q11, q22, q12, q66 = material.gammon_q()
    given = model.constants["q_given"]
    assert given[2:] == [q12, q66] and given[:2] == [12.624e9, 10.328e9]
    rep = model.constants["q_represented"]
    assert rep[2] == rep[3] == pytest.approx((q12 + 2 * q66) / 3) and rep[2] == pytest.approx(2.954e9, rel=1e-3)
    # nearest in the tensor Frobenius norm: moving q either way is farther
    qg = material.reduced_stiffness(*given)
    dist = [
        crystal_fit.tensor_distance(qg, material.reduced_stiffness(given[0], given[1], q, q))
        for q in (rep[2] - 1e7, rep[2], rep[2] + 1e7)
    ]
    assert dist[1] < dist[0] and dist[1] < dist[2]
    assert model.constants["q_distance"] == pytest.approx(dist[1] / crystal_fit.tensor_norm(qg))
    assert model.constants["fit_residual_max"] < 1e-8


# --------------------------------------------------------------------------- the constants


def lattice():
    return build_model(case(GRAIN)).lattice


def test_constants_non_negative_continuous_and_pi_periodic():
    lat = lattice()
    q = material.reduced_stiffness(*crystal_fit.nearest_cauchy(*material.gammon_q()))
    theta = np.linspace(0.0, math.pi, 181)
    c, res = crystal_fit.fit_grain_constants(lat, q, theta)
    c_pi, _ = crystal_fit.fit_grain_constants(lat, q, theta + math.pi)
    c_neg, _ = crystal_fit.fit_grain_constants(lat, q, theta - 3 * math.pi)
    assert np.all(c > 0) and res.max() < 1e-8
    assert np.allclose(c_pi, c, rtol=1e-9, atol=0) and np.allclose(c_neg, c, rtol=1e-9, atol=0)
    assert np.allclose(c[-1], c[0], rtol=1e-9)  # theta = pi is theta = 0
    # continuous in theta: 1 degree steps move no constant by more than a few percent of the largest
    assert np.abs(np.diff(c, axis=0)).max() < 0.05 * c.max()


def test_best_non_negative_fit_where_no_exact_one_exists():
    """A strongly anisotropic Q between lattice directions cannot be matched with c >= 0:
    the law returns the best non-negative fit (never a negative constant) and says how far off it is."""
    from scipy.optimize import nnls

    angles = lattice_directions(lattice())
    q = material.reduced_stiffness(100e9, 1e9, 9e9, 9e9)
    t = material.rotated_stiffness(q, math.radians(13.0))
    x, rel = crystal_fit.fit_directions(angles, t)
    assert np.all(x >= 0) and rel > 1e-2
    w = np.sqrt([1, 1, 6, 4, 4])[:, None]
    a, b = w * crystal_fit.direction_basis(angles), w[:, 0] * crystal_fit.symmetric_components(t)
    best = nnls(a, b)[1] / np.linalg.norm(b)  # the unregularised minimum residual
    assert rel == pytest.approx(best, rel=1e-6)
    comp = crystal_fit.direction_basis(angles) @ x
    assert np.linalg.norm(np.sqrt([1, 1, 6, 4, 4]) * (comp - crystal_fit.symmetric_components(t))) == pytest.approx(
        rel * np.linalg.norm(b), rel=1e-9
    )


def test_lattice_direction_with_the_paper_q_reproduces_the_paper_law_stiffness():
    """At theta = 45 deg (a lattice direction) with Q12 = Q66 = Q22/3 the fitted law and the paper's
    two-family law give the same lattice stiffness, up to the paper lattice's own anisotropy (< 0.6 %)."""
    paper = build_model(case(GRAIN, **{"material.crystal": "paper", "grains.theta_deg": 45.0}))
    fitted = build_model(
        case(GRAIN, **{"grains.theta_deg": 45.0, "material.q12": 10.328e9 / 3, "material.q66": 10.328e9 / 3})
    )
    assert fitted.constants["q_distance"] == 0.0
    b = paper.bonds
    c_paper = b.c_table[b.code[:, 10, 10]]
    c_fit = fitted.bonds.c_table[fitted.bonds.code[:, 10, 10]]
    k_paper = crystal_fit.lattice_stiffness(paper.lattice, c_paper)
    k_fit = crystal_fit.lattice_stiffness(fitted.lattice, c_fit)
    q = target(paper, math.pi / 4)
    assert np.allclose(k_fit, q, rtol=0, atol=1e-8 * q.max())
    rel = crystal_fit.tensor_distance(k_paper, k_fit) / crystal_fit.tensor_norm(k_fit)
    assert rel < 6e-3
    # and the lattice stiffness formula is the energy the kernel-side sum stores
    eps = np.array([3e-4, -1e-4, 2e-4])
    assert node_energy(paper, 10, 10, eps) == pytest.approx(0.5 * eps @ k_paper @ eps, rel=1e-12)


# --------------------------------------------------------------------------- grain boundaries


def test_harmonic_rule_reduces_to_eqs_14_17_for_the_paper_law():
    rng = np.random.default_rng(1)
    c1, c2_i, c2_j = rng.uniform(1, 5, 50), rng.uniform(0, 5, 50), rng.uniform(0, 5, 50)
    for mi in (False, True):
        for mj in (False, True):
            k_i, k_j = c1 + (c2_i if mi else 0.0), c1 + (c2_j if mj else 0.0)
            paper = c1 + material.grain_boundary_c2eq(c1, c2_i, c2_j, mi, mj)
            assert np.allclose(material.harmonic_bond_constant(k_i, k_j), paper, rtol=1e-14, atol=0)
    assert material.harmonic_bond_constant(0.0, 0.0) == 0.0
    assert material.harmonic_bond_constant(3.0, 6.0) == pytest.approx(4.0)


def crossing_bonds(model, k):
    """Mask (NY, NX) of nodes whose offset-k bond goes from grain 0 to grain 1."""
    from icepd.model.bonds import neighbour_values

    g_j = neighbour_values(model.lattice, model.grain, fill=-1)[k]
    return (model.grain == 0) & (g_j == 1) & (model.bonds.code[k] != 0)


def test_grain_boundary_bonds_get_the_harmonic_combination():
    model = build_model(case(TWO_GRAINS, **{"material.gbc": 0.5}))
    b, table = model.bonds, model.constants["c_by_grain_direction"]
    assert np.degrees(model.grain_theta_snapped) == pytest.approx([135.0, 17.0])  # exact (mod 180), not snapped
    dirs = direction_index(model.lattice)
    st = model.lattice.stencil
    seen = 0
    for k in range(st.size):
        mask = crossing_bonds(model, k)
        if not mask.any():
            continue
        seen += 1
        d = dirs[k]
        assert np.all(b.kind_table[b.code[k][mask]] == KIND_GRAIN_BOUNDARY)
        assert np.all(b.s0_table[b.code[k][mask]] == pytest.approx(model.constants["s0_grain_boundary"]))
        expected = 2 * table[0, d] * table[1, d] / (table[0, d] + table[1, d])
        assert np.allclose(b.c_table[b.code[k][mask]], expected, rtol=1e-14)
    assert seen >= 10  # every offset with di > 0 crosses the vertical boundary
    # interior bonds carry their grain's own constant (nodes with a full family, 3 dx from the edges)
    assert model.grain[6, 5] == 0 and model.grain[6, 18] == 1
    for k in range(st.size):
        assert b.kind_table[b.code[k, 6, 5]] == KIND_TYPE1 and b.kind_table[b.code[k, 6, 18]] == KIND_TYPE1
        assert b.c_table[b.code[k, 6, 5]] == table[0, dirs[k]]
        assert b.c_table[b.code[k, 6, 18]] == table[1, dirs[k]]


def test_grain_boundary_between_equal_orientations_keeps_the_grain_constant():
    model = build_model(case(TWO_GRAINS, **{"grains.theta_deg": [17.0, 17.0], "material.gbc": 2.0}))
    b, table = model.bonds, model.constants["c_by_grain_direction"]
    dirs = direction_index(model.lattice)
    for k in range(model.lattice.stencil.size):
        mask = crossing_bonds(model, k)
        if mask.any():
            codes = b.code[k][mask]
            assert np.all(b.kind_table[codes] == KIND_GRAIN_BOUNDARY)
            assert np.allclose(b.c_table[codes], table[0, dirs[k]], rtol=1e-15)
            assert np.all(b.s0_table[codes] == 2.0 * model.constants["s0_interior"])


# --------------------------------------------------------------------------- case, info, dynamics


def test_case_checks():
    with pytest.raises(CaseError, match="material.q66"):
        case(GRAIN, **{"material.crystal": "paper", "material.q66": 3e9})
    with pytest.raises(CaseError, match="material.q12"):
        case(GRAIN, **{"material.crystal": "paper", "material.q12": 2.8e9})
    with pytest.raises(CaseError, match="material.q12"):
        case(GRAIN, **{"material.q12": 12e9})  # not positive definite
    with pytest.raises(CaseError, match="material.crystal"):
        case(GRAIN, **{"material.crystal": "magic"})
    ok = case(GRAIN, **{"material.q12": 2.5e9, "material.q66": 3.5e9, "material.q11": 9e9})  # any PD Q
    assert build_model(ok).constants["q_represented"][2] == pytest.approx((2.5e9 + 7e9) / 3)
    assert case_from_dict(copy.deepcopy({**GRAIN, "material": {"model": "ice"}})).material.crystal == "paper"


def test_info_reports_the_represented_q():
    model = build_model(case(GRAIN))
    d = info(model.case, model)
    assert d["crystal"] == "fitted" and d["calibration"] == 1.0
    assert d["q_represented"] == model.constants["q_represented"] and 0.01 < d["q_distance"] < 0.013
    assert d["fit_residual_max"] < 1e-8
    paper = build_model(case(GRAIN, **{"material.crystal": "paper"}))
    dp = info(paper.case, paper)
    assert dp["crystal"] == "paper" and dp["q_distance"] == 0.0 and dp["q_represented"][2] == 10.328e9 / 3


FRACTURE = Path(__file__).resolve().parents[1] / "cases" / "fracture.toml"


def test_dynamic_fracture_with_the_fitted_law_balances_energy(tmp_path):
    case_ = icepd.load_case(
        FRACTURE,
        [
            "grid.nx=50",
            "grid.ny=50",
            "solver.steps=300",
            "material.gbc=0.5",
            "solver.history_every=20",
            "material.crystal=fitted",
            "output.figures=false",
            "output.vtu=false",
        ],
    )
    result = icepd.run(case_, tmp_path / "frac")
    s = result.summary
    model = result.model
    assert model.polycrystal.count == 170 and len(model.bonds.c_table) > 256
    assert model.bonds.code.dtype == np.uint16  # many classes: uint16 codes through the kernels
    assert s["broken_bonds"] > 0
    assert s["energy_balance_error"] < 0.02
    import h5py

    with h5py.File(tmp_path / "frac" / "result.h5") as f:
        assert np.array_equal(f["grain_theta_snapped"][:], f["grain_theta"][:])  # exact angles
        assert f.attrs["crystal"] == "fitted" and f.attrs["fit_residual_max"] < 1e-8
        assert list(f.attrs["q_represented"]) == model.constants["q_represented"]


def test_validate_reports_both_laws_against_real_ice():
    """Single grain at 30 deg (off the lattice), 40 x 40: the fitted law is far closer to real ice than
    the paper law (measured 9.8 % / 6.4 % against 51.9 % / 2.6 % in u_x / u_y), and the represented
    material's own gap (the Cauchy relation) is the FEM floor measured in docs/validation.md (4.6 % in u_x)."""
    pytest.importorskip("skfem")
    from icepd.studies.validate import validate

    root = Path(__file__).resolve().parents[1]
    case_ = icepd.load_case(
        root / "cases" / "single_grain.toml",
        ["grid.nx=40", "grid.ny=40", "material.crystal=fitted", "grains.theta_deg=30"],
    )
    r = validate(case_, None, figures=False, refinement=False)
    ri = r["real_ice"]
    assert ri["q"] == [12.624e9, 10.328e9, *material.gammon_q()[2:]]
    assert set(ri["laws"]) == {"paper", "fitted"} and ri["other_law_pd"]["converged"]
    fitted, paper = ri["laws"]["fitted"], ri["laws"]["paper"]
    assert fitted["u_x"]["rel_l2"] < 0.11 and fitted["u_y"]["rel_l2"] < 0.07
    assert paper["u_x"]["rel_l2"] > 4 * fitted["u_x"]["rel_l2"]
    assert 0.04 < ri["represented_vs_real"]["u_x"]["rel_l2"] < 0.05
    assert r["grains"]["max_snap_deg"] == 0.0 and r["grains"]["crystal"] == "fitted"


def test_real_ice_example_floor_smoke(capsys):
    """examples/real_ice.py (shortened): the FEM floor of the Cauchy relation; with q = Q12 = Q66 of a
    Q that already obeys it the floor is zero, and the Frobenius-nearest q beats the plain average."""
    import runpy

    pytest.importorskip("skfem")
    module = runpy.run_path(str(Path(__file__).resolve().parents[1] / "examples" / "real_ice.py"))
    _, _, q12, q66 = material.gammon_q()
    out = module["floor"](angles=(0, 30), qs=[(q12 + q66) / 2, (q12 + 2 * q66) / 3], divisions=16)
    assert "worst u_x" in capsys.readouterr().out
    worst = {q: max(v[0] for v in row.values()) for q, row in out.items()}
    assert worst[(q12 + 2 * q66) / 3] < worst[(q12 + q66) / 2]


@pytest.mark.parametrize("n,gbc", [(75, 0.5), pytest.param(200, 1.0, marks=pytest.mark.slow)])
def test_paper_law_reproduces_the_fig16_table_exactly(n, gbc):
    """crystal = "paper" (the default) is the law the paper's study was run with: the same counts as
    docs/fig16_table.csv, exactly, and the same fractions and energy balance error to FIG16_FLOAT_RTOL
    (conftest: floats move in the last digit between CPUs)."""
    s = icepd.run(icepd.load_case(FRACTURE, [f"grid.nx={n}", f"grid.ny={n}", f"material.gbc={gbc}"]), None).summary
    row = fig16_row(n, gbc)
    for key in ("broken_bonds", "broken_grain_boundary", "broken_interior"):
        assert s[key] == int(row[key]), key
    for key in ("intergranular_fraction", "gb_bond_share", "damaged_area_fraction", "energy_balance_error"):
        assert_matches_table_float(s[key], row[key], key)


def test_an_inexact_fit_is_reported_not_hidden():
    """A Q the 8 directions cannot match with c >= 0 at 13 deg: a warning, the misfit in info, no negative c."""
    with pytest.warns(UserWarning, match="best non-negative fit"):
        model = build_model(
            case(
                GRAIN,
                **{
                    "material.q11": 100e9,
                    "material.q22": 1e9,
                    "material.q12": 9e9,
                    "material.q66": 9e9,
                    "grains.theta_deg": 13.0,
                },
            )
        )
    assert model.constants["fit_residual_max"] > 1e-2
    assert info(model.case, model)["fit_residual_max"] == model.constants["fit_residual_max"]
    assert np.all(model.bonds.c_table >= 0)


@pytest.mark.slow
@pytest.mark.parametrize(
    "name,overrides,target_x,target_y",
    [
        ("single_grain", ["grains.theta_deg=30"], 0.07, 0.02),  # measured 5.36 % / 1.88 %
        ("polycrystal", [], 0.08, 0.03),  # measured 5.09 % / 2.05 %
    ],
)
def test_issue_targets_against_real_ice_at_paper_resolution(name, overrides, target_x, target_y):
    """Issue 11's targets for the fitted law against the real-ice FEM (linear, 200 x 200); the paper law on
    the same plate is farther off (measured 52.0 % and 8.7 % in u_x). Full table: docs/validation.md."""
    pytest.importorskip("skfem")
    from icepd.studies.validate import validate

    root = Path(__file__).resolve().parents[1]
    case_ = icepd.load_case(root / "cases" / f"{name}.toml", [*overrides, "material.crystal=fitted"])
    laws = validate(case_, None, figures=False, refinement=False)["real_ice"]["laws"]
    assert laws["fitted"]["u_x"]["rel_l2"] <= target_x and laws["fitted"]["u_y"]["rel_l2"] <= target_y
    assert laws["paper"]["u_x"]["rel_l2"] > 1.5 * laws["fitted"]["u_x"]["rel_l2"]


def test_validate_skips_a_law_that_cannot_take_the_case():
    """Q11 < Q22 is fine for the fitted law, refused by the paper law: the real-ice report says so."""
    pytest.importorskip("skfem")
    from icepd.studies.validate import validate

    root = Path(__file__).resolve().parents[1]
    case_ = icepd.load_case(
        root / "cases" / "single_grain.toml",
        ["grid.nx=20", "grid.ny=20", "material.crystal=fitted", "material.q11=9e9"],
    )
    ri = validate(case_, None, figures=False, refinement=False)["real_ice"]
    assert set(ri["laws"]) == {"fitted"} and "material.q11" in ri["other_law_skipped"]
