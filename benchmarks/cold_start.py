"""Cold and warm start of the README's main job, ``icepd run cases/fracture.toml``.

``python benchmarks/run.py --cold-start`` (writes ``benchmarks/cold_start.json``).

The case as shipped (200 x 200 nodes, 2500 steps, dynamic with breaking) is
run in a subprocess whose numba cache is a fresh, empty directory
(``NUMBA_CACHE_DIR``; the cache other processes use is left alone), so the
first run compiles every kernel it needs, as on a fresh install; the same
command is then repeated against that cache (warm).  Both with
``--no-figures`` and with figures, each pair from its own empty cache.

Per run: wall seconds of the whole command; CPU seconds (user + sys of the
child process, all its threads, from ``getrusage(RUSAGE_CHILDREN)``), which a
busy machine disturbs much less than wall time; and from the run's
``summary.json`` the seconds numba spent compiling or loading kernels
(``compile_seconds``) and the solver's own seconds.  ``compile_cpu_seconds``
(cold CPU minus the best warm CPU) is the compile's cost on its own,
measured in CPU time.

A fresh install has no bytecode of icepd's own modules either (an editable
install compiles none): the cold run deletes ``src/icepd``'s ``.pyc`` files
first, and every run uses Python's default of writing bytecode, so a warm
run finds it as on a user's machine (``PYTHONDONTWRITEBYTECODE``, set on some
build machines, is removed from the runs' environment; with it, each run
compiles icepd's modules anew, 0.2-0.3 s).  Not cleared: the installed
libraries' bytecode and matplotlib's font cache, which an install builds once.
The machine's load average before each round is recorded.
"""

from __future__ import annotations

import json
import os
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
CASE = "cases/fracture.toml"


def _children_cpu() -> float:
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def clear_bytecode() -> int:
    """Delete the ``.pyc`` files of icepd's own modules (as after a fresh install); returns how many."""
    files = list((ROOT / "src" / "icepd").rglob("*.pyc"))
    for f in files:
        f.unlink(missing_ok=True)
    return len(files)


def run_once(cache_dir: Path, out_dir: Path, figures: bool, extra: tuple = (), env_extra: dict | None = None) -> dict:
    """One ``icepd run`` of the case in a subprocess with ``NUMBA_CACHE_DIR=cache_dir``."""
    cmd = [sys.executable, "-m", "icepd.cli", "run", CASE, "--quiet", "--out", str(out_dir), *extra]
    if not figures:
        cmd.append("--no-figures")
    env = dict(os.environ, NUMBA_CACHE_DIR=str(cache_dir))
    env.pop("PYTHONDONTWRITEBYTECODE", None)
    env.update(env_extra or {})
    cpu0 = _children_cpu()
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, text=True)
    wall = time.perf_counter() - t0
    cpu = _children_cpu() - cpu0
    if proc.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)} failed ({proc.returncode}):\n{proc.stderr[-2000:]}")
    summary = json.loads((out_dir / "summary.json").read_text())
    return {
        "wall_seconds": wall,
        "cpu_seconds": cpu,
        "compile_seconds": summary.get("compile_seconds"),
        "solver_seconds": summary.get("solver_seconds"),
        "steps": summary.get("steps"),
        "bond_updates_per_second": summary.get("bond_updates_per_second"),
    }


def measure(warm_repeats: int = 2, rounds: int = 1, say=print, env_extra: dict | None = None) -> dict:
    """Cold then warm runs, without and with figures; ``rounds`` repetitions keep the best of each.
    ``env_extra``: more environment of the runs (``NUMBA_CPU_NAME=haswell``: the AVX2 code path)."""
    records: dict[str, list[dict]] = {}
    with tempfile.TemporaryDirectory(prefix="icepd-cold-") as tmp:
        tmp = Path(tmp)
        for r in range(rounds):
            for figures in (False, True):
                tag = "figures" if figures else "no_figures"
                cache = tmp / f"cache-{tag}-{r}"
                cache.mkdir()
                clear_bytecode()
                load = os.getloadavg()[0] if hasattr(os, "getloadavg") else None
                runs = []
                for i in range(1 + warm_repeats):
                    rec = run_once(cache, tmp / f"run-{tag}-{r}-{i}", figures, env_extra=env_extra)
                    rec["load_average"] = load
                    runs.append(rec)
                    say(
                        f"  {tag} {'cold' if i == 0 else 'warm'}: {rec['wall_seconds']:.1f} s wall, "
                        f"{rec['cpu_seconds']:.1f} s CPU, compile {rec['compile_seconds']} s"
                    )
                shutil.rmtree(cache, ignore_errors=True)
                records.setdefault(f"{tag}_cold", []).append(runs[0])
                records.setdefault(f"{tag}_warm", []).extend(runs[1:])
    out = {
        "case": CASE,
        "command": f"icepd run {CASE}",
        "rounds": rounds,
        "warm_repeats": warm_repeats,
        "environment": dict(env_extra or {}),
        "cpu_count": len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count(),
    }
    for key, recs in records.items():
        out[key] = min(recs, key=lambda x: x["wall_seconds"])
        out[key]["wall_seconds_all"] = [x["wall_seconds"] for x in recs]
        out[key]["cpu_seconds_all"] = [x["cpu_seconds"] for x in recs]
    for tag in ("no_figures", "figures"):
        out[f"{tag}_compile_cpu_seconds"] = min(out[f"{tag}_cold"]["cpu_seconds_all"]) - min(
            out[f"{tag}_warm"]["cpu_seconds_all"]
        )
    return out


def table(res: dict) -> str:
    lines = [
        f"`icepd run {res['case']}` (200 x 200, 2500 steps), best of {res['rounds']} round(s):",
        "",
        "| run | figures | wall (s) | CPU (s) | numba compile/load (s) | solver (s) |",
        "|---|---|---:|---:|---:|---:|",
    ]
    for tag, label in (("no_figures", "no (`--no-figures`)"), ("figures", "yes")):
        for when in ("cold", "warm"):
            r = res[f"{tag}_{when}"]
            comp = "-" if r["compile_seconds"] is None else f"{r['compile_seconds']:.1f}"
            solver = "-" if r["solver_seconds"] is None else f"{r['solver_seconds']:.1f}"
            lines.append(f"| {when} | {label} | {r['wall_seconds']:.1f} | {r['cpu_seconds']:.1f} | {comp} | {solver} |")
    lines.append("")
    lines.append(
        f"compile cost in CPU seconds (cold minus warm): {res['no_figures_compile_cpu_seconds']:.1f} "
        f"(no figures), {res['figures_compile_cpu_seconds']:.1f} (figures)"
    )
    return "\n".join(lines)
