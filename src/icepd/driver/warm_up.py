"""A cold start compiles a dynamic run's kernels in two processes at once.

On a fresh install numba compiles a dynamic run's kernels one after the
other as the run first calls them: the pair force kernel (about 3 CPU
seconds for the nonlinear, breaking law), then the node pass, the damage
field, the broken-bond census and two small sums (about 2.7 s together).
``icepd run`` splits the two groups between two cores:

- the background process (:mod:`icepd.driver.background`, job ``"warm_up"``, given by
  :func:`start_warm_up` as soon as the run has imported numba and seen the cache) runs
  :func:`warm_up`: the same case for two steps with :class:`ZeroForceField`,
  a force field that computes no bond forces, so every kernel of the run but
  the force kernel is compiled with the run's own argument types and saved in
  numba's on-disk cache;
- meanwhile the run itself builds its model and compiles its force kernel
  (:func:`compile_force_kernel`), then waits for the background job and
  loads the rest from the cache.

Nothing depends on it: a kernel the background process did not compile (a
failed job, a cache that cannot be written, other argument types) is
compiled by the run as before, and the results are the same either way.
It is used only when some kernel of the run is not in the cache yet
(:func:`needs_warm_up`) and the model is small enough to build twice.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from icepd.case import Case
from icepd.model import Model
from icepd.solvers.forces import ForceField


class ZeroForceField(ForceField):
    """A :class:`ForceField` whose evaluations give zero force and energy and break nothing
    (same arrays and types as the real field, no bond kernel called)."""

    def _kernel(self, u: np.ndarray, energy: bool) -> None:
        self.force.fill(0.0)
        self._row_energy.fill(0.0)
        self._row_broken_energy.fill(0.0)
        self._row_broken.fill(0)


def run_kernels(case: Case) -> tuple:
    """The cached numba kernels a dynamic run of ``case`` calls (its force kernel first)."""
    from icepd.kernels import bond_force, bond_state, integrate

    linear = case.solver.kinematics == "linear"
    return (
        bond_force.PAIR_SWEEPS[linear],
        integrate.kick_drift,
        integrate.masked_square_sum,
        integrate.sparse_dot,
        bond_state.damage_field,
        bond_state.broken_census,
        bond_state._first_seen,
    )


def needs_warm_up(case: Case) -> bool:
    """True for a dynamic case (no indenters) some of whose kernels are not in numba's cache yet,
    with a model of at most :data:`icepd.model.memory.BUILD_TWICE_MAX_BYTES`."""
    from icepd.kernels.cache import has_current_entry
    from icepd.model.memory import BUILD_TWICE_MAX_BYTES, case_memory_bytes

    if case.solver.kind != "dynamic" or case.indenter:
        return False
    if case_memory_bytes(case) > BUILD_TWICE_MAX_BYTES:
        return False
    return not all(has_current_entry(k) for k in run_kernels(case))


def compile_force_kernel(case: Case, model: Model) -> None:
    """Compile (or load) the force kernel a dynamic run of ``case`` on ``model`` calls, by
    one evaluation at zero displacement on a field of its own (no bond breaks at zero stretch;
    the model is not changed)."""
    s = case.solver
    field = ForceField(model, linear=s.kinematics == "linear", breaking=case.breaking, precision=s.precision)
    field.evaluate(np.zeros((2,) + model.lattice.shape), energy=True)


def start_warm_up(case: Case, background) -> bool:
    """Give ``background`` (an :class:`icepd.driver.process.BackgroundProcess`, or None) the
    ``"warm_up"`` job when :func:`needs_warm_up`; True when it was given."""
    return background is not None and needs_warm_up(case) and background.submit("warm_up", case)


def finish_warm_up(case: Case, model: Model, background) -> float:
    """The run's side, before its solver: with the ``"warm_up"`` job given (a cold cache),
    compile the force kernel here, then wait for the job.  Returns the seconds spent
    waiting for it.

    (Waiting on a warm cache too, until the background process has done its imports,
    kept them out of the solver's first steps but cost 0.2-0.3 s: the solver's thread
    probe instead looks again soon when it chose one thread, ThreadTuner.)
    """
    if background is None or background.pending != "warm_up":
        return 0.0
    import time

    compile_force_kernel(case, model)
    t0 = time.perf_counter()
    background.settle()  # the other kernels are in the cache now (or compile in the run as before)
    return time.perf_counter() - t0


def warm_up(case: Case) -> str:
    """Compile into numba's cache every kernel of a dynamic run of ``case`` but its force kernel:
    two steps (a history step each) with :class:`ZeroForceField`.  Returns what was done."""
    from icepd.driver.solve import dynamic_solver_options
    from icepd.model import build_model
    from icepd.solvers.explicit import solve_dynamic

    s = case.solver
    case = dataclasses.replace(
        case,
        solver=dataclasses.replace(
            s,
            steps=2,
            history_every=1,
            snapshot_every=1 if s.snapshot_every else 0,
            checkpoint_every=0,
            checkpoint_seconds=0.0,
        ),
    )
    model = build_model(case)
    options = dynamic_solver_options(case, model)
    solve_dynamic(model, **options, quiet=True, force_field=ZeroForceField)
    from icepd.model.bonds import damage

    damage(model.lattice, model.bonds)
    return f"compiled the node and observer kernels of {case.name}"
