"""PD against FEM (paper Sects 5.1-5.3): coarse grids by default, paper resolutions under -m slow.

The fast bounds were measured at these coarse grids (single grain 40 x 40:
u_x 6.1 %, u_y 5.5 %; double grain 60 x 30: u_x 7.5 %, u_y 6.5 %), linear
kinematics.  At a coarse grid the horizon is a large fraction of the plate,
and the errors come from the boundary layers of width ~delta (the clamped
edge, the free and the loaded edges), so they shrink roughly like delta / L.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("skfem")

import icepd  # noqa: E402
from icepd.case import CaseError  # noqa: E402
from icepd.cli import main  # noqa: E402
from icepd.studies.validate import check_case, fem_stiffness, validate  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
CASES = ROOT / "cases"
KEYS = {"rel_l2", "max_abs_error", "max_abs_fem"}


def load(name, *overrides):
    return icepd.load_case(CASES / f"{name}.toml", list(overrides))


def read_report(out: Path) -> dict:
    return json.loads((out / "validation.json").read_text())


def test_single_grain_coarse(tmp_path):
    case = load("single_grain", "grid.nx=40", "grid.ny=40")
    report = validate(case, tmp_path / "v", quiet=True)
    on_disk = read_report(tmp_path / "v")
    assert on_disk["u_x"] == report["u_x"] and on_disk["u_y"] == report["u_y"]
    assert set(on_disk["u_x"]) == KEYS and set(on_disk["u_y"]) == KEYS
    assert on_disk["nodes"] == 1600 and on_disk["kinematics"] == "linear"
    for name in ("maps_u_x.png", "maps_u_y.png", "profiles.png", "case.toml", "fields.npz"):
        assert (tmp_path / "v" / name).stat().st_size > 0
    assert not list(tmp_path.glob(".v.partial-*"))
    assert report["pd"]["converged"]
    assert report["fem"]["refinement"]["u_x"] < 2e-3 and report["fem"]["refinement"]["u_y"] < 1e-3
    # measured 6.14 % and 5.55 %
    assert report["u_x"]["rel_l2"] < 0.07
    assert report["u_y"]["rel_l2"] < 0.065
    # PD is softer in y (the fixed layers and the loaded surface let the plate stretch more)
    assert report["u_y"]["max_abs_error"] < 0.15 * report["u_y"]["max_abs_fem"]
    fields = np.load(tmp_path / "v" / "fields.npz")
    assert np.mean(fields["u_pd"][:, 1] - fields["u_fem"][:, 1]) > 0
    # the FEM field itself is plausible: u_y at the top centre ~ P L / E_y
    assert 5e-5 < report["u_y"]["max_abs_fem"] < 1e-4


def test_double_grain_coarse_through_the_cli(tmp_path, capsys):
    out = tmp_path / "dg"
    argv = [
        "validate",
        str(CASES / "double_grain.toml"),
        "--set",
        "grid.nx=60",
        "--set",
        "grid.ny=30",
        "--out",
        str(out),
        "--quiet",
    ]
    assert main(argv) == 0
    printed = capsys.readouterr().out
    assert "u_x: rel. L2 error" in printed and "u_y: rel. L2 error" in printed
    report = read_report(out)
    assert report["nodes"] == 1800 and report["kinematics"] == "linear"
    assert report["grains"]["count"] == 2
    assert report["grains"]["theta_snapped_deg"] == pytest.approx([135.0, 45.0])
    assert report["grains"]["max_snap_deg"] < 1e-6
    # measured 7.46 % and 6.54 %
    assert report["u_x"]["rel_l2"] < 0.085
    assert report["u_y"]["rel_l2"] < 0.075


def test_fem_material_is_the_snapped_pd_material():
    case = load("polycrystal", "grid.nx=40", "grid.ny=40")
    from icepd.model import build_model

    model = build_model(case)
    x, y = model.lattice.coordinates
    pts = np.column_stack([x[model.lattice.real], y[model.lattice.real]])
    q = fem_stiffness(model)(pts)
    grains = model.grain[model.lattice.real]
    # one stiffness per grain, rotated by the snapped angle; Q66 = Q12
    k = model.constants
    from icepd.core.material import reduced_stiffness, rotated_stiffness

    for g in np.unique(grains)[:10]:
        expected = rotated_stiffness(
            reduced_stiffness(k["q11"], k["q22"], k["q12"], k["q12"]), model.grain_theta_snapped[g]
        )
        assert np.allclose(q[grains == g], expected)
    # snapping matters: for a grain that was snapped the raw angle would give another stiffness
    q0 = reduced_stiffness(k["q11"], k["q22"], k["q12"], k["q12"])
    moved = np.flatnonzero(~np.isclose(model.grain_theta_snapped, model.polycrystal.theta))
    assert len(moved) > 50
    g = int(moved[0])
    assert not np.allclose(
        rotated_stiffness(q0, model.polycrystal.theta[g]), rotated_stiffness(q0, model.grain_theta_snapped[g])
    )


@pytest.mark.parametrize(
    ("overrides", "message"),
    [
        (["solver.kind=dynamic", "solver.dt=1e-10", "solver.steps=10"], "static"),
        (["bc.0.components=['y']"], "clamped"),
        (["bc.1.edge=bottom"], "top"),
        (["bc.1.component=x"], "top"),
    ],
)
def test_cases_the_fem_cannot_solve_are_refused(overrides, message):
    case = load("single_grain", "grid.nx=20", "grid.ny=20", *overrides)
    with pytest.raises(CaseError, match=message):
        check_case(case)


def test_extra_conditions_are_refused(tmp_path):
    text = (CASES / "single_grain.toml").read_text()
    extra = text + '\n[[bc]]\ntype = "pin"\nat = [0.6e-3, 1.2e-3]\ncomponents = ["x"]\n'
    path = tmp_path / "pinned.toml"
    path.write_text(extra)
    with pytest.raises(CaseError, match="pin"):
        check_case(icepd.load_case(path))
    cracked = text + "\n[[precrack]]\nstart = [0.0, 0.6e-3]\nend = [0.3e-3, 0.6e-3]\n"
    path.write_text(cracked)
    with pytest.raises(CaseError, match="precrack"):
        check_case(icepd.load_case(path))
    # the CLI turns it into exit status 2 and writes nothing
    assert main(["validate", str(path), "--out", str(tmp_path / "never")]) == 2
    assert not (tmp_path / "never").exists()


def test_isotropic_plate_and_cauchy_born_reference():
    """An isotropic plate validates too, and the lattice's own Cauchy-Born FEM (linearised for a
    linear case) agrees with the Q-based FEM to the lattice's anisotropy (about 1 %)."""
    from icepd.case import case_from_dict

    case = case_from_dict(
        {
            "plate": {"lx": 1.2e-3, "ly": 1.2e-3, "thickness": 1.0e-3},
            "grid": {"nx": 30, "ny": 30},
            "material": {"model": "isotropic", "E": 9.584e9},
            "solver": {"kind": "static", "kinematics": "linear", "tolerance": 1e-7},
            "bc": [
                {"type": "fixed", "edge": "bottom", "components": ["x", "y"]},
                {"type": "traction", "edge": "top", "component": "y", "value": 10.0e6},
            ],
        }
    )
    report = validate(case, None, cauchy_born=True, refinement=False)
    assert "refinement" not in report["fem"]
    # measured 9.2 % and 7.3 % at 30 x 30 (delta = 0.1 L: boundary layers)
    assert report["u_x"]["rel_l2"] < 0.105 and report["u_y"]["rel_l2"] < 0.085
    cb = report["cauchy_born_fem"]
    assert cb["linearised"] and cb["residual"] is None
    # measured 1.0 % and 0.31 %: the 28-bond lattice is not exactly isotropic
    assert cb["vs_linear_fem"]["u_x"]["rel_l2"] < 0.015
    assert cb["vs_linear_fem"]["u_y"]["rel_l2"] < 0.006


