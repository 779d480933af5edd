"""The work units of the quasi-static refactor schedule (``solvers/stiffness.py``, ``FACTOR_ENTRY_COST``).

For the centre-cracked square plate of ``icepd bench --quasistatic`` at each size: the seconds of one
factorisation of the preconditioner and its multiply-adds (``elimination_work``), the seconds of one CG
iteration and the entries it reads; prints the ratio of seconds per multiply-add to seconds per entry,
the constant the schedule uses to compare the two (best of ``--repeats`` timings of each).

    python benchmarks/qs_work_units.py 100 200
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from icepd.case import load_case
from icepd.model import build_model
from icepd.solvers.quasistatic_problem import set_up
from icepd.solvers.stiffness import elimination_work
from icepd.studies.bench_cases import QS_CASES, center_crack_square


def best(fn, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return min(times)


def measure(n: int, repeats: int) -> dict:
    model = build_model(load_case(QS_CASES / "center_crack.toml", center_crack_square(n)))
    problem = set_up(
        model,
        load_steps=1,
        break_band=1e-3,
        max_solves=1,
        stop_force_fraction=0.0,
        breaking=True,
        snapshot_every=0,
        cascade="global",
    )
    solver = problem.solver
    alive = np.ones(problem.bonds.count, dtype=bool)
    alive[:: max(1, problem.bonds.count // 50)] = False  # a damaged matrix, as CG sees it
    t_factor = best(lambda: solver._factorise(alive), repeats)
    r = np.random.default_rng(0).normal(size=solver.n)

    def iteration():  # what one CG iteration does: a product with K and a preconditioner solve
        solver.apply(alive, r)
        solver._precondition(r)

    t_iter = best(lambda: [iteration() for _ in range(20)], repeats) / 20
    multiply_adds, entries = elimination_work(solver._factor), solver._iteration_work
    ratio = (t_factor / multiply_adds) / (t_iter / entries)
    return dict(
        n=n, dofs=solver.n, t_factor=t_factor, multiply_adds=multiply_adds, t_iter=t_iter, entries=entries, ratio=ratio
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("sizes", nargs="*", type=int, default=[100, 200])
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    for n in args.sizes:
        m = measure(n, args.repeats)
        print(
            f"{n} x {n}: {m['dofs']} dofs; factorisation {m['t_factor'] * 1e3:.1f} ms, "
            f"{m['multiply_adds']:.3g} multiply-adds; CG iteration {m['t_iter'] * 1e3:.2f} ms, "
            f"{m['entries']:.3g} entries; seconds per multiply-add / per entry = {m['ratio']:.3f}"
        )


if __name__ == "__main__":
    main()
