"""Start-up of the main job, two source trees against each other in alternation.

``python benchmarks/ab_start.py BEFORE_DIR [AFTER_DIR] [--rounds 3] [--warm 8]``

Each tree is a checkout of icepd (``git worktree add --detach ../before
COMMIT`` gives one of an older commit; AFTER_DIR defaults to this checkout).
The runs use this interpreter with ``PYTHONPATH=TREE/src``, so both trees
share the installed libraries and differ only in icepd's own code.

1. ``--rounds`` rounds of :func:`cold_start.measure` per tree (cold and warm,
   with and without figures, each from an empty numba cache), the trees'
   order alternating from round to round;
2. ``--warm`` alternating warm runs of ``icepd run cases/fracture.toml`` with
   its figures (each tree with its own numba cache, warmed first), with the
   solver's own seconds from ``summary.json``.

Prints best and median of each; the machine's speed moves by 10-30 % from
minute to minute, so only numbers of one run of this script compare.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
CASE = "cases/fracture.toml"
MEASURE = (
    "import sys, json; sys.path.insert(0, {bench!r}); import cold_start; "
    "print('RESULT', json.dumps(cold_start.measure(warm_repeats=2, rounds=1, say=lambda *a, **k: None)))"
)
KEYS = ("no_figures_cold", "no_figures_warm", "figures_cold", "figures_warm")


def tree_env(tree: Path, cache: Path | None = None) -> dict:
    env = dict(os.environ, PYTHONPATH=str(tree / "src"))
    env.pop("PYTHONDONTWRITEBYTECODE", None)
    if cache is not None:
        env["NUMBA_CACHE_DIR"] = str(cache)
    return env


def cold_round(tree: Path) -> dict:
    """One :func:`cold_start.measure` of ``tree`` (its own benchmarks/cold_start.py): wall seconds per kind."""
    code = MEASURE.format(bench=str(tree / "benchmarks"))
    proc = subprocess.run([sys.executable, "-c", code], cwd=tree, env=tree_env(tree), capture_output=True, text=True)
    lines = [line for line in proc.stdout.splitlines() if line.startswith("RESULT ")]
    if proc.returncode != 0 or not lines:
        raise RuntimeError(f"{tree}: cold-start measurement failed:\n{proc.stderr[-2000:]}")
    result = json.loads(lines[0][len("RESULT ") :])
    return {key: result[key]["wall_seconds_all"] for key in KEYS}


def warm_run(tree: Path, cache: Path, out: Path) -> tuple[float, float]:
    """(wall s, solver s) of one ``icepd run`` of the case with figures, numba cache ``cache``."""
    cmd = [sys.executable, "-m", "icepd.cli", "run", CASE, "--quiet", "--out", str(out)]
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, cwd=tree, env=tree_env(tree, cache), capture_output=True, text=True)
    wall = time.perf_counter() - t0
    if proc.returncode != 0:
        raise RuntimeError(f"{tree}: {' '.join(cmd)} failed:\n{proc.stderr[-2000:]}")
    solver = json.loads((out / "summary.json").read_text())["solver_seconds"]
    shutil.rmtree(out)
    return wall, solver


def describe(values: list[float]) -> str:
    v = sorted(values)
    return f"best {v[0]:.2f}  median {v[len(v) // 2]:.2f}  all {[round(x, 2) for x in v]}"


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("before", type=Path, help="checkout of the older code")
    p.add_argument("after", type=Path, nargs="?", default=HERE.parent, help="checkout of the newer code (this one)")
    p.add_argument("--rounds", type=int, default=3, help="cold-start rounds per tree")
    p.add_argument("--warm", type=int, default=8, help="alternating warm runs per tree")
    args = p.parse_args(argv)
    trees = {"before": args.before.resolve(), "after": args.after.resolve()}
    for name, tree in trees.items():
        if not (tree / "src" / "icepd").is_dir() or not (tree / CASE).is_file():
            p.error(f"{name} {tree}: not an icepd checkout (no src/icepd or {CASE})")
    order = list(trees)
    cold = {name: {key: [] for key in KEYS} for name in trees}
    for r in range(args.rounds):
        for name in order if r % 2 == 0 else order[::-1]:
            for key, walls in cold_round(trees[name]).items():
                cold[name][key] += walls
            print(f"round {r + 1}: {name} done", file=sys.stderr, flush=True)
    warm: dict[str, list[tuple[float, float]]] = {name: [] for name in trees}
    with tempfile.TemporaryDirectory(prefix="icepd-ab-") as tmp:
        tmp = Path(tmp)
        for name, tree in trees.items():  # a warm cache for each tree
            warm_run(tree, tmp / f"cache-{name}", tmp / f"{name}-first")
        for i in range(args.warm):
            for name in order if i % 2 == 0 else order[::-1]:
                warm[name].append(warm_run(trees[name], tmp / f"cache-{name}", tmp / f"{name}-{i}"))
    for name in trees:
        for key in KEYS:
            if cold[name][key]:  # none with --rounds 0
                print(f"{name:6s} {key:16s} wall {describe(cold[name][key])}")
        print(f"{name:6s} {'warm, alternating':16s} wall {describe([w for w, _ in warm[name]])}")
        print(f"{name:6s} {'warm, alternating':16s} solver {describe([s for _, s in warm[name]])}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
