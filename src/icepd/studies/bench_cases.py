"""Benchmarks of whole cases beside the kernels' throughput: the contact step against the plain step,
quasi-static strength runs (``icepd bench --quasistatic``) and ice-ice contact."""

from __future__ import annotations

import dataclasses
import json
import sys
import time

from icepd.case.shipped import data_folder
from icepd.studies.bench_setup import case_path, cores, cpu_name, reset_bonds, time_dynamic


def contact_step(n: int, steps: int = 100, rounds: int = 3) -> dict:
    """Time per dynamic step with one rigid indenter against the plate and without.

    The fracture case at N, and the same case with a 2 mm circle pressed into
    its top edge at 5 m/s (``contact_*``): models built once, the two timed in
    alternation ``rounds`` times (same machine state), best of each.
    ``contact_step_ratio`` = with / without.
    """
    from icepd.case import load_case
    from icepd.model import build_model

    over = [f"grid.nx={n}", f"grid.ny={n}"]
    plain = build_model(load_case(case_path(), over))
    case = load_case(case_path(), over)
    r = 2.0e-3
    top = case.plate.ly
    indented = dataclasses.replace(
        case,
        indenter=(
            dataclasses.replace(_circle_spec(), center=[0.5 * case.plate.lx, top + r], radius=r, velocity=[0.0, -5.0]),
        ),
    )
    with_contact = build_model(indented)
    dt = case.solver.dt
    time_dynamic(plain, dt, 3, 1)
    time_dynamic(with_contact, dt, 3, 1)
    best = {"plain": float("inf"), "contact": float("inf")}
    res = None
    for _ in range(rounds):
        best["plain"] = min(best["plain"], time_dynamic(plain, dt, steps, 1)[0])
        s, res = time_dynamic(with_contact, dt, steps, 1)
        best["contact"] = min(best["contact"], s)
    directed = plain.bonds.directed_count
    return {
        "contact_ms_per_step": best["contact"] * 1e3,
        "no_contact_ms_per_step": best["plain"] * 1e3,
        "step_with_contact_bond_updates_per_s": directed / best["contact"],
        "contact_step_ratio": best["contact"] / best["plain"],
        "contact_nodes": int(res.history["indenter_0_contact_nodes"][-1]),
    }


def _circle_spec():
    from icepd.case.schema import IndenterSpec

    return IndenterSpec(shape="circle", center=[0.0, 0.0], radius=1.0)


QS_CASES = data_folder("case")  # the shipped cases, wherever icepd is installed


def center_crack_square(n: int) -> list[str]:
    """Overrides that make ``cases/center_crack.toml`` a square plate of ``n x n`` nodes (W = H = 50 mm,
    the crack 2a = 25 mm at mid-height)."""
    return [
        "plate.ly=0.05",
        f"grid.nx={n}",
        f"grid.ny={n}",
        "precrack.0.start=[0.0125, 0.025]",
        "precrack.0.end=[0.0375, 0.025]",
    ]


def quasistatic_record(name: str, overrides: list[str]) -> dict:
    """One quasi-static run to the end (complete failure or the last step), timed: solver counters per
    load step and the inner solver's rates (``icepd bench --quasistatic``)."""
    from icepd.case import load_case
    from icepd.driver.solve import run_case
    from icepd.model import build_model

    case = load_case(QS_CASES / f"{name}.toml", overrides)
    t0 = time.perf_counter()
    model = build_model(case)
    build_s = time.perf_counter() - t0
    res, s = run_case(case, model)
    steps = max(1, s["steps_done"])
    return {
        "case": name,
        "grid": [case.grid.nx, case.grid.ny],
        "degrees_of_freedom": s["degrees_of_freedom"],
        "bond_pairs": model.bonds.count,
        "build_seconds": build_s,
        "solver_seconds": res.wall_seconds,
        "steps_done": s["steps_done"],
        "load_steps": s["load_steps"],
        "complete_failure": s["complete_failure"],
        "solves": s["solves"],
        "solves_per_step": s["solves"] / steps,
        "cg_iterations": s["cg_iterations"],
        "cg_iterations_per_step": s["cg_iterations"] / steps,
        "factorisations": s["factorisations"],
        "factor_seconds": s["factor_seconds"],
        "solves_per_second": s["solves"] / res.wall_seconds,
        "bond_updates_per_second": res.bond_updates_per_second,
        "broken_bonds": s["broken_bonds"],
        "peak_force": s["peak_force"],
        "unstable_steps": len(s["unstable_steps"]),
        "cascade": s["cascade"],
        "cpu": cpu_name(),
        "cores": cores(),
    }


