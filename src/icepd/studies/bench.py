"""``icepd bench``: bond updates per second of the solvers on the fracture case.

A bond update is one directed bond (each bond seen from both ends) in one
force evaluation: ``model.bonds.directed_count`` per step, whatever the
kernel does internally (the pair kernel computes each pair once).

For every grid size N (``grid.nx = grid.ny = N`` of ``cases/fracture.toml``)
it builds the model, warms the kernels up and measures, best of a few
repeats (the machine may be shared: the best run is the least disturbed):

- ``step_bond_updates_per_s``: explicit dynamics with bond breaking, the
  solver's own loop (force kernel, fused Verlet pass, bookkeeping), from rest;
- ``adr_bond_updates_per_s``: adaptive dynamic relaxation iterations
  (same kinematics; a traction is put on the top edge so there is a load);
  ``adr_linear_bond_updates_per_s`` the same with linear kinematics;
  ``adr_to_step`` the ADR rate over the step rate (the repeats of the two
  alternate, so both see the same machine);
- ``numpy_bond_updates_per_s``: the plain NumPy step (reference kernel and
  NumPy velocity Verlet), after checking that the reference kernel gives the
  numba forces on this model (``numpy_max_rel_diff``);
- memory: ``bytes_per_bond`` = (bond arrays of the model + node arrays of
  the dynamic solver) / directed bonds, and ``peak_rss_bytes``.
"""

from __future__ import annotations

import dataclasses
import json
import os
import platform
import resource
import sys
import time
from contextlib import contextmanager
from pathlib import Path

import numpy as np

CASE_PATH = Path(__file__).resolve().parents[3] / "cases" / "fracture.toml"
DEFAULT_SIZES = (100, 200, 400)
QUICK_SIZES = (40, 60)
EXIT_BAD_INPUT = 2


class BenchError(RuntimeError):
    pass


def case_path() -> Path:
    """``cases/fracture.toml`` of the source tree this package runs from."""
    if not CASE_PATH.is_file():
        raise BenchError(
            f"benchmark case not found: {CASE_PATH} (icepd bench needs the source tree's "
            "cases/fracture.toml; run it from a source checkout, e.g. pip install -e .)"
        )
    return CASE_PATH


def cpu_name() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def cores() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not Linux
        return os.cpu_count() or 1


def peak_rss_bytes() -> int:
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return int(rss if sys.platform == "darwin" else rss * 1024)


@contextmanager
def forced_threads(threads: int | None):
    """Run on ``threads`` numba threads, small problems included (None: the solvers' own choice)."""
    from icepd.kernels import dispatch

    if threads is None:
        yield
        return
    old = dispatch.PARALLEL_MIN_BONDS
    dispatch.PARALLEL_MIN_BONDS = 0
    try:
        with dispatch.numba_threads(threads):
            yield
    finally:
        dispatch.PARALLEL_MIN_BONDS = old


def build(n: int):
    from icepd.case import load_case
    from icepd.model import build_model

    case = load_case(case_path(), [f"grid.nx={n}", f"grid.ny={n}"])
    t0 = time.perf_counter()
    model = build_model(case)
    return case, model, time.perf_counter() - t0


def with_traction(model, pressure: float = 1.0e6):
    """A copy of ``model`` (sharing its arrays) with a traction ``pressure`` (Pa) on the top edge."""
    lat = model.lattice
    body = np.array(model.loads.body_force, copy=True)
    body[1][lat.edge_row("top")] += pressure / lat.dx
    return dataclasses.replace(model, loads=dataclasses.replace(model.loads, body_force=body))


def reset_bonds(model) -> None:
    model.bonds.code[...] = model.bonds.initial_code


def time_dynamic(model, dt: float, steps: int, repeats: int, precision: str = "float64"):
    """Best wall time per step (s) of ``solve_dynamic`` with breaking; the last result."""
    from icepd.solvers import solve_dynamic

    best, res = float("inf"), None
    for _ in range(repeats):
        reset_bonds(model)
        res = solve_dynamic(model, dt=dt, steps=steps, breaking=True, history_every=25, quiet=True, precision=precision)
        best = min(best, res.wall_seconds / steps)
    reset_bonds(model)
    return best, res


