"""How many threads a problem gets.

Waking the thread pool costs tens of microseconds per parallel region (and
can cost milliseconds on a loaded machine), more than the work of a small
grid.  Small problems therefore run the same (parallel-compiled) kernels on
one thread.  The kernels give the same result bit for bit on any number of
threads, so this changes only the speed.
"""

from __future__ import annotations

import time
from contextlib import contextmanager

import numba
import numpy as np

from icepd.kernels import adr_fused, bond_force, bond_state, integrate

#: directed bonds below which a problem runs on one thread
PARALLEL_MIN_BONDS = 120_000


def threads_for(directed_bonds: int) -> int:
    """Threads for a problem of ``directed_bonds``: 1 below :data:`PARALLEL_MIN_BONDS`, else numba's setting."""
    return 1 if directed_bonds < PARALLEL_MIN_BONDS else numba.get_num_threads()


def thread_ladder(threads: int) -> tuple[int, ...]:
    """The thread counts worth trying with at most ``threads``, most first: ``threads`` and the
    powers of two below it (16 -> (16, 8, 4, 2, 1), 12 -> (12, 8, 4, 2, 1), 2 -> (2, 1))."""
    threads = max(1, int(threads))
    return (threads, *(1 << k for k in range(threads.bit_length() - 1, -1, -1) if 1 << k < threads))


class ThreadTuner:
    """Chooses, while a solver runs, the fastest thread count on :func:`thread_ladder` of ``threads``.

    More threads are not always faster: on a machine shared with other jobs
    (two runs at once on two cores, say) a thread waits for a core, and
    OpenMP's spinning (``GOMP_SPINCOUNT``, kernels/__init__) makes that
    worse; on a many-core machine a small grid stops scaling before the last
    core.  The kernels give the same result bit for bit on any number of
    threads, so the choice may change at any iteration: the loop calls
    :meth:`begin` before an iteration (it sets numba's thread count and
    returns it) and :meth:`end` after it, ``timed=False`` for iterations that
    do other work (history steps).

    The search climbs the ladder from the top: a probe times ``window``
    iterations on the present count and on each of its neighbours on the
    ladder, alternating, twice, and moves to the count with the shortest
    median (fewer threads only when faster by more than ``margin`` than every
    count with more threads: more threads are right on an idle machine, and a
    probe is a short sample).  After a move towards a count whose further
    neighbour was not in the probe, the next probe follows at once (the climb
    goes on); otherwise it follows ``recheck`` iterations later at the top of
    the ladder, sooner below it (8 windows, doubling up to ``recheck``), as a
    load may pass: at the start of ``icepd run`` the background process may
    still be importing, and a probe then saw two threads at 3.5-4.4 ms per
    step instead of 0.65-1.0 ms.  With two threads the ladder is (2, 1) and a
    probe is 2, 1, 2, 1 windows, every ``recheck`` iterations: a 2-core
    machine pays no more than for a choice between two counts.  A machine with
    16 cores walks 16 -> 8 -> 4 in two probes when 4 is fastest.

    ``counts`` holds the iterations run on each thread count; ``clock`` is the
    timer (seconds; injected by tests).
    """

    def __init__(
        self, threads: int, window: int = 12, recheck: int = 400, margin: float = 0.1, clock=time.perf_counter
    ):
        self.candidates = thread_ladder(threads)
        self.window, self.recheck, self.margin = int(window), int(recheck), float(margin)
        self.clock = clock
        self.threads = self.candidates[0]
        self.counts: dict[int, int] = {}
        self._plan: list[int] = []  # thread count of each coming timed iteration
        self._samples: dict[int, list[float]] = {}
        self._until_probe = 0
        self._backoff = 8 * self.window  # iterations to the next probe below the top of the ladder
        self._t0 = 0.0
        self._running = self.threads

    def _neighbours(self, n: int) -> list[int]:
        i = self.candidates.index(n)
        return [self.candidates[j] for j in (i - 1, i + 1) if 0 <= j < len(self.candidates)]

    def _schedule_probe(self) -> None:
        order = [self.threads, *self._neighbours(self.threads)] * 2
        self._plan = [c for c in order for _ in range(self.window)]
        self._samples = {c: [] for c in order}

    def _choose(self, median: dict[int, float]) -> int:
        """The probed count with the shortest median, unless a count with more threads is
        within ``margin`` of it (then the one with the most threads of those)."""
        fastest = min(median.values())
        return max(c for c, m in median.items() if (1.0 - self.margin) * m <= fastest)

    def _probe_done(self) -> None:
        median = {c: float(np.median(v)) for c, v in self._samples.items()}
        before, self.threads = self.threads, self._choose(median)
        if self.threads != before and any(c not in median for c in self._neighbours(self.threads)):
            self._until_probe = 0  # a move with an untried count beyond: climb on
        elif self.threads == self.candidates[0]:
            self._backoff = 8 * self.window
            self._until_probe = self.recheck
        else:  # maybe a passing load (another process starting): look again soon, then less often
            self._until_probe = self._backoff
            self._backoff = min(2 * self._backoff, self.recheck)

    def begin(self) -> int:
        """Set the thread count of the coming iteration; returns it."""
        if len(self.candidates) > 1 and not self._plan and self._until_probe <= 0:
            self._schedule_probe()
        n = self._plan[0] if self._plan else self.threads
        if n != self._running:
            numba.set_num_threads(n)
            self._running = n
        self._t0 = self.clock()
        return n

    def end(self, timed: bool = True) -> None:
        """After the iteration begun last; ``timed``: its wall time is a fair sample."""
        elapsed = self.clock() - self._t0
        n = self._running
        self.counts[n] = self.counts.get(n, 0) + 1
        if not timed:
            return
        if self._plan:
            self._samples[self._plan.pop(0)].append(elapsed)
            if not self._plan:
                self._probe_done()
        else:
            self._until_probe -= 1


@contextmanager
def numba_threads(n: int):
    """Run the enclosed numba kernels on ``n`` threads (this Python thread only), then restore."""
    old = numba.get_num_threads()
    n = max(1, min(int(n), numba.config.NUMBA_NUM_THREADS))
    if n != old:
        numba.set_num_threads(n)
    try:
        yield
    finally:  # always: the enclosed code may have changed it (ThreadTuner)
        if numba.get_num_threads() != old:
            numba.set_num_threads(old)


def all_kernels() -> tuple:
    """Every cached dispatcher (for the cache check)."""
    return (
        *bond_force.PAIR_SWEEPS.values(),
        bond_force.gather_forces,
        integrate.kick_drift,
        integrate.masked_square_sum,
        integrate.sparse_dot,
        integrate._row_totals,
        integrate.adr_measure,
        integrate.adr_update,
        bond_state.damage_field,
        bond_state._first_seen,
        bond_state.broken_census,
        *adr_fused.ADR_SWEEPS.values(),
    )
