"""Numba kernels: the only compiled code.  Plain arrays in and out.

OpenMP worker threads (numba's default threading layer here) spin after each
parallel region unless told otherwise; on a loaded machine that steals the
cores from the threads doing the work (a 30x30 grid ran 100x slower).  So
unless the user set it, ``OMP_WAIT_POLICY`` defaults to ``PASSIVE``; it must
be set before numba starts its threads, i.e. before the first parallel
kernel runs in this process.
"""

import os

os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")

from .bond_force import bond_forces, gather_forces, pair_forces  # noqa: E402
from .dispatch import PARALLEL_MIN_BONDS, numba_threads, threads_for  # noqa: E402

__all__ = ["bond_forces", "gather_forces", "pair_forces", "numba_threads", "threads_for", "PARALLEL_MIN_BONDS"]
