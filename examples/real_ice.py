"""Real ice against both crystal laws (issue 11; the numbers of docs/validation.md, "Real ice").

    python examples/real_ice.py floor            # FEM floor of the Cauchy relation vs q (FEM only, ~1.5 min)
    python examples/real_ice.py table [KEY=VALUE ...]   # both laws vs a real-ice FEM, 5 cases (~20 min)
    python examples/real_ice.py fracture         # fracture study at N = 200 with the fitted law (~1 min)
    python examples/real_ice.py resolution [--sizes 100,200,300] [--cases "single grain 45,double grain"]
                                           [--fem-h 6e-6] [--out FILE.json]   # fitted law vs real ice at several N

``table`` takes case overrides for every case, e.g. ``grid.nx=100 grid.ny=100``.
``resolution``: N nodes across the 1.2 mm (single and double grain) or 12 mm
(polycrystal) height, ``nx = N lx / ly`` (the double grain at N = 150 is its
paper grid, 300 x 150); the FEM mesh h is ``--fem-h`` in m (default: the case
file's own PD spacing, i.e. the paper's h = dx mesh, for every N), solved once
per case and sampled at each N's nodes; ``--fem-h dx``: h = dx at each N.
"""

from __future__ import annotations

import json
import math
import sys
import time
from pathlib import Path

import numpy as np

import icepd
from icepd.core import material
from icepd.studies.sweep import FRACTURE_MEASURES

CASES = Path(__file__).resolve().parents[1] / "cases"


def floor(angles=(0, 10, 20, 30, 45, 60, 72, 80, 90), qs=None, divisions: int = 60) -> dict:
    """u_x and u_y rel. L2 of an FEM with Q12 = Q66 = q against the FEM with the real Q (Gammon),
    single grain 1.2 mm, clamped, P = 600 MPa, quad2 with h = L / divisions, sampled on 40 x 40 points."""
    from icepd.analysis.fem import solve_plate

    length, load = 1.2e-3, 600e6
    q11, q22, q12, q66 = material.gammon_q()
    if qs is None:
        qs = [q12, 2.90e9, (q12 + q66) / 2, 2.94e9, (q12 + 2 * q66) / 3, 2.97e9, 2.98e9, 3.00e9, q66]
    xs = (np.arange(40) + 0.5) * length / 40
    pts = np.stack(np.meshgrid(xs, xs, indexing="ij"), -1).reshape(-1, 2)

    def solve(q, theta):
        k = material.rotated_stiffness(q, theta)
        return solve_plate(
            length, length, lambda p: np.broadcast_to(k, (len(p), 3, 3)), load, mesh_size=length / divisions
        ).sample(pts)

    out = {}
    for a in angles:
        t = math.radians(a)
        real = solve(material.reduced_stiffness(q11, q22, q12, q66), t)
        for q in qs:
            u = solve(material.reduced_stiffness(q11, q22, q, q), t)
            out.setdefault(q, {})[a] = tuple(
                float(np.linalg.norm(u[:, c] - real[:, c]) / np.linalg.norm(real[:, c])) for c in (0, 1)
            )
    print("q (GPa)  " + " ".join(f"{a:>11}" for a in angles) + "   worst u_x")
    for q, row in out.items():
        print(
            f"{q / 1e9:.4f}  "
            + " ".join(f"{row[a][0] * 100:5.2f}/{row[a][1] * 100:4.2f}" for a in angles)
            + f"   {max(r[0] for r in row.values()) * 100:.2f}"
        )
    return out


RUNS = [
    ("single_grain", ["grains.theta_deg=45"], "single grain 45"),
    ("single_grain", ["grains.theta_deg=30"], "single grain 30"),
    ("single_grain", ["grains.theta_deg=10"], "single grain 10"),
    ("double_grain", [], "double grain"),
    ("polycrystal", [], "polycrystal"),
]


def table(extra=()) -> dict:
    """Each case with the fitted law through :func:`icepd.studies.validate.validate` (linear, no refinement
    solve, no figures): both laws against the real-ice FEM, and both represented materials' FEM gaps."""
    from icepd.studies.validate import validate

    rows = {}
    for name, overrides, label in RUNS:
        case = icepd.load_case(CASES / f"{name}.toml", [*overrides, "material.crystal=fitted", *extra])
        r = validate(case, None, quiet=True, refinement=False, figures=False, other_fem=True)
        ri = r["real_ice"]
        pick = lambda e: {c: e[c]["rel_l2"] for c in ("u_x", "u_y")}  # noqa: E731
        rows[label] = {
            "grid": [case.grid.nx, case.grid.ny],
            "fitted_vs_fitted_fem": pick(r),
            "fitted": pick(ri["laws"]["fitted"]),
            "paper": pick(ri["laws"]["paper"]),
            "cauchy_gap": pick(ri["represented_vs_real"]),
            "paper_material_gap": pick(ri["other_represented_vs_real"]),
            "fitted_away": pick(ri["laws"]["fitted"]["away_from_edges"]),
            "iterations": [r["pd"]["iterations"], ri["other_law_pd"]["iterations"]],
            "fit_residual_max": r["grains"]["fit_residual_max"],
        }
        print(label, json.dumps(rows[label]), flush=True)
    return rows


