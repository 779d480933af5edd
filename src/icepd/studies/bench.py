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
  the dynamic solver) / directed bonds, and ``peak_rss_bytes`` (the process's peak resident
  memory; ``peak_rss_source`` says where it was read: ``VmHWM`` on Linux, else ``ru_maxrss``).
"""

from __future__ import annotations

import json
import sys
import time

import numpy as np

from icepd.studies.bench_cases import contact_step
from icepd.studies.bench_setup import (
    CASE_PATH,
    EXIT_BAD_INPUT,
    BenchError,
    _threading_layer,
    build,
    case_path,
    cores,
    cpu_name,
    forced_threads,
    peak_rss,
    time_dynamic,
    with_traction,
)

DEFAULT_SIZES = (100, 200, 400)
QUICK_SIZES = (40, 60)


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
    peak, peak_source = peak_rss()
    rec.update(
        peak_rss_bytes=peak,
        peak_rss_source=peak_source,
        numba_threads=numba.get_num_threads(),
        cpu=cpu_name(),
        cores=cores(),
        threading_layer=_threading_layer(),
    )
    return rec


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
    """Markdown table of benchmark records; the peak memory column names its source (``VmHWM``, ``ru_maxrss``)."""
    sources = sorted({r["peak_rss_source"] for r in recs if "peak_rss_source" in r})
    names = [f"{c[0]} ({', '.join(sources)})" if c[1] == "peak_rss_bytes" and sources else c[0] for c in COLUMNS]
    head = "| " + " | ".join(names) + " |"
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


# ----------------------------------------------------------------- quasi-static strength tests