def test_cauchy_born_newton_reproduces_geometric_nonlinearity():
    """Coarse single grain: the Cauchy-Born FEM converges quadratically (4 Newton steps) and
    differs from the linear FEM by the geometric nonlinearity: measured u_x 12.71 %, u_y 2.335 %, two
    FEM solutions of fixed meshes compared, so bounded to 2 % of those values (was the bands
    8-18 % and 1-4 %); at 1/100 of the load the scaled solution is the linear one to 0.83 % and
    0.28 %."""
    from icepd.analysis.cauchy_born import solve_cauchy_born
    from icepd.model import build_model
    from icepd.studies.validate import _solve_fem, field_errors

    case = load("single_grain", "grid.nx=30", "grid.ny=30", "solver.kinematics=nonlinear")
    model = build_model(case)
    cb, iterations, residual = solve_cauchy_born(model, 600e6, 2 * case.dx)
    assert iterations <= 6 and residual < 1e-10
    lin = _solve_fem(case, fem_stiffness(model), 600e6, 2 * case.dx)
    pts = np.array([[x, y] for x in np.linspace(0.1e-3, 1.1e-3, 6) for y in np.linspace(0.1e-3, 1.1e-3, 6)])
    diff = field_errors(cb.sample(pts), lin.sample(pts))
    assert diff["u_x"]["rel_l2"] == pytest.approx(0.1271, rel=0.02)
    assert diff["u_y"]["rel_l2"] == pytest.approx(0.02335, rel=0.02)
    # small load: the nonlinear solution scales back onto the linear one
    small, _, _ = solve_cauchy_born(model, 6e6, 2 * case.dx)
    diff = field_errors(100 * small.sample(pts), lin.sample(pts))
    assert diff["u_x"]["rel_l2"] < 0.015 and diff["u_y"]["rel_l2"] < 0.006


