"""ThreadTuner (kernels/dispatch.py): picks the fastest thread count from timed iterations (a fake
clock and a simulated core count: no wall clock here), and switching threads mid-run changes no result."""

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
    """The tuner's timer: :func:`_drive` advances it by the cost of the running thread count."""

    def __init__(self, cost):
        self.cost, self.now = cost, 0.0

    def __call__(self):
        return self.now


def _tuner(monkeypatch, threads: int, cost, **kw) -> tuple[ThreadTuner, FakeClock]:
    """A tuner for a simulated machine of ``threads`` cores (numba's thread count is never set)."""
    monkeypatch.setattr(numba, "set_num_threads", lambda n: None)
    clock = FakeClock(cost)
    return ThreadTuner(threads, clock=clock, **kw), clock


def _drive(tuner: ThreadTuner, clock: FakeClock, iterations: int, timed=lambda i: True) -> list[int]:
    """Run ``iterations``; returns the thread count of each."""
    seq = []
    for i in range(iterations):
        n = tuner.begin()
        clock.now += clock.cost[n]
        tuner.end(timed=timed(i))
        seq.append(n)
    return seq


@pytest.mark.parametrize("cost, best", [({2: 1.0, 1: 1.7}, 2), ({2: 3.0, 1: 1.0}, 1)])
def test_tuner_keeps_the_faster(monkeypatch, cost, best):
    tuner, clock = _tuner(monkeypatch, 2, cost, window=4, recheck=50)
    _drive(tuner, clock, 1000)
    assert tuner.threads == best
    assert sum(tuner.counts.values()) == 1000
    other = 1 if best == 2 else 2
    assert tuner.counts[other] < 0.25 * 1000  # probes only


def test_tuner_follows_a_change_of_load(monkeypatch):
    tuner, clock = _tuner(monkeypatch, 2, {2: 1.0, 1: 1.8}, window=4, recheck=20)
    _drive(tuner, clock, 100)
    assert tuner.threads == 2
    clock.cost = {2: 4.0, 1: 1.8}  # another job took the second core
    _drive(tuner, clock, 100)
    assert tuner.threads == 1


def test_untimed_iterations_are_not_samples(monkeypatch):
    tuner, clock = _tuner(monkeypatch, 2, {2: 1.0, 1: 1.5}, window=4, recheck=1000)
    # every 2-thread iteration is a slow history step, marked untimed: only the fair ones count
    _drive(tuner, clock, 200, timed=lambda i: False)
    assert tuner.threads == 2 and tuner._plan  # still probing: no sample yet
    single = ThreadTuner(1, clock=clock)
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
    tuner, clock = _tuner(monkeypatch, 2, {2: 4.0, 1: 1.5}, window=4, recheck=400)  # a busy first probe
    _drive(tuner, clock, 16)  # one probe
    assert tuner.threads == 1
    clock.cost = {2: 1.0, 1: 1.5}  # the load is gone
    _drive(tuner, clock, 32 + 16)  # back to two threads long before ``recheck``
    assert tuner.threads == 2


def test_ladder_of_thread_counts():
    assert dispatch.thread_ladder(1) == (1,)
    assert dispatch.thread_ladder(2) == (2, 1)
    assert dispatch.thread_ladder(12) == (12, 8, 4, 2, 1)
    assert dispatch.thread_ladder(16) == (16, 8, 4, 2, 1)


def _parallel_cost(n: int) -> float:
    """A grid that stops scaling: 1/n of the work plus a cost per thread; fastest on 4 of 16 threads
    (1.05, 0.6, 0.45, 0.525, 0.8625 on 1, 2, 4, 8, 16)."""
    return 1.0 / n + 0.05 * n


@pytest.mark.parametrize("cores", [16, 12])
def test_many_cores_find_the_count_in_the_middle(monkeypatch, cores):
    tuner, clock = _tuner(
        monkeypatch, cores, {n: _parallel_cost(n) for n in dispatch.thread_ladder(cores)}, window=4, recheck=400
    )
    _drive(tuner, clock, 2000)
    assert tuner.threads == 4
    # the climb: a probe of the top and its neighbour, one of 8 and its two, then probes around 4 only
    assert tuner.counts[cores] == 2 * 2 * 4  # the top: two probes' windows (2 x 2 x window)
    assert 1 not in tuner.counts  # two stays slower than four: one thread is never tried
    assert tuner.counts[4] > 0.8 * 2000


def test_many_cores_on_an_idle_machine_stay_on_all_of_them(monkeypatch):
    tuner, clock = _tuner(monkeypatch, 16, {n: 1.0 / n for n in dispatch.thread_ladder(16)}, window=4, recheck=400)
    _drive(tuner, clock, 1000)
    assert tuner.threads == 16 and set(tuner.counts) == {16, 8}  # only the neighbour is probed


@pytest.mark.parametrize("cost", [{2: 1.0, 1: 1.7}, {2: 3.0, 1: 1.0}])
def test_two_cores_probe_as_a_choice_of_two(monkeypatch, cost):
    """On two cores a probe is a window on the present count, one on the other, twice, then
    ``recheck`` iterations (or 8 windows, doubling up to ``recheck``, after choosing one thread) on
    the choice: no more probing than before the ladder."""
    w, recheck = 4, 50
    tuner, clock = _tuner(monkeypatch, 2, cost, window=w, recheck=recheck)
    seq = _drive(tuner, clock, 1000)
    probe = ([2] * w + [1] * w) * 2
    if cost[1] > cost[2]:
        expected = (probe + [2] * recheck) * 20
    else:  # one thread kept, probed again after 32, then 50 (the doubling capped at recheck) iterations
        again = ([1] * w + [2] * w) * 2
        expected = probe + [1] * 32 + (again + [1] * recheck) * 20
    assert seq == expected[:1000]
