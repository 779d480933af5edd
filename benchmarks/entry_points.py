"""The entry points' targets, in alternating runs: ``python benchmarks/run.py --entry-points``.

Each of ``runs`` rounds (6 by default) measures, one after the other on the
same machine state:

1. the warm main job, ``icepd run cases/fracture.toml`` (200 x 200, 2500
   steps, figures, HDF5 and VTU) in a subprocess on a numba cache warmed
   first (:func:`cold_start.run_once`): wall seconds, target under 5 s;
2. the same job from Python, ``icepd.run(icepd.load_case(CASE), OUT)``, with
   its own background process and without it (``ICEPD_BACKGROUND=0``), the
   two in alternating order from round to round: wall seconds of the
   subprocess;
3. the contact step against the plain step at N = 400
   (:func:`icepd.studies.bench_cases.contact_step`, 100 steps, 3 alternating
   repeats, best of each): target ``contact_step_ratio`` <= 1.15.

Writes ``benchmarks/entry_points.json`` with every run and how many met
each target, and the machine's load average before each round (above 2 on
2 cores means other jobs were running: the numbers then say little).
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
CASE = "cases/fracture.toml"
WARM_TARGET_S = 5.0
CONTACT_TARGET = 1.15
API_RUN = "import sys, icepd; icepd.run(icepd.load_case(sys.argv[1]), sys.argv[2])"


def python_api_run(cache: Path, out: Path, background: bool) -> float:
    """Wall seconds of one ``icepd.run()`` of the case with figures, in a subprocess."""
    env = dict(os.environ, NUMBA_CACHE_DIR=str(cache), ICEPD_BACKGROUND="1" if background else "0")
    env.pop("PYTHONDONTWRITEBYTECODE", None)
    t0 = time.perf_counter()
    proc = subprocess.run(
        [sys.executable, "-c", API_RUN, CASE, str(out)], cwd=ROOT, env=env, capture_output=True, text=True
    )
    wall = time.perf_counter() - t0
    if proc.returncode != 0:
        raise RuntimeError(f"icepd.run() failed ({proc.returncode}):\n{proc.stderr[-2000:]}")
    return wall


def measure(runs: int = 6, say=print, contact_n: int = 400) -> dict:
    """``runs`` rounds of the three measurements; returns the records and the target counts."""
    sys.path.insert(0, str(HERE))
    import cold_start
    from icepd.studies.bench_cases import contact_step

    rounds = []
    with tempfile.TemporaryDirectory(prefix="icepd-entry-") as tmp:
        tmp = Path(tmp)
        cache = tmp / "cache"
        cache.mkdir()
        cold_start.run_once(cache, tmp / "first", figures=True)  # warms the cache
        python_api_run(cache, tmp / "first-api", background=True)
        contact_step(contact_n, steps=10, rounds=1)  # compiles the contact kernels here
        for r in range(runs):
            load = os.getloadavg()[0] if hasattr(os, "getloadavg") else None
            main = cold_start.run_once(cache, tmp / f"main-{r}", figures=True)
            api = {}
            for background in (True, False) if r % 2 == 0 else (False, True):
                api[background] = python_api_run(cache, tmp / f"api-{r}-{int(background)}", background)
            contact = contact_step(contact_n, steps=100, rounds=3)
            rec = {
                "load_average": load,
                "main_wall_seconds": main["wall_seconds"],
                "main_solver_seconds": main["solver_seconds"],
                "api_wall_seconds": api[True],
                "api_no_background_wall_seconds": api[False],
                **contact,
            }
            rounds.append(rec)
            say(
                f"  round {r + 1}: load {load:.2f}; main job {rec['main_wall_seconds']:.2f} s "
                f"(solver {rec['main_solver_seconds']:.2f} s); icepd.run() {api[True]:.2f} s with its "
                f"background process, {api[False]:.2f} s without; contact step {contact['contact_step_ratio']:.3f}x"
            )
    return {
        "case": CASE,
        "runs": rounds,
        "cpu_count": len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count(),
        "warm_under_5_s": sum(r["main_wall_seconds"] < WARM_TARGET_S for r in rounds),
        "contact_within_1_15": sum(r["contact_step_ratio"] <= CONTACT_TARGET for r in rounds),
        "api_background_faster": sum(r["api_wall_seconds"] < r["api_no_background_wall_seconds"] for r in rounds),
    }


def table(res: dict) -> str:
    lines = [
        "| round | load | main job, warm (s) | solver (s) | `icepd.run()` (s) | without background (s) "
        "| contact / plain step |",
        "|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for i, r in enumerate(res["runs"], 1):
        lines.append(
            f"| {i} | {r['load_average']:.2f} | {r['main_wall_seconds']:.2f} | {r['main_solver_seconds']:.2f} | "
            f"{r['api_wall_seconds']:.2f} | {r['api_no_background_wall_seconds']:.2f} | "
            f"{r['contact_step_ratio']:.3f} |"
        )
    n = len(res["runs"])
    lines += [
        "",
        f"warm main job under {WARM_TARGET_S:g} s in {res['warm_under_5_s']} of {n}; contact step <= "
        f"{CONTACT_TARGET}x in {res['contact_within_1_15']} of {n}; icepd.run() faster with its background "
        f"process in {res['api_background_faster']} of {n}",
    ]
    return "\n".join(lines)