def time_adr(model, linear: bool, iterations: int, repeats: int) -> float:
    """Best wall time per ADR iteration (s)."""
    from icepd.solvers import solve_static

    loaded = with_traction(model)
    best = float("inf")
    for _ in range(repeats):
        res = solve_static(
            loaded, linear=linear, tolerance=0.0, max_iterations=iterations, check_every=iterations, quiet=True
        )
        best = min(best, res.wall_seconds / res.iterations)
    return best


def numpy_field_arrays(model, linear: bool, breaking: bool):
    from icepd.solvers import ForceField

    ff = ForceField(model, linear=linear, breaking=breaking)
    return (ff.c_table, ff.s0_table, ff.di, ff.dj, ff.xi_x, ff.xi_y, ff.xi_len, ff.weight_volume)


def numpy_force_check(model, u: np.ndarray, linear: bool) -> float:
    """max |f_numba - f_numpy| / max |f_numpy| at displacements ``u`` (no breaking)."""
    from icepd.kernels.reference import bond_forces_numpy
    from icepd.solvers import ForceField

    ff = ForceField(model, linear=linear, breaking=False)
    f = ff(u).force.copy()
    ny, nx = model.lattice.shape
    ref = np.zeros((2, ny, nx))
    rows = np.zeros(ny), np.zeros(ny), np.zeros(ny, dtype=np.int64)
    bond_forces_numpy(
        u[0], u[1], model.bonds.code.copy(), *numpy_field_arrays(model, linear, False), linear, ref[0], ref[1], *rows
    )
    scale = float(np.abs(ref).max())
    return float(np.abs(f - ref).max() / scale) if scale > 0 else float(np.abs(f).max())


def time_numpy_step(model, dt: float, linear: bool, steps: int, repeats: int) -> float:
    """Best wall time per step (s) of the plain NumPy velocity Verlet step with the reference kernel."""
    from icepd.kernels.reference import bond_forces_numpy

    loads = model.loads
    free, rho = loads.free, model.density
    ny, nx = model.lattice.shape
    tables = numpy_field_arrays(model, linear, True)
    body = np.where(free, loads.body_force, 0.0)
    best = float("inf")
    for _ in range(repeats):
        code = model.bonds.initial_code.copy()
        u = np.zeros((2, ny, nx))
        v = np.where(loads.driven, loads.velocity, 0.0)
        f = np.zeros((2, ny, nx))
        rows = np.zeros(ny), np.zeros(ny), np.zeros(ny, dtype=np.int64)
        acc = np.zeros_like(u)
        t0 = time.perf_counter()
        for _ in range(steps):
            v += 0.5 * dt * acc
            u += dt * v
            bond_forces_numpy(u[0], u[1], code, *tables, linear, f[0], f[1], *rows)
            acc = np.where(free, (f + body) / rho, 0.0)
            v += 0.5 * dt * acc
        best = min(best, (time.perf_counter() - t0) / steps)
    return best


def model_bytes(model, field_bytes: int) -> dict:
    """Bytes of the bond arrays of the model and of the dynamic solver's node arrays."""
    b = model.bonds
    bond = sum(a.nbytes for a in (b.code, b.initial_code, b.geometric, b.precrack_cut))
    ny, nx = model.lattice.shape
    nodes2 = 2 * ny * nx
    solver_nodes = nodes2 * (8 + 8 + 8 + 1)  # u, v, body (float64), free (uint8); force is in the field
    return {"bond_array_bytes": int(bond), "node_array_bytes": int(solver_nodes + field_bytes)}


