"""Memory and build time of the model against the grid size: ``python benchmarks/memory.py``.

For each N (the fracture case at N x N nodes, a short dynamic run), a fresh
process (``--probe N``) measures:

- ``build_seconds``: wall time of :func:`icepd.model.build_model`;
- ``build_peak_bytes``: the process's peak resident memory (``VmHWM``)
  when the model is built (imports included);
- ``solver_steady_bytes``: the largest resident memory sampled at the
  solver's history steps (model and solver state in memory);
- ``run_peak_bytes``: the peak resident memory of the whole run
  (:func:`icepd.driver.runner.run` without figures: solve, result arrays, HDF5 and VTU);
- ``memory_bytes``: :meth:`icepd.model.Model.memory_bytes`, the prediction.

Peaks are whole-process numbers (Linux ``VmHWM``), so they include the
interpreter and the libraries (the ``baseline_bytes`` right after import).
Run one size at a time on a shared machine; sizes run one after another.
``python benchmarks/run.py --memory`` calls this and adds the records to
``benchmarks/results.json``.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SIZES = (100, 200, 500, 1000, 1500, 2000)


def _rss() -> int:
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")


def _peak() -> int:
    """Peak resident memory of this process image (bytes): ``VmHWM`` where Linux has it
    (:func:`icepd.studies.bench_setup.peak_rss`; not ``ru_maxrss``, which Linux carries over
    an exec from the parent's image, so a probe started from a test session would report
    the session's peak)."""
    from icepd.studies.bench_setup import peak_rss

    return peak_rss()[0]


def probe(n: int, steps: int, vtu: bool = True) -> dict:
    """Measure one size in this (fresh) process."""
    sys.path.insert(0, str(ROOT / "src"))
    import icepd
    from icepd.driver.runner import run
    from icepd.model import build_model

    baseline = _rss()
    case = icepd.load_case(
        ROOT / "cases" / "fracture.toml",
        [
            f"grid.nx={n}",
            f"grid.ny={n}",
            f"solver.steps={steps}",
            "solver.history_every=5",
            "output.figures=false",
            f"output.vtu={'true' if vtu else 'false'}",
        ],
    )
    t0 = time.perf_counter()
    model = build_model(case)
    build_seconds = time.perf_counter() - t0
    build_peak, after_build = _peak(), _rss()
    samples = []

    def sampler(model, state):
        samples.append(_rss())
        return {}

    with tempfile.TemporaryDirectory() as tmp:
        run(case, Path(tmp) / "run", model=model, observers=[sampler], figures=False)
    return {
        "n": n,
        "nodes": model.nodes,
        "grid": list(model.lattice.shape),
        "bonds": model.bonds.count,
        "bond_slots": int(model.bonds.code.size),
        "code_bytes": int(model.bonds.code.itemsize),
        "steps": steps,
        "vtu": vtu,
        "build_seconds": build_seconds,
        "baseline_bytes": baseline,
        "build_peak_bytes": build_peak,
        "after_build_bytes": after_build,
        "solver_steady_bytes": max(samples),
        "run_peak_bytes": _peak(),
        "memory_bytes": model.memory_bytes(),
    }


def measure(sizes=SIZES, steps: int = 20, say=print, vtu: bool = True) -> list[dict]:
    """One fresh process per size, one after another."""
    out = []
    for n in sizes:
        t0 = time.perf_counter()
        proc = subprocess.run(
            [sys.executable, __file__, "--probe", str(n), "--steps", str(steps)] + ([] if vtu else ["--no-vtu"]),
            capture_output=True,
            text=True,
        )
        if proc.returncode != 0:
            raise RuntimeError(f"memory probe N = {n} failed:\n{proc.stderr[-2000:]}")
        rec = json.loads(proc.stdout.strip().splitlines()[-1])
        rec["probe_seconds"] = time.perf_counter() - t0
        say(
            f"N = {n}: build {rec['build_seconds']:.2f} s, build peak {rec['build_peak_bytes'] / 1e6:.0f} MB, "
            f"solver {rec['solver_steady_bytes'] / 1e6:.0f} MB, run peak {rec['run_peak_bytes'] / 1e6:.0f} MB, "
            f"predicted {rec['memory_bytes'] / 1e6:.0f} MB"
        )
        out.append(rec)
    return out


def table(recs: list[dict]) -> str:
    """Markdown table of :func:`measure` records."""
    lines = [
        "| N | nodes | bonds | build (s) | build s per million nodes | build peak (MB) | solver (MB) "
        "| build / solver | run peak (MB) | memory_bytes (MB) | prediction error |",
        "|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for r in recs:
        err = r["memory_bytes"] / r["run_peak_bytes"] - 1.0
        lines.append(
            f"| {r['n']} | {r['nodes']} | {r['bonds']} | {r['build_seconds']:.2f} | "
            f"{r['build_seconds'] / r['nodes'] * 1e6:.2f} | {r['build_peak_bytes'] / 1e6:.0f} | "
            f"{r['solver_steady_bytes'] / 1e6:.0f} | {r['build_peak_bytes'] / r['solver_steady_bytes']:.2f} | "
            f"{r['run_peak_bytes'] / 1e6:.0f} | {r['memory_bytes'] / 1e6:.0f} | {err * 100:+.1f}% |"
        )
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=list(SIZES))
    ap.add_argument("--steps", type=int, default=20, help="dynamic steps of each run")
    ap.add_argument("--no-vtu", action="store_true", help="runs without fields.vtu (output.vtu = false)")
    ap.add_argument("--probe", type=int, help=argparse.SUPPRESS)
    ap.add_argument("--json", help="also write the records to this file")
    args = ap.parse_args(argv)
    if args.probe:
        print(json.dumps(probe(args.probe, args.steps, vtu=not args.no_vtu)))
        return 0
    recs = measure(args.sizes, args.steps, say=lambda m: print(m, file=sys.stderr, flush=True), vtu=not args.no_vtu)
    if args.json:
        Path(args.json).write_text(json.dumps(recs, indent=2) + "\n")
    print(table(recs))
    return 0


if __name__ == "__main__":
    sys.exit(main())
