"""Real ice against both crystal laws (issue 11; the numbers of docs/validation.md, "Real ice").

    python examples/real_ice.py floor            # FEM floor of the Cauchy relation vs q (FEM only, ~1.5 min)
    python examples/real_ice.py table [KEY=VALUE ...]   # both laws vs a real-ice FEM, 5 cases (~20 min)
    python examples/real_ice.py fracture         # fracture study at N = 200 with the fitted law (~1 min)

``table`` takes case overrides for every case, e.g. ``grid.nx=100 grid.ny=100``.
"""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

import numpy as np

import icepd
from icepd import material

CASES = Path(__file__).resolve().parents[1] / "cases"


def floor(angles=(0, 10, 20, 30, 45, 60, 72, 80, 90), qs=None, divisions: int = 60) -> dict:
    """u_x and u_y rel. L2 of an FEM with Q12 = Q66 = q against the FEM with the real Q (Gammon),
    single grain 1.2 mm, clamped, P = 600 MPa, quad2 with h = L / divisions, sampled on 40 x 40 points."""
    from icepd.fem import solve_plate

    length, load = 1.2e-3, 600e6
    q11, q22, q12, q66 = material.gammon_q()
    if qs is None:
        qs = [q12, 2.90e9, (q12 + q66) / 2, 2.94e9, (q12 + 2 * q66) / 3, 2.97e9, 2.98e9, 3.00e9, q66]
    xs = (np.arange(40) + 0.5) * length / 40
    pts = np.stack(np.meshgrid(xs, xs, indexing="ij"), -1).reshape(-1, 2)

    def solve(q, theta):
        k = material.rotated_stiffness(q, theta)
        return solve_plate(length, length, lambda p: np.broadcast_to(k, (len(p), 3, 3)), load,
                           mesh_size=length / divisions).sample(pts)

    out = {}
    for a in angles:
        t = math.radians(a)
        real = solve(material.reduced_stiffness(q11, q22, q12, q66), t)
        for q in qs:
            u = solve(material.reduced_stiffness(q11, q22, q, q), t)
            out.setdefault(q, {})[a] = tuple(float(np.linalg.norm(u[:, c] - real[:, c]) / np.linalg.norm(real[:, c]))
                                              for c in (0, 1))
    print("q (GPa)  " + " ".join(f"{a:>11}" for a in angles) + "   worst u_x")
    for q, row in out.items():
        print(f"{q / 1e9:.4f}  " + " ".join(f"{row[a][0] * 100:5.2f}/{row[a][1] * 100:4.2f}" for a in angles)
              + f"   {max(r[0] for r in row.values()) * 100:.2f}")
    return out


RUNS = [("single_grain", ["grains.theta_deg=45"], "single grain 45"),
        ("single_grain", ["grains.theta_deg=30"], "single grain 30"),
        ("single_grain", ["grains.theta_deg=10"], "single grain 10"),
        ("double_grain", [], "double grain"),
        ("polycrystal", [], "polycrystal")]


def table(extra=()) -> dict:
    """Each case with the fitted law through :func:`icepd.validate.validate` (linear, no refinement
    solve, no figures): both laws against the real-ice FEM, and both represented materials' FEM gaps."""
    from icepd.validate import validate

    rows = {}
    for name, overrides, label in RUNS:
        case = icepd.load_case(CASES / f"{name}.toml", [*overrides, "material.crystal=fitted", *extra])
        r = validate(case, None, quiet=True, refinement=False, figures=False, other_fem=True)
        ri = r["real_ice"]
        pick = lambda e: {c: e[c]["rel_l2"] for c in ("u_x", "u_y")}  # noqa: E731
        rows[label] = {"grid": [case.grid.nx, case.grid.ny], "fitted_vs_fitted_fem": pick(r),
                       "fitted": pick(ri["laws"]["fitted"]), "paper": pick(ri["laws"]["paper"]),
                       "cauchy_gap": pick(ri["represented_vs_real"]),
                       "paper_material_gap": pick(ri["other_represented_vs_real"]),
                       "fitted_away": pick(ri["laws"]["fitted"]["away_from_edges"]),
                       "iterations": [r["pd"]["iterations"], ri["other_law_pd"]["iterations"]],
                       "fit_residual_max": r["grains"]["fit_residual_max"]}
        print(label, json.dumps(rows[label]), flush=True)
    return rows


def fracture(n: int = 200, laws=(("fitted", 0.5), ("fitted", 1.0), ("fitted", 2.0), ("paper", 1.0))) -> list:
    """The paper's fracture study (cases/fracture.toml) at N = n for the given (law, GBC) pairs."""
    keys = ("intergranular_fraction", "gb_bond_share", "intergranular_ratio", "damaged_area_fraction",
            "broken_bonds", "broken_grain_boundary", "broken_interior", "max_crack_speed", "mean_crack_speed",
            "energy_balance_error")
    rows = []
    for law, gbc in laws:
        case = icepd.load_case(CASES / "fracture.toml",
                               [f"grid.nx={n}", f"grid.ny={n}", f"material.gbc={gbc}", f"material.crystal={law}"])
        result = icepd.run(case, None, quiet=True, figures=False)
        rows.append({"law": law, "gbc": gbc, **{k: result.summary[k] for k in keys},
                     "dt_stable": result.model.stable_time_step()})
        print(json.dumps(rows[-1]), flush=True)
    return rows


if __name__ == "__main__":
    what = sys.argv[1] if len(sys.argv) > 1 else "floor"
    if what == "floor":
        floor()
    elif what == "table":
        table(sys.argv[2:])
    elif what == "fracture":
        fracture()
    else:
        sys.exit(f"unknown: {what} (floor | table | fracture)")
