"""Stage 0 of the pipeline, the bottom: the numba kernels, the only compiled code.  Plain arrays in and out.

OpenMP worker threads (numba's default threading layer here) spin after each
parallel region unless told otherwise; on a loaded machine spinning without
end steals the cores from the threads doing the work (a 30x30 grid ran 100x
slower).  So unless the user set it, ``OMP_WAIT_POLICY`` defaults to
``PASSIVE``.  Sleeping at once has its own price: waking a sleeping thread
costs 0.1-0.2 ms on a virtual machine, and a dynamic step has three
parallel regions (two in the pair kernel, one node pass) within a few
microseconds of each other, so the fracture case at 200 x 200 took 3.6-4.1 s
in the solver on two threads, slower than on one (3.3-3.5 s).  GNU OpenMP's
``GOMP_SPINCOUNT`` (unless the user set it) therefore lets a thread spin
30,000 rounds (about a millisecond) before it sleeps: the same case then
takes 2.4-2.6 s, with the same CPU time in all (user + sys 6.7 s against
7.5 s), and a thread still sleeps once the solver stops for a history step
or ends.  Spinning costs dearly when the cores are shared: two such runs
started at once on two cores took 12.2 and 14.2 s in all (each solver 10-12
s) against 5.6-5.9 s without spinning; the solvers therefore time their
steps and drop to one thread when that is faster
(:class:`~icepd.kernels.dispatch.ThreadTuner`): the two runs at once then
took 5.8 s, each on one thread after its probes.  Both variables must be
set before numba starts its threads, i.e. before the first parallel kernel
runs in this process.
"""

import os

os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")
os.environ.setdefault("GOMP_SPINCOUNT", "30000")

from icepd.kernels.bond_force import bond_forces, gather_forces, pair_forces  # noqa: E402
from icepd.kernels.dispatch import PARALLEL_MIN_BONDS, numba_threads, threads_for  # noqa: E402

__all__ = ["bond_forces", "gather_forces", "pair_forces", "numba_threads", "threads_for", "PARALLEL_MIN_BONDS"]