def resolution(
    sizes=(100, 200, 300, 400), labels=("single grain 45", "double grain"), fem_h=None, out: str | None = None
) -> dict:
    """The fitted law against the real-ice FEM at N nodes across the height, for each N in ``sizes``.

    Per case and N: fitted PD (linear, ADR 1e-7) against the FEM of real ice
    (``fitted``), against the FEM of the Cauchy tensor it represents
    (``pd_vs_own_fem``), and that FEM against real ice (``cauchy_gap``); all
    rel. L2 at the real PD nodes.  Only the fitted law is solved (no paper-law
    PD).  The two FEM solutions (quad2, h = ``fem_h`` in m, default the case
    file's PD spacing) do not depend on N: solved once per case, checked to be
    the same material at every N, sampled at each N's nodes.  ``fem_h = "dx"``:
    one element per PD cell at each N instead (the FEM then sees the PD's
    pixelated grains, which matters for the polycrystal; two solves per N).  Rows are printed as
    they finish (JSON) and, with ``out``, rewritten to that file after each.
    """
    from icepd.analysis.fem import solve_plate
    from icepd.driver.runner import run
    from icepd.model import build_model
    from icepd.studies.validate import check_case, fem_stiffness, field_errors, real_ice_stiffness

    runs = {label: (name, overrides) for name, overrides, label in RUNS}
    rows, fem_cache = [], {}
    for label in labels:
        name, overrides = runs[label]
        base = icepd.load_case(CASES / f"{name}.toml", [*overrides, "material.crystal=fitted"])
        for n in sizes:
            nx = round(n * base.plate.lx / base.plate.ly)
            case = icepd.load_case(
                CASES / f"{name}.toml", [*overrides, "material.crystal=fitted", f"grid.nx={nx}", f"grid.ny={n}"]
            )
            h = base.dx if fem_h is None else case.dx if fem_h == "dx" else float(fem_h)
            traction = check_case(case)
            t0 = time.perf_counter()
            model = build_model(case)
            result = run(case, out=None, quiet=True, model=model, figures=False)
            x, u_pd = result.x[result.real], result.u[result.real]
            pd_seconds = time.perf_counter() - t0
            # The FEM material at this N, as a key: it must be the same at every N to reuse the solves.
            k, pc = model.constants, model.polycrystal
            key = (label, h, tuple(k["q_represented"]), pc.seeds.tobytes(), pc.theta.tobytes())
            t0 = time.perf_counter()
            if key not in fem_cache:
                fem_cache.clear()
                fem_cache[key] = [
                    solve_plate(
                        case.plate.lx, case.plate.ly, at, traction, bottom="clamped", mesh_size=h, element="quad2"
                    )
                    for at in (fem_stiffness(model), real_ice_stiffness(model))
                ]
            u_own, u_real = (sol.sample(x) for sol in fem_cache[key])
            fem_seconds = time.perf_counter() - t0
            pick = lambda a, b: {c: e["rel_l2"] for c, e in field_errors(a, b).items()}  # noqa: E731
            s = result.summary
            rows.append(
                {
                    "case": label,
                    "n": n,
                    "grid": [case.grid.nx, case.grid.ny],
                    "dx": case.dx,
                    "horizon": case.horizon,
                    "fem_h": h,
                    "nodes": int(result.real.sum()),
                    "fitted": pick(u_pd, u_real),
                    "cauchy_gap": pick(u_own, u_real),
                    "pd_vs_own_fem": pick(u_pd, u_own),
                    "iterations": s["iterations"],
                    "converged": s["converged"],
                    "fit_residual_max": k.get("fit_residual_max"),
                    "pd_seconds": pd_seconds,
                    "fem_seconds": fem_seconds,
                }
            )
            print(json.dumps(rows[-1]), flush=True)
            if out is not None:
                Path(out).write_text(json.dumps(rows, indent=1) + "\n")
    return {"rows": rows}


def _options(argv, names):
    """``--name value`` pairs of ``argv`` for the allowed ``names``; exits with a message otherwise."""
    opts = {}
    if len(argv) % 2:
        sys.exit(f"options come in pairs (--name value), got {argv}")
    for flag, value in zip(argv[::2], argv[1::2]):
        if flag.lstrip("-") not in names or not flag.startswith("--"):
            sys.exit(f"unknown option {flag!r}; allowed: {', '.join('--' + n for n in names)}")
        opts[flag[2:]] = value
    return opts


def fracture(n: int = 200, laws=(("fitted", 0.5), ("fitted", 1.0), ("fitted", 2.0), ("paper", 1.0))) -> list:
    """The paper's fracture study (cases/fracture.toml) at N = n for the given (law, GBC) pairs."""
    rows = []
    for law, gbc in laws:
        case = icepd.load_case(
            CASES / "fracture.toml", [f"grid.nx={n}", f"grid.ny={n}", f"material.gbc={gbc}", f"material.crystal={law}"]
        )
        result = icepd.run(case, None, quiet=True, figures=False)
        rows.append(
            {
                "law": law,
                "gbc": gbc,
                **{k: result.summary[k] for k in FRACTURE_MEASURES},
                "dt_stable": result.model.stable_time_step(),
            }
        )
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
    elif what == "resolution":
        o = _options(sys.argv[2:], ("sizes", "cases", "fem-h", "out"))
        known = [label for _, _, label in RUNS]
        cases = [c.strip() for c in o.get("cases", "single grain 45,double grain").split(",")]
        if any(c not in known for c in cases):
            sys.exit(f"--cases: each one of {known}, got {cases}")
        sizes = [int(v) for v in o.get("sizes", "100,200,300,400").split(",")]
        fem_h = o.get("fem-h")
        resolution(sizes, cases, fem_h if fem_h in (None, "dx") else float(fem_h), o.get("out"))
    else:
        sys.exit(f"unknown: {what} (floor | table | fracture | resolution)")