def measure(
    n: int,
    *,
    steps: int,
    repeats: int,
    adr_iterations: int,
    numpy_steps: int,
    numpy_repeats: int,
    threads: int | None = None,
    numpy: bool = True,
    adr: bool = True,
) -> dict:
    """One record of the benchmark for grid size ``n`` (see the module docstring)."""
    import numba

    from icepd.solvers import ForceField

    case, model, build_s = build(n)
    dt = case.solver.dt
    linear = case.solver.kinematics == "linear"
    directed = model.bonds.directed_count
    rec: dict = {
        "n": n,
        "grid": list(model.lattice.shape),
        "bonds": directed,
        "bond_pairs": model.bonds.count,
        "kinematics": case.solver.kinematics,
        "build_seconds": build_s,
    }
    with forced_threads(threads):
        field = ForceField(model, linear=linear, breaking=True)
        rec["threads"] = field.threads
        rec["kernel"] = field.kernel
        time_dynamic(model, dt, 3, 1)  # warm-up: compile or load the cache
        if adr:
            time_adr(model, linear, 3, 1)
            if not linear:
                time_adr(model, True, 3, 1)
        # repeats in alternation, so the step and the ADR iteration see the same machine
        # (on a shared machine the speed moves by 10-30% from minute to minute)
        step_s = adr_s = adr_lin_s = float("inf")
        for _ in range(repeats):
            s_step, res = time_dynamic(model, dt, steps, 1)
            step_s = min(step_s, s_step)
            if adr:
                adr_s = min(adr_s, time_adr(model, linear, adr_iterations, 1))
                if not linear:
                    adr_lin_s = min(adr_lin_s, time_adr(model, True, adr_iterations, 1))
        rec.update(
            steps=steps,
            repeats=repeats,
            ms_per_step=step_s * 1e3,
            step_bond_updates_per_s=directed / step_s,
            broken_bonds=int(res.history["broken_bonds"][-1]),
        )
        u_state = res.u
        if adr:
            rec.update(
                adr_iterations=adr_iterations,
                ms_per_adr_iteration=adr_s * 1e3,
                adr_bond_updates_per_s=directed / adr_s,
                adr_to_step=step_s / adr_s,
            )
            if not linear:
                rec["adr_linear_bond_updates_per_s"] = directed / adr_lin_s
    if numpy:
        rec["numpy_max_rel_diff"] = numpy_force_check(model, u_state, linear)
        rec["numpy_matches"] = bool(rec["numpy_max_rel_diff"] < 1e-12)
        np_s = time_numpy_step(model, dt, linear, numpy_steps, numpy_repeats)
        rec.update(
            numpy_ms_per_step=np_s * 1e3, numpy_bond_updates_per_s=directed / np_s, speedup_vs_numpy=np_s / step_s
        )
    sizes = model_bytes(model, field.nbytes())
    rec.update(sizes)
    rec["bytes_per_bond"] = (sizes["bond_array_bytes"] + sizes["node_array_bytes"]) / directed
    rec["bond_state_bytes_per_bond"] = model.bonds.code.nbytes / directed
    rec.update(
        peak_rss_bytes=peak_rss_bytes(),
        numba_threads=numba.get_num_threads(),
        cpu=cpu_name(),
        cores=cores(),
        threading_layer=_threading_layer(),
    )
    return rec


def _threading_layer() -> str:
    import numba

    try:
        return numba.threading_layer()
    except ValueError:  # no parallel kernel has run yet
        return "unknown"


def run_sizes(sizes, quick: bool, progress=None) -> list[dict]:
    recs = []
    for n in sizes:
        if quick:
            kw = dict(steps=10, repeats=2, adr_iterations=10, numpy_steps=2, numpy_repeats=1)
        else:
            steps = 200 if n <= 200 else 100
            kw = dict(steps=steps, repeats=3, adr_iterations=steps, numpy_steps=3 if n <= 200 else 2, numpy_repeats=2)
        rec = measure(n, **kw)
        if n == max(sizes):  # one indenter against the same plate (docs/ice_loads.md)
            rec.update(contact_step(n, steps=kw["steps"], rounds=kw["repeats"]))
        recs.append(rec)
        if progress:
            progress(rec)
    return recs