def quasistatic_main(
    quick: bool = False, as_json: bool = False, sizes: list[int] | None = None, cascade: str = "global"
) -> int:
    """``icepd bench --quasistatic``: the centre-cracked plate at ``sizes`` x ``sizes`` nodes (default 100
    and 200; quick 40) to complete failure, and the default three-point bending beam (quick: 60 x 12)."""
    sizes = list(sizes) if sizes else ([40] if quick else [100, 200])
    runs = [("center_crack", center_crack_square(n) + [f"solver.cascade={cascade}"]) for n in sizes]
    beam = ["grid.nx=60", "grid.ny=12"] if quick else []
    runs.append(("three_point_bending", beam + [f"solver.cascade={cascade}"]))
    recs = []
    for name, over in runs:
        rec = quasistatic_record(name, over)
        recs.append(rec)
        if not as_json:
            print(
                f"  {name} {rec['grid'][0]}x{rec['grid'][1]}: {rec['solver_seconds']:.1f} s",
                file=sys.stderr,
                flush=True,
            )
    if as_json:
        print(json.dumps(recs, indent=2))
        return 0
    print(
        f"icepd bench --quasistatic: whole runs to the end, cascade = '{cascade}'; {recs[0]['cpu']}, "
        f"{recs[0]['cores']} cores"
    )
    print(
        "| case | nodes | dofs | solver s | steps | solves/step | CG its/step | factorisations (s) | solves/s | "
        "Mbond/s | broken | failed |"
    )
    print("|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---|")
    for r in recs:
        print(
            f"| {r['case']} | {r['grid'][0]}x{r['grid'][1]} | {r['degrees_of_freedom']:,d} | "
            f"{r['solver_seconds']:.1f} | "
            f"{r['steps_done']}/{r['load_steps']} | {r['solves_per_step']:.1f} | {r['cg_iterations_per_step']:.1f} | "
            f"{r['factorisations']} ({r['factor_seconds']:.1f}) | {r['solves_per_second']:.2f} | "
            f"{r['bond_updates_per_second'] / 1e6:.1f} | {r['broken_bonds']} | {r['complete_failure']} |"
        )
    return 0


def self_contact_cost(n: int = 400, steps: int = 2500, repeats: int = 5) -> dict:
    """Cost of ice-ice contact per step against the bond force evaluation.

    Runs the fracture case at N with ``contact.self_contact = true`` for
    ``steps`` steps (so cracks exist), then times, in alternation and best of
    ``repeats`` x 10 calls, the bond force evaluation and the contact pass
    (cell list of the nodes with a broken bond, their refresh every 10th call
    included) on the final state.
    """
    from icepd.case import load_case
    from icepd.kernels import numba_threads
    from icepd.model import build_model
    from icepd.solvers import ForceField, solve_dynamic
    from icepd.solvers.contact import ContactForce

    case = load_case(case_path(), [f"grid.nx={n}", f"grid.ny={n}", "contact.self_contact=true"])
    model = build_model(case)
    res = solve_dynamic(model, dt=case.solver.dt, steps=steps, history_every=100, quiet=True)
    field = ForceField(model, linear=False, breaking=True)
    contact = ContactForce(model.contact, model.lattice.shape)
    best_bond = best_contact = float("inf")
    with numba_threads(field.threads):
        field.evaluate(res.u)
        contact.apply(res.u, res.v, 0.0, field.force)
        for _ in range(repeats):
            t0 = time.perf_counter()
            for _ in range(10):
                field.evaluate(res.u, energy=False)
            best_bond = min(best_bond, (time.perf_counter() - t0) / 10)
            t0 = time.perf_counter()
            for _ in range(10):
                contact.apply(res.u, res.v, case.solver.dt, field.force)
            best_contact = min(best_contact, (time.perf_counter() - t0) / 10)
    reset_bonds(model)
    return {
        "n": n,
        "broken_bonds": int(res.history["broken_bonds"][-1]),
        "contact_nodes": int(len(contact.cand_iy)),
        "bond_force_ms": best_bond * 1e3,
        "self_contact_ms": best_contact * 1e3,
        "self_contact_to_bond_force": best_contact / best_bond,
    }
