"""Benchmarks of icepd on the fracture case: ``python benchmarks/run.py``.

Writes ``benchmarks/results.json`` and prints:

1. the ``icepd bench`` table (N = 100, 200, 400: dynamic step with breaking,
   ADR iteration, NumPy reference, memory);
2. scaling: time per dynamic step against the number of bonds, N = 75 ... 400,
   on 1 and 2 threads (measured in alternation, best of a few rounds);
3. float32 against float64 (speed, and displacement/damage differences after
   a fracture run), when the solvers offer ``precision="float32"``.

``--memory`` instead measures only the model build's peak memory and time
and the run's peak memory against N = 100 ... 2000 (``benchmarks/memory.py``,
one process per size; writes ``benchmarks/memory.json``).

``--cold-start`` instead times the README's main job, ``icepd run
cases/fracture.toml``, from an empty numba cache and then warm, with and
without figures (``benchmarks/cold_start.py``; writes
``benchmarks/cold_start.json``).

Options: ``--quick`` (small sizes, for a smoke test), ``--passes K`` (repeat
everything K times, keep the fastest of each measurement), ``--run-case`` (also
time ``icepd run cases/fracture.toml`` at N = 400, 2500 steps, in a
subprocess with a warm cache, with its figures and without, and the
start-up time of tiny cases), ``--out PATH``.

Timings are wall clock, best of repeats: on a shared machine the best run is
the least disturbed one; compare numbers from the same run only.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))

from icepd.studies import bench, bench_setup  # noqa: E402


def scaling_table(recs) -> str:
    lines = [
        "| N | bonds | threads | ms/step | Mbond/s | ns per bond update | speed-up |",
        "|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for r in recs:
        sp = next((v for k, v in r.items() if k.startswith("speedup_vs_")), None)
        lines.append(
            f"| {r['n']} | {r['bonds']:,} | {r['threads']} | {r['ms_per_step']:.2f} | "
            f"{r['step_bond_updates_per_s'] / 1e6:.0f} | {r['ns_per_bond_update']:.2f} | "
            f"{'' if sp is None else f'{sp:.2f}x'} |"
        )
    return "\n".join(lines)


def precision_study(n: int, steps: int) -> dict | None:
    """float32 against float64 on the fracture case: speed, and the differences of u and damage.

    For scale, a second float64 run with the gather kernel (the same physics
    with round-off-level differences: other summation order) shows how much a
    fracture run amplifies round-off by itself.
    """
    import inspect

    import numpy as np

    from icepd.kernels.bond_state import damage
    from icepd.solvers import forces, solve_dynamic

    if "precision" not in inspect.signature(solve_dynamic).parameters or "float32" not in forces.PRECISIONS:
        return None
    case, model, _ = bench_setup.build(n)
    dt = case.solver.dt
    real = model.lattice.real
    out = {"n": n, "steps": steps, "bonds": model.bonds.directed_count}
    runs = {}
    for label, prec, kernel in (
        ("float64", "float64", "pair"),
        ("float64_gather", "float64", "gather"),
        ("float32", "float32", "pair"),
    ):
        symmetric = forces.codes_symmetric
        if kernel == "gather":
            forces.codes_symmetric = lambda code, stencil: False  # force the gather kernel
        try:
            bench_setup.time_dynamic(model, dt, 3, 1, precision=prec)
            step_s, _ = bench_setup.time_dynamic(model, dt, 100, 3, precision=prec)
            bench_setup.reset_bonds(model)
            res = solve_dynamic(model, dt=dt, steps=steps, breaking=True, history_every=25, quiet=True, precision=prec)
        finally:
            forces.codes_symmetric = symmetric
        runs[label] = {
            "u": res.u[:, real],
            "damage": damage(model.lattice, model.bonds)[real],
            "broken": int(res.history["broken_bonds"][-1]),
            "ms_per_step": step_s * 1e3,
        }
        bench_setup.reset_bonds(model)
    ref = runs["float64"]
    u_scale = float(np.abs(ref["u"]).max())
    u_rms = float(np.sqrt(np.mean(ref["u"] ** 2)))
    out.update(
        u_max_abs_float64=u_scale,
        broken_bonds_float64=ref["broken"],
        damage_mean_float64=float(ref["damage"].mean()),
        ms_per_step_float64=ref["ms_per_step"],
    )
    for label in ("float32", "float64_gather"):
        r = runs[label]
        du = np.abs(r["u"] - ref["u"])
        dd = np.abs(r["damage"] - ref["damage"])
        out[label] = {
            "ms_per_step": r["ms_per_step"],
            "speedup": ref["ms_per_step"] / r["ms_per_step"],
            "u_max_rel_diff": float(du.max() / u_scale),
            "u_rms_rel_diff": float(np.sqrt(np.mean(du**2)) / u_rms),
            "broken_bonds": r["broken"],
            "damage_max_abs_diff": float(dd.max()),
            "damage_mean_abs_diff": float(dd.mean()),
            "nodes_damage_diff_over_0.1": int(np.count_nonzero(dd > 0.1)),
            "real_nodes": int(real.sum()),
        }
    return out


def rate_during_fracture(n: int, steps: int = 2500, every: int = 100) -> dict:
    """Bond updates per second over a whole fracture run, per window of ``every`` steps.

    An observer stamps the wall clock at each history step, so the windows
    with crack growth (bond breaking) can be compared with the elastic start.
    """
    import numpy as np

    from icepd.solvers import solve_dynamic

    case, model, _ = bench_setup.build(n)
    bench_setup.time_dynamic(model, case.solver.dt, 3, 1)
    bench_setup.reset_bonds(model)
    stamp = lambda model, state: {"wall": time.perf_counter()}  # noqa: E731
    res = solve_dynamic(
        model, dt=case.solver.dt, steps=steps, breaking=True, history_every=every, quiet=True, observers=[stamp]
    )
    bench_setup.reset_bonds(model)
    h = res.history
    wall, broken, step = np.diff(h["wall"]), np.diff(h["broken_bonds"]), np.diff(h["step"])
    rate = model.bonds.directed_count * step / wall
    crack = broken > 0
    return {
        "n": n,
        "steps": steps,
        "window": every,
        "broken_bonds": int(h["broken_bonds"][-1]),
        "whole_run_bond_updates_per_s": res.bond_updates_per_second,
        "median_rate_elastic_windows": float(np.median(rate[~crack])) if (~crack).any() else None,
        "median_rate_breaking_windows": float(np.median(rate[crack])) if crack.any() else None,
        "windows": [
            {"end_step": int(e), "broken": int(b), "bond_updates_per_s": float(r)}
            for e, b, r in zip(h["step"][1:], broken, rate)
        ],
    }


def run_case_timing(n: int = 400) -> dict:
    """Wall time of ``icepd run cases/fracture.toml`` at N, as a user runs it (figures
    and all), and again with ``--no-figures``; the numba cache is warmed by a short run first."""
    exe = [sys.executable, "-m", "icepd.cli"]
    base = ["run", str(ROOT / "cases" / "fracture.toml"), "--set", f"grid.nx={n}", "--set", f"grid.ny={n}", "--quiet"]
    out = {"n": n}
    with tempfile.TemporaryDirectory() as tmp:
        subprocess.run(
            exe + base + ["--no-figures", "--set", "solver.steps=5", "--out", f"{tmp}/warm"],
            check=True,
            capture_output=True,
            cwd=ROOT,
        )
        for key, extra in (("", []), ("no_figures_", ["--no-figures"])):
            t0 = time.perf_counter()
            proc = subprocess.run(
                exe + base + extra + ["--out", f"{tmp}/run{key}"], check=True, capture_output=True, text=True, cwd=ROOT
            )
            wall = time.perf_counter() - t0
            summary = json.loads((Path(tmp) / f"run{key}" / "summary.json").read_text())
            out[f"{key}command"] = " ".join(["icepd"] + base[:1] + ["cases/fracture.toml"] + base[2:] + extra)
            out[f"{key}wall_seconds"] = wall
            out[f"{key}solver_seconds"] = summary.get("solver_seconds")
            if not key:
                out.update(
                    steps=summary.get("steps"),
                    broken_bonds=summary.get("broken_bonds"),
                    bond_updates_per_second=summary.get("bond_updates_per_second"),
                    stdout=proc.stdout.strip(),
                )
    return out


def startup_timing(repeats: int = 3) -> dict:
    """Wall time of a warm ``icepd run`` of tiny cases (20 x 20 nodes, figures and all): start-up cost."""
    exe = [sys.executable, "-m", "icepd.cli", "run"]
    cases = {"static": ["cases/uniaxial.toml"], "fracture": ["cases/fracture.toml"]}
    out = {}
    with tempfile.TemporaryDirectory() as tmp:
        for name, case in cases.items():
            cmd = case + ["--set", "grid.nx=20", "--set", "grid.ny=20", "--quiet"]
            subprocess.run(exe + cmd + ["--out", f"{tmp}/warm-{name}"], check=True, capture_output=True, cwd=ROOT)
            best = float("inf")
            for i in range(repeats):
                t0 = time.perf_counter()
                subprocess.run(exe + cmd + ["--out", f"{tmp}/{name}{i}"], check=True, capture_output=True, cwd=ROOT)
                best = min(best, time.perf_counter() - t0)
            out[f"{name}_command"] = "icepd run " + " ".join(cmd)
            out[f"{name}_seconds"] = best
    return out


def measure_all(args, say) -> dict:
    """One pass of every measurement."""
    sizes = [40, 60] if args.quick else [100, 200, 400]
    scale_sizes = [40, 60] if args.quick else [75, 100, 150, 200, 300, 400]
    say(f"bench sizes {sizes} ...")
    recs = bench.run_sizes(
        sizes, args.quick, lambda r: say(f"  N={r['n']}: {r['step_bond_updates_per_s'] / 1e6:.0f} Mbond/s")
    )
    say(f"scaling sizes {scale_sizes}, 1 and 2 threads ...")
    scal = bench.scaling(
        scale_sizes,
        steps=20 if args.quick else 100,
        rounds=2 if args.quick else 3,
        progress=lambda r: say(f"  N={r['n']} threads={r['threads']}: {r['ms_per_step']:.2f} ms/step"),
    )
    say("precision study ...")
    prec = precision_study(60 if args.quick else 200, 200 if args.quick else 2500)
    say("rate during a fracture run ...")
    during = rate_during_fracture(60 if args.quick else 400, 200 if args.quick else 2500, 20 if args.quick else 100)
    r0 = recs[0]
    result = {
        "machine": {
            "cpu": r0["cpu"],
            "cores": r0["cores"],
            "threading_layer": r0["threading_layer"],
            "numba_threads": r0["numba_threads"],
        },
        "bench": recs,
        "scaling": scal,
        "precision": prec,
        "during_fracture": during,
    }
    if args.run_case:
        say("icepd run at N = 400 ...")
        result["run_case"] = run_case_timing(400)
        say("start-up (tiny cases) ...")
        result["startup"] = startup_timing()
    return result


ADR_KEYS = (
    "adr_iterations",
    "ms_per_adr_iteration",
    "adr_bond_updates_per_s",
    "adr_linear_bond_updates_per_s",
    "adr_to_step",
)
NUMPY_KEYS = ("numpy_ms_per_step", "numpy_bond_updates_per_s", "numpy_max_rel_diff", "numpy_matches")


def best_of(results: list[dict]) -> dict:
    """Merge passes, keeping the fastest measurement of each kind.

    Per bench size: the step, ADR and NumPy figures each from the pass where
    they were fastest (``speedup_vs_numpy`` recomputed), peak RSS from the
    first pass (later passes inherit the first pass's peak).  Per (size,
    threads) of the scaling table, the fastest pass (speed-ups recomputed).
    """
    out = dict(results[0])
    bench_recs = []
    for i in range(len(results[0]["bench"])):
        cands = [r["bench"][i] for r in results]
        rec = dict(max(cands, key=lambda x: x["step_bond_updates_per_s"]))
        if "adr_bond_updates_per_s" in rec:
            best = max(cands, key=lambda x: x["adr_bond_updates_per_s"])
            rec.update({k: best[k] for k in ADR_KEYS if k in best})
        if "numpy_bond_updates_per_s" in rec:
            best = max(cands, key=lambda x: x["numpy_bond_updates_per_s"])
            rec.update({k: best[k] for k in NUMPY_KEYS if k in best})
            rec["speedup_vs_numpy"] = rec["numpy_ms_per_step"] / rec["ms_per_step"]
            rec["numpy_matches"] = all(c["numpy_matches"] for c in cands)
        rec["peak_rss_bytes"] = cands[0]["peak_rss_bytes"]
        rec["peak_rss_source"] = cands[0].get("peak_rss_source", "ru_maxrss")
        bench_recs.append(rec)
    out["bench"] = bench_recs
    scal = [
        dict(min((r["scaling"][i] for r in results), key=lambda x: x["ms_per_step"]))
        for i in range(len(results[0]["scaling"]))
    ]
    single = {rec["n"]: rec["ms_per_step"] for rec in scal if rec["threads"] == 1}
    for rec in scal:
        for key in [k for k in rec if k.startswith("speedup_vs_")]:
            rec[key] = single[rec["n"]] / rec["ms_per_step"]
    out["scaling"] = scal
    out["during_fracture"] = max(
        (r["during_fracture"] for r in results), key=lambda x: x["whole_run_bond_updates_per_s"]
    )
    if results[0].get("precision"):
        out["precision"] = min((r["precision"] for r in results), key=lambda x: x["ms_per_step_float64"])
    if "run_case" in results[0]:
        out["run_case"] = min((r["run_case"] for r in results), key=lambda x: x["wall_seconds"])
    if "startup" in results[0]:
        out["startup"] = {
            k: (min(r["startup"][k] for r in results) if k.endswith("_seconds") else v)
            for k, v in results[0]["startup"].items()
        }
    out["passes"] = len(results)
    out["by_pass"] = {
        "step_bond_updates_per_s": {
            str(rec["n"]): [r["bench"][i]["step_bond_updates_per_s"] for r in results]
            for i, rec in enumerate(results[0]["bench"])
        },
        "adr_to_step": {
            str(rec["n"]): [r["bench"][i].get("adr_to_step") for r in results]
            for i, rec in enumerate(results[0]["bench"])
        },
        "run_case_wall_seconds": [r["run_case"]["wall_seconds"] for r in results if "run_case" in r],
        "whole_fracture_run_bond_updates_per_s": [
            r["during_fracture"]["whole_run_bond_updates_per_s"] for r in results
        ],
    }
    return out


def memory_scaling(say) -> int:
    """Peak memory and build time against N (:mod:`benchmarks.memory`), one fresh process per size."""
    sys.path.insert(0, str(ROOT / "benchmarks"))
    import memory

    recs = memory.measure(say=say)
    out = ROOT / "benchmarks" / "memory.json"
    out.write_text(json.dumps({"command": "python benchmarks/run.py --memory", "sizes": recs}, indent=2) + "\n")
    print(memory.table(recs))
    print(f"written {out}")
    return 0


def cold_start(say, rounds: int, cpu_name: str | None = None) -> int:
    """Cold and warm ``icepd run cases/fracture.toml`` (:mod:`benchmarks.cold_start`), each cold run
    with a fresh numba cache directory of its own; ``cpu_name``: numba compiles for that CPU
    (``haswell``: AVX2 only), written to ``cold_start_CPU.json``."""
    sys.path.insert(0, str(ROOT / "benchmarks"))
    import cold_start as cs

    res = cs.measure(rounds=rounds, say=say, env_extra={"NUMBA_CPU_NAME": cpu_name} if cpu_name else None)
    res["command"] = (
        "python benchmarks/run.py --cold-start"
        + (f" --passes {rounds}" if rounds > 1 else "")
        + (f" --cpu-name {cpu_name}" if cpu_name else "")
    )
    out = ROOT / "benchmarks" / (f"cold_start_{cpu_name}.json" if cpu_name else "cold_start.json")
    out.write_text(json.dumps(res, indent=2) + "\n")
    print(cs.table(res))
    print(f"written {out}")
    return 0


def entry_points(say, runs: int) -> int:
    """The entry points' targets in ``runs`` alternating rounds (:mod:`benchmarks.entry_points`):
    the warm main job, ``icepd.run()`` with and without its background process, the contact
    step against the plain one; writes ``benchmarks/entry_points.json``."""
    sys.path.insert(0, str(ROOT / "benchmarks"))
    import entry_points as ep

    res = ep.measure(runs=runs, say=say)
    res["command"] = f"python benchmarks/run.py --entry-points --passes {runs}"
    out = ROOT / "benchmarks" / "entry_points.json"
    out.write_text(json.dumps(res, indent=2) + "\n")
    print(ep.table(res))
    print(f"written {out}")
    return 0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="small sizes (smoke test)")
    ap.add_argument("--run-case", action="store_true", help="also time icepd run at N = 400 (about a minute)")
    ap.add_argument(
        "--passes",
        type=int,
        default=1,
        help="repeat everything and keep the fastest of each measurement (shared machines)",
    )
    ap.add_argument("--out", default=str(ROOT / "benchmarks" / "results.json"))
    ap.add_argument(
        "--memory",
        action="store_true",
        help="only the model build's memory and time against N, "
        "100 ... 2000 (benchmarks/memory.py; writes benchmarks/memory.json)",
    )
    ap.add_argument(
        "--cold-start",
        action="store_true",
        help="only icepd run cases/fracture.toml from an empty "
        "numba cache, then warm (benchmarks/cold_start.py; writes benchmarks/cold_start.json)",
    )
    ap.add_argument(
        "--entry-points",
        action="store_true",
        help="only the entry points' targets in --passes alternating rounds (default 6): the warm main job, "
        "icepd.run() with and without its background process, the contact step against the plain step "
        "(benchmarks/entry_points.py; writes benchmarks/entry_points.json)",
    )
    ap.add_argument("--cpu-name", help="--cold-start: numba compiles for this CPU (NUMBA_CPU_NAME; haswell = AVX2)")
    args = ap.parse_args(argv)
    say = lambda msg: print(msg, file=sys.stderr, flush=True)  # noqa: E731
    if args.memory:
        return memory_scaling(say)
    if args.cold_start:
        return cold_start(say, max(1, args.passes), args.cpu_name)
    if args.entry_points:
        return entry_points(say, args.passes if args.passes > 1 else 6)

    passes = []
    for k in range(max(1, args.passes)):
        say(f"pass {k + 1} of {args.passes}")
        passes.append(measure_all(args, say))
    result = best_of(passes)
    result["command"] = " ".join(["python benchmarks/run.py"] + (argv if argv is not None else sys.argv[1:]))
    recs, scal, prec, during = result["bench"], result["scaling"], result["precision"], result["during_fracture"]
    Path(args.out).write_text(json.dumps(result, indent=2) + "\n")
    print(
        f"# icepd benchmarks ({result['machine']['cpu']}, {result['machine']['cores']} cores, "
        f"numba {result['machine']['threading_layer']})\n"
    )
    print(bench.table(recs) + "\n")
    print("Scaling (dynamic step with breaking, from rest):\n")
    print(scaling_table(scal) + "\n")
    med = lambda x: "-" if x is None else f"{x / 1e6:.0f}"  # noqa: E731
    print(
        f"Whole fracture run, N = {during['n']}, {during['steps']} steps, {during['broken_bonds']} bonds broken: "
        f"{during['whole_run_bond_updates_per_s'] / 1e6:.0f} Mbond/s; median over {during['window']}-step windows "
        f"without breaking {med(during['median_rate_elastic_windows'])}, with breaking "
        f"{med(during['median_rate_breaking_windows'])} Mbond/s\n"
    )
    if prec:
        print(
            f"float32 and a float64 round-off twin (gather kernel) against float64, N = {prec['n']}, "
            f"{prec['steps']} steps ({prec['broken_bonds_float64']} bonds broken in float64):\n"
        )
        print(
            "| run | ms/step | u max diff / max u | u rms diff / rms u | broken bonds | damage mean diff "
            "| nodes with damage diff > 0.1 |"
        )
        print("|---|---:|---:|---:|---:|---:|---:|")
        for label in ("float32", "float64_gather"):
            r = prec[label]
            print(
                f"| {label} | {r['ms_per_step']:.2f} | {r['u_max_rel_diff']:.2e} | {r['u_rms_rel_diff']:.2e} | "
                f"{r['broken_bonds']} | {r['damage_mean_abs_diff']:.2e} | {r['nodes_damage_diff_over_0.1']} |"
            )
        print()
    if "run_case" in result:
        rc = result["run_case"]
        print(
            f"`{rc['command']}`: {rc['wall_seconds']:.1f} s wall ({rc['solver_seconds']:.1f} s solver), "
            f"{rc['broken_bonds']} bonds broken; with --no-figures {rc['no_figures_wall_seconds']:.1f} s\n"
        )
    if "startup" in result:
        su = result["startup"]
        print(
            f"start-up, warm cache: `{su['static_command']}` {su['static_seconds']:.2f} s, "
            f"`{su['fracture_command']}` {su['fracture_seconds']:.2f} s\n"
        )
    print(f"written {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
