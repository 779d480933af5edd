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


class ThreadTuner:
    """Chooses, while a solver runs, the faster of ``threads`` and one thread.

    Two threads are not always faster than one: on a machine shared with
    other jobs (two runs at once on two cores, say) the second thread waits
    for a core, and OpenMP's spinning (``GOMP_SPINCOUNT``, kernels/__init__)
    makes that worse.  The kernels give the same result bit for bit on any
    number of threads, so the choice may change at any iteration: the loop
    calls :meth:`begin` before an iteration (it sets numba's thread count and
    returns it) and :meth:`end` after it, ``timed=False`` for iterations that
    do other work (history steps).  The tuner times ``window`` iterations on
    each candidate, alternating, twice; keeps the one with the shorter median
    (one thread only when its median is shorter by more than ``margin``: two
    threads are right on an idle machine, and a probe is a short sample); and
    probes again every ``recheck`` iterations, since the machine's load
    changes; after choosing one thread it looks again sooner (8 windows,
    doubling up to ``recheck``), as that load may pass: at the start of
    ``icepd run`` the background process may still be importing, and a probe
    then saw two threads at 3.5-4.4 ms per step instead of 0.65-1.0 ms.
    ``counts`` holds the iterations run on each thread count.
    """

    def __init__(self, threads: int, window: int = 12, recheck: int = 400, margin: float = 0.1):
        self.candidates = (int(threads), 1) if threads > 1 else (1,)
        self.window, self.recheck, self.margin = int(window), int(recheck), float(margin)
        self.threads = self.candidates[0]
        self.counts: dict[int, int] = {}
        self._plan: list[int] = []      # thread count of each coming timed iteration
        self._samples: dict[int, list[float]] = {}
        self._until_probe = 0
        self._backoff = 8 * self.window  # iterations to the next probe after choosing fewer threads
        self._t0 = 0.0
        self._running = self.threads

    def _schedule_probe(self) -> None:
        other = [c for c in self.candidates if c != self.threads]
        order = [self.threads, *other] * 2
        self._plan = [c for c in order for _ in range(self.window)]
        self._samples = {c: [] for c in self.candidates}

    def begin(self) -> int:
        """Set the thread count of the coming iteration; returns it."""
        if len(self.candidates) > 1 and not self._plan and self._until_probe <= 0:
            self._schedule_probe()
        n = self._plan[0] if self._plan else self.threads
        if n != self._running:
            numba.set_num_threads(n)
            self._running = n
        self._t0 = time.perf_counter()
        return n

    def end(self, timed: bool = True) -> None:
        """After the iteration begun last; ``timed``: its wall time is a fair sample."""
        elapsed = time.perf_counter() - self._t0
        n = self._running
        self.counts[n] = self.counts.get(n, 0) + 1
        if not timed:
            return
        if self._plan:
            self._samples[self._plan.pop(0)].append(elapsed)
            if not self._plan:  # probe done: keep the faster (fewer threads only if clearly so)
                median = {c: float(np.median(v)) for c, v in self._samples.items()}
                best = min(self.candidates, key=median.get)
                first = self.candidates[0]
                self.threads = best if median[best] < (1.0 - self.margin) * median[first] else first
                if self.threads == first:
                    self._backoff = 8 * self.window
                    self._until_probe = self.recheck
                else:  # maybe a passing load (another process starting): look again soon, then less often
                    self._until_probe = self._backoff
                    self._backoff = min(2 * self._backoff, self.recheck)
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
    return (*bond_force.PAIR_SWEEPS.values(), bond_force.gather_forces, integrate.kick_drift,
            integrate.masked_square_sum, integrate.sparse_dot, integrate._row_totals, integrate.adr_measure,
            integrate.adr_update, bond_state.damage_field, bond_state._first_seen,
            bond_state.broken_census, *adr_fused.ADR_SWEEPS.values())