# --------------------------------------------------------------------------- paper resolutions

#: (case, kinematics) -> (u_x bound, u_y bound) against the linear FEM.
#: Linear PD: the paper's targets (u_y <= 3 %, u_x <= 8 % single and double
#: grain; <= 5 % / <= 15 % polycrystal), all met (measured u_x / u_y: 1.59 / 1.30,
#: 2.05 / 1.46, 1.80 / 1.41 %).
#: Nonlinear PD (exact stretch) against *linear* FEM at ~6 % strain: measured
#: 12.36 / 1.65, 3.97 / 1.48, 7.89 / 0.94 %.  The single grain misses the u_x
#: target; that is geometric nonlinearity, not a PD error: the gap grows with the
#: load (u_x 1.55 % at 6 MPa, 1.95 % at 60, 7.07 % at 300, 12.36 % at 600 MPa) and a
#: geometrically nonlinear FEM of the same lattice material (Cauchy-Born,
#: :func:`icepd.analysis.cauchy_born.solve_cauchy_born`) agrees with nonlinear PD to about 1 %
#: (docs/validation.md).  So the nonlinear single grain asserts the measured value.
PAPER = {
    ("single_grain", "linear"): (0.08, 0.03),
    ("double_grain", "linear"): (0.08, 0.03),
    ("polycrystal", "linear"): (0.15, 0.05),
    ("single_grain", "nonlinear"): (0.13, 0.03),  # target 8 % missed: geometric nonlinearity, see above
    ("double_grain", "nonlinear"): (0.08, 0.03),
    ("polycrystal", "nonlinear"): (0.15, 0.05),
}


@pytest.mark.slow
@pytest.mark.parametrize(("name", "kinematics"), sorted(PAPER))
def test_paper_resolution(tmp_path, name, kinematics):
    """Paper resolutions (200 x 200, 300 x 150, 200 x 200); nonlinear runs are also checked
    against the geometrically nonlinear Cauchy-Born FEM (measured 1.00-1.21 % u_x, 1.01-1.17 % u_y)."""
    ux_bound, uy_bound = PAPER[name, kinematics]
    nonlinear = kinematics == "nonlinear"
    report = validate(load(name, f"solver.kinematics={kinematics}"), tmp_path / name, quiet=True, cauchy_born=nonlinear)
    assert report["pd"]["converged"]
    assert report["fem"]["refinement"]["u_x"] < 5e-3 and report["fem"]["refinement"]["u_y"] < 1e-3
    assert report["u_x"]["rel_l2"] <= ux_bound
    assert report["u_y"]["rel_l2"] <= uy_bound
    if nonlinear:
        cb = report["cauchy_born_fem"]
        assert cb["residual"] < 1e-8
        assert cb["u_x"]["rel_l2"] <= 0.02 and cb["u_y"]["rel_l2"] <= 0.02
