"""How many threads a problem gets.

Waking the thread pool costs tens of microseconds per parallel region (and
can cost milliseconds on a loaded machine), more than the work of a small
grid.  Small problems therefore run the same (parallel-compiled) kernels on
one thread.  The kernels give the same result bit for bit on any number of
threads, so this changes only the speed.
"""

from __future__ import annotations

from contextlib import contextmanager

import numba

from . import adr_fused, bond_force, bond_state, integrate

#: directed bonds below which a problem runs on one thread
PARALLEL_MIN_BONDS = 120_000


def threads_for(directed_bonds: int) -> int:
    """Threads for a problem of ``directed_bonds``: 1 below :data:`PARALLEL_MIN_BONDS`, else numba's setting."""
    return 1 if directed_bonds < PARALLEL_MIN_BONDS else numba.get_num_threads()


@contextmanager
def numba_threads(n: int):
    """Run the enclosed numba kernels on ``n`` threads (this Python thread only), then restore."""
    old = numba.get_num_threads()
    n = max(1, min(int(n), numba.config.NUMBA_NUM_THREADS))
    if n == old:
        yield
        return
    numba.set_num_threads(n)
    try:
        yield
    finally:
        numba.set_num_threads(old)


def all_kernels() -> tuple:
    """Every cached dispatcher (for the cache check)."""
    return (*bond_force.PAIR_SWEEPS.values(), bond_force.gather_forces, integrate.kick_drift,
            integrate.masked_square_sum, integrate.sparse_dot, integrate._row_totals, integrate.adr_measure,
            integrate.adr_update, bond_state.damage_field, bond_state._first_seen,
            bond_state.broken_census, *adr_fused.ADR_SWEEPS.values())
