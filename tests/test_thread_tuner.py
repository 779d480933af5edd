"""ThreadTuner (kernels/dispatch.py): picks the faster thread count from timed iterations, and
switching threads mid-run changes no result."""

from __future__ import annotations

from pathlib import Path

import numba
import numpy as np
import pytest

import icepd
from icepd.kernels import dispatch
from icepd.kernels.dispatch import ThreadTuner
from icepd.model import build_model
from icepd.solvers import solve_dynamic, solve_static

ROOT = Path(__file__).resolve().parents[1]


class FakeClock:
    """perf_counter that advances by the cost of the running thread count at each end()."""

    def __init__(self, cost: dict):
        self.cost, self.now, self.threads = cost, 0.0, None

    def __call__(self):
        return self.now


def _drive(tuner: ThreadTuner, clock: FakeClock, iterations: int, timed=lambda i: True):
    for i in range(iterations):
        n = tuner.begin()
        clock.now += clock.cost[n]
        tuner.end(timed=timed(i))


@pytest.mark.parametrize("cost, best", [({2: 1.0, 1: 1.7}, 2), ({2: 3.0, 1: 1.0}, 1)])
def test_tuner_keeps_the_faster(monkeypatch, cost, best):
    clock = FakeClock(cost)
    monkeypatch.setattr(dispatch.time, "perf_counter", clock)
    monkeypatch.setattr(numba, "set_num_threads", lambda n: None)
    tuner = ThreadTuner(2, window=4, recheck=50)
    _drive(tuner, clock, 1000)
    assert tuner.threads == best
    assert sum(tuner.counts.values()) == 1000
    other = 1 if best == 2 else 2
    assert tuner.counts[other] < 0.25 * 1000  # probes only


def test_tuner_follows_a_change_of_load(monkeypatch):
    clock = FakeClock({2: 1.0, 1: 1.8})
    monkeypatch.setattr(dispatch.time, "perf_counter", clock)
    monkeypatch.setattr(numba, "set_num_threads", lambda n: None)
    tuner = ThreadTuner(2, window=4, recheck=20)
    _drive(tuner, clock, 100)
    assert tuner.threads == 2
    clock.cost = {2: 4.0, 1: 1.8}  # another job took the second core
    _drive(tuner, clock, 100)
    assert tuner.threads == 1


def test_untimed_iterations_are_not_samples(monkeypatch):
    clock = FakeClock({2: 1.0, 1: 1.5})
    monkeypatch.setattr(dispatch.time, "perf_counter", clock)
    monkeypatch.setattr(numba, "set_num_threads", lambda n: None)
    tuner = ThreadTuner(2, window=4, recheck=1000)
    # every 2-thread iteration is a slow history step, marked untimed: only the fair ones count
    _drive(tuner, clock, 200, timed=lambda i: False)
    assert tuner.threads == 2 and tuner._plan  # still probing: no sample yet
    single = ThreadTuner(1)
    _drive(single, clock, 10)
    assert single.counts == {1: 10}


class Switching(ThreadTuner):
    """Changes the thread count every iteration (window 1, a probe after each choice)."""

    def __init__(self, threads, window=1, recheck=1):
        super().__init__(threads, window=1, recheck=1)


def _with_each_tuner(monkeypatch, module, solve):
    """``solve()`` with the solver module's ThreadTuner as it is, then with one that switches at every
    iteration; returns both results (and the bond codes after each)."""
    out = []
    for tuner in (ThreadTuner, Switching):
        monkeypatch.setattr(module, "ThreadTuner", tuner)
        out.append(solve())
    return out


@pytest.mark.skipif(numba.config.NUMBA_NUM_THREADS < 2, reason="needs two numba threads")
def test_switching_threads_mid_run_gives_the_same_result(monkeypatch):
    import icepd.solvers.explicit as explicit

    case = icepd.load_case(ROOT / "cases" / "fracture.toml", ["grid.nx=80", "grid.ny=80"])

    def solve():
        model = build_model(case)
        res = solve_dynamic(model, dt=case.solver.dt, steps=1500, history_every=100, quiet=True)
        return res, model.bonds.code.copy()

    (a, code_a), (b, code_b) = _with_each_tuner(monkeypatch, explicit, solve)
    assert set(b.thread_steps) == {1, 2}
    assert np.array_equal(a.u, b.u) and np.array_equal(a.v, b.v) and np.array_equal(code_a, code_b)
    assert np.count_nonzero(code_a != build_model(case).bonds.code) > 0  # bonds broke: a real check


@pytest.mark.skipif(numba.config.NUMBA_NUM_THREADS < 2, reason="needs two numba threads")
def test_static_switching_threads_same_result(monkeypatch):
    import icepd.solvers.adr as adr

    case = icepd.load_case(ROOT / "cases" / "uniaxial.toml", ["grid.nx=100", "grid.ny=100"])
    a, b = _with_each_tuner(
        monkeypatch, adr, lambda: solve_static(build_model(case), max_iterations=300, tolerance=1e-12, quiet=True)
    )
    assert set(b.thread_steps) == {1, 2}
    assert np.array_equal(a.u, b.u)


@pytest.mark.skipif(numba.config.NUMBA_NUM_THREADS < 2, reason="needs two numba threads")
def test_solver_leaves_the_thread_count_as_it_found_it(monkeypatch):
    import icepd.solvers.explicit as explicit

    monkeypatch.setattr(explicit, "ThreadTuner", Switching)
    case = icepd.load_case(ROOT / "cases" / "fracture.toml", ["grid.nx=80", "grid.ny=80"])
    before = numba.get_num_threads()
    for steps in (49, 50):  # ends on either thread count
        solve_dynamic(build_model(case), dt=case.solver.dt, steps=steps, history_every=100, quiet=True)
        assert numba.get_num_threads() == before


def test_a_passing_load_is_looked_at_again_soon(monkeypatch):
    clock = FakeClock({2: 4.0, 1: 1.5})  # the first probe sees a busy machine
    monkeypatch.setattr(dispatch.time, "perf_counter", clock)
    monkeypatch.setattr(numba, "set_num_threads", lambda n: None)
    tuner = ThreadTuner(2, window=4, recheck=400)
    _drive(tuner, clock, 16)  # one probe
    assert tuner.threads == 1
    clock.cost = {2: 1.0, 1: 1.5}  # the load is gone
    _drive(tuner, clock, 32 + 16)  # back to two threads long before ``recheck``
    assert tuner.threads == 2