def scaling(sizes, thread_counts=(1, 2), steps: int = 100, rounds: int = 3, progress=None) -> list[dict]:
    """Time per dynamic step vs problem size for each thread count.

    Per size the model is built once and the thread counts are measured in
    alternation, ``rounds`` times, keeping the best of each (so both see the
    same machine load as far as possible).
    """
    import numba

    counts = [t for t in thread_counts if t <= numba.config.NUMBA_NUM_THREADS]
    out = []
    for n in sizes:
        case, model, _ = build(n)
        dt = case.solver.dt
        best = {t: float("inf") for t in counts}
        for t in counts:
            with forced_threads(t):
                time_dynamic(model, dt, 3, 1)
        for _ in range(rounds):
            for t in counts:
                with forced_threads(t):
                    best[t] = min(best[t], time_dynamic(model, dt, steps, 1)[0])
        directed = model.bonds.directed_count
        for t in counts:
            rec = {
                "n": n,
                "bonds": directed,
                "threads": t,
                "steps": steps,
                "ms_per_step": best[t] * 1e3,
                "step_bond_updates_per_s": directed / best[t],
                "ns_per_bond_update": best[t] / directed * 1e9,
            }
            if t != counts[0]:
                rec[f"speedup_vs_{counts[0]}_thread"] = best[counts[0]] / best[t]
            out.append(rec)
            if progress:
                progress(rec)
    return out


COLUMNS = [
    ("N", "n", "{:d}"),
    ("bonds", "bonds", "{:,d}"),
    ("Mbond/s step", "step_bond_updates_per_s", "M"),
    ("Mbond/s ADR", "adr_bond_updates_per_s", "M"),
    ("NumPy Mbond/s", "numpy_bond_updates_per_s", "M"),
    ("ratio", "speedup_vs_numpy", "{:.0f}x"),
    ("ms/step", "ms_per_step", "{:.2f}"),
    ("bytes/bond", "bytes_per_bond", "{:.1f}"),
    ("peak RSS", "peak_rss_bytes", "MiB"),
    ("threads", "threads", "{:d}"),
]


def _cell(rec: dict, key: str, fmt: str) -> str:
    value = rec.get(key)
    if value is None:
        return "-"
    if fmt == "M":
        return f"{value / 1e6:.0f}"
    if fmt == "MiB":
        return f"{value / 2**20:.0f} MiB"
    return fmt.format(value)


def table(recs: list[dict]) -> str:
    """Markdown table of benchmark records."""
    head = "| " + " | ".join(c[0] for c in COLUMNS) + " |"
    rule = "|" + "|".join("---:" for _ in COLUMNS) + "|"
    rows = ["| " + " | ".join(_cell(r, k, f) for _, k, f in COLUMNS) + " |" for r in recs]
    return "\n".join([head, rule] + rows)


def main(quick: bool = False, as_json: bool = False, sizes: list[int] | None = None) -> int:
    """Run the benchmark; print a table (or JSON records with ``as_json``).  Returns the exit status."""
    try:
        case_path()
    except BenchError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    sizes = list(sizes) if sizes else list(QUICK_SIZES if quick else DEFAULT_SIZES)
    if any(n < 8 for n in sizes):
        print("error: --sizes: grid sizes must be at least 8", file=sys.stderr)
        return EXIT_BAD_INPUT

    def progress(rec):
        if not as_json:
            print(
                f"  N={rec['n']}: {rec['step_bond_updates_per_s'] / 1e6:.0f} Mbond/s per step",
                file=sys.stderr,
                flush=True,
            )

    recs = run_sizes(sizes, quick, progress)
    if as_json:
        print(json.dumps(recs, indent=2))
    else:
        r0 = recs[0]
        print(
            f"icepd bench: {CASE_PATH.name}, {r0['kinematics']} kinematics, bond breaking on; "
            f"{r0['cpu']}, {r0['cores']} cores, numba {r0['threading_layer']} threads"
        )
        print("best of repeats (wall clock); a bond update is one directed bond per force evaluation")
        print(table(recs))
        for r in recs:
            if "contact_ms_per_step" in r:
                print(
                    f"N={r['n']}, one rigid indenter: {r['contact_ms_per_step']:.2f} ms per step with contact, "
                    f"{r['no_contact_ms_per_step']:.2f} ms without ({r['contact_step_ratio']:.3f}x; alternating "
                    f"repeats, best of each); {r['contact_nodes']} nodes in contact at the end"
                )
        for r in recs:
            if not r.get("numpy_matches", True):
                print(f"WARNING: N={r['n']}: NumPy reference forces differ by {r['numpy_max_rel_diff']:.2e} (relative)")
    return 0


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


# ----------------------------------------------------------------- quasi-static strength tests

QS_CASES = Path(__file__).resolve().parents[3] / "cases"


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
