"""Quasi-static fracture under displacement control: the event-driven sequentially linear method.

With linear bonds (``kinematics = "linear"``) the body between two bond
failures is a linear spring network: the equilibrium at load factor
``lambda`` is ``lambda u1``, with ``u1`` the solution for the final
prescribed displacements (and forces, which scale with them: proportional
loading).  Every bond's stretch is ``lambda s1``, so the load factor at which
the next bond fails is known exactly, ``lambda_c = 1 / max(s1 / s0)``.
The load steps ``lambda_m = m / M`` (``solver.load_steps = M``) only decide
where the history is sampled; within a step the solver

1. solves ``K u1 = f(1)`` for the intact bonds (:mod:`.stiffness`);
2. if no bond reaches its critical stretch before ``lambda_m``: the step
   ends at ``lambda_m`` (no bond breaks);
3. otherwise, if ``lambda_c`` is above the current load factor, the load
   rises to ``lambda_c`` (a *stable* event: the last equilibrium before the
   failure, recorded on the force-displacement path), and the critical bond
   breaks together with every bond within the relative band
   ``solver.break_band`` of it (ties in symmetric specimens break together);
4. if some bond is over its critical stretch already at the current load
   factor (``lambda_c <= lambda``, a *snap-back*: the equilibrium path would
   need a smaller displacement), every bond over ``(1 - band) s0`` breaks at
   the fixed displacement: a cascade round; the step is flagged
   ``unstable`` (the force drops without any increase of displacement, where
   a dynamic run would release kinetic energy);
5. re-solve and repeat from 2 until no bond breaks before ``lambda_m``.

So each step ends in an equilibrium without an overstretched bond,
whatever the load step: the result does not depend on how fast the load was
applied (and the peak force, found exactly at the stable events, hardly on
the step size).  Bonds break only in tension (``s > s0``, as the force
kernel).  The solver stops when the force on the control condition has
fallen below ``solver.stop_force_fraction`` of its peak after the peak
(complete failure), after the last step, or when a step needs more than
``solver.max_solves`` solves (a hard cap; the run is then reported as
stopped, with the reason).

The *control condition* is the first ``displacement`` condition with a
non-zero value: its prescribed displacement and the reaction on its nodes
in that component are the force-displacement curve.

Code: :func:`solve_quasistatic` builds the fixed linear system once
(:func:`~.quasistatic_problem.set_up`) and runs :func:`load_step` for every
load step, one function for each of the steps above; the history, the path,
the snapshots, the progress bar and the summary are kept apart, in
:mod:`.quasistatic_state`.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np

from icepd.model import Model
from icepd.model.bonds import damage
from icepd.solvers.checkpoint import named_participants
from icepd.solvers.progress import progress_bar
from icepd.solvers.quasistatic_problem import (
    AXIS,
    LOCAL_RADIUS,
    Condition,
    Problem,
    conditions,
    control_condition,
    prescribed_components,
    set_up,
)
from icepd.solvers.quasistatic_state import (
    SolveState,
    UnitSolution,
    begin_step,
    checkpoint_contents,
    closing_snapshots,
    end_step,
    grid_field,
    history_arrays,
    inverse_critical_stretch,
    new_state,
    record_path_point,
    restored_state,
    solves_in_step,
    state_arrays,
    stiffness_shares,
    summary,
)
from icepd.solvers.stiffness import bond_stiffness

__all__ = [
    "AXIS",
    "LOCAL_RADIUS",
    "Condition",
    "QuasiStaticResult",
    "conditions",
    "control_condition",
    "prescribed_components",
    "solve_quasistatic",
]


@dataclass
class QuasiStaticResult:
    """A quasi-static run.

    Attributes:
        u: (2, NY, NX) displacements at the end (m)
        history: per load step arrays (see :func:`solve_quasistatic`) and the
            ``path_*`` arrays of the force-displacement path
        summary: scalars for ``summary.json``
        snapshots: dicts with ``step`` (path point index), ``time`` (the control
            displacement, m), ``u`` (2, NY, NX) and ``damage`` (NY, NX): the peak,
            the end and every ``snapshot_every`` steps
        wall_seconds: solver time (s)
        bond_updates_per_second: directed bonds times (solves + CG iterations) per second
    """

    u: np.ndarray
    history: dict
    summary: dict
    snapshots: list = field(default_factory=list)
    wall_seconds: float = 0.0
    bond_updates_per_second: float = 0.0


def solve_quasistatic(
    model: Model,
    *,
    load_steps: int = 50,
    break_band: float = 1e-3,
    max_solves: int = 20000,
    stop_force_fraction: float = 0.01,
    breaking: bool = True,
    snapshot_every: int = 0,
    cascade: str = "global",
    teeth: int = 16,
    quiet: bool = True,
    checkpoint=None,
) -> QuasiStaticResult:
    """Displacement-controlled quasi-static loading to the final prescribed values (see the module docstring).

    Modifies ``model.bonds.code`` (broken bonds get code 0).  History, one
    entry per completed load step: ``step``, ``load_factor``,
    ``displacement`` (m) and ``force`` (N) of the control condition,
    ``reaction_<name>_<x|y>`` (N, the force the surroundings apply to the
    condition's nodes, ``sum K u = -sum f_int V``), ``broken_grain_boundary``,
    ``broken_interior`` (pairs broken so far), ``broken_in_step``,
    ``elastic_energy``, ``dissipated_energy`` (energy stored in the bonds when
    they broke) and ``external_work`` (J), ``step_peak_force`` (N, the
    largest |force| in the step), solver counters ``solves``,
    ``cg_iterations``, ``factorisations``, ``rounds`` (break rounds),
    ``snapback_rounds`` and the flag ``unstable``.  The path
    (``path_displacement``, ``path_force``, ``path_step``) adds to the step
    ends the last equilibrium before every stable failure event and the
    state after every round of failures.

    ``cascade`` says how the rounds of a snap-back re-equilibrate:
    ``"global"`` solves the whole body after every round (each round ends
    in an exact equilibrium); ``"local"`` relaxes only a window around the
    bonds just broken (:class:`~.stiffness.LocalRelaxation`) until the local
    estimate has no overstretched bond, then solves globally and goes on if
    a bond is still over.  Both end every step in an exact equilibrium
    without overstretched bonds; they can break the bonds of an unstable
    event in a different order, so the state after the event may differ.

    Softening bonds (``material.bond_law``) follow their saw-tooth of ``teeth`` teeth
    (:func:`icepd.core.softening.saw_tooth`): a bond reaching its present tooth's critical stretch drops
    to the next tooth's stiffness instead of breaking (the same events, stable or snap-back), and breaks
    after its last tooth; ``alive`` stays "not yet broken" and the solver sees the stiffness shares.

    ``checkpoint`` (an :class:`icepd.solvers.checkpoint.Checkpointer`, or None) writes the state after
    a load step when one is due (every ``checkpoint.every`` steps, by wall time, or when SIGTERM /
    SIGINT asked to stop, which then raises :class:`icepd.solvers.checkpoint.Interrupted`); with a
    loaded ``checkpoint.state`` the solve continues after its step (:func:`resume_state`).  The
    refactor schedule counts work, not time (:mod:`.stiffness`), so the resumed run gives the
    uninterrupted one's result bit for bit.
    """
    t0 = time.perf_counter()
    problem = set_up(
        model,
        load_steps=load_steps,
        break_band=break_band,
        max_solves=max_solves,
        stop_force_fraction=stop_force_fraction,
        breaking=breaking,
        snapshot_every=snapshot_every,
        cascade=cascade,
        teeth=teeth,
    )
    if checkpoint is not None and checkpoint.state is not None:
        state = resume_state(problem, checkpoint)
    else:
        alive = np.ones(problem.bonds.count, dtype=bool)
        state = new_state(problem, alive, unit_solution(problem, alive))  # 1. solve for the intact bonds
    bar = progress_bar(load_steps, "quasi-static", quiet)
    bar.update(state.step)
    try:
        for step in range(state.step + 1, load_steps + 1):
            load_step(problem, state, step)  # steps 2-5 of the module docstring
            end_step(problem, state, bar)  # the history entry, a snapshot, the progress bar
            if state.stop_reason is not None:
                break
            if has_failed_completely(problem, state):
                state.complete_failure, state.failure_step = True, step
                break
            if checkpoint is not None and step < load_steps and checkpoint.due(step):
                write_checkpoint(problem, state, checkpoint)
    finally:
        bar.close()
    return finish(problem, state, wall=time.perf_counter() - t0)


def write_checkpoint(problem: Problem, state: SolveState, checkpoint) -> None:
    """Save the state after the completed load step ``state.step``: the bond codes of the model, the
    solve's state (:func:`~.quasistatic_state.checkpoint_contents`) and the stiffness solver's schedule
    and factor bonds (a participant); raises ``Interrupted`` when a stop was asked for."""
    contents = checkpoint_contents(state)
    contents["arrays"]["code"] = problem.model.bonds.code
    checkpoint.write(state.step, problem.load_steps, parts=named_participants([problem.solver]), **contents)


def resume_state(problem: Problem, checkpoint) -> SolveState:
    """The state saved by :func:`write_checkpoint`: the model's bond codes and the stiffness solver
    restored in place (its preconditioner factored again for the same bonds), the solve's state rebuilt."""
    arrays = state_arrays(problem)
    saved = checkpoint.restore({**arrays, "code": problem.model.bonds.code}, named_participants([problem.solver]))
    return restored_state(arrays, saved.scalars, saved.history, saved.snapshots)


def unit_solution(problem: Problem, alive: np.ndarray, start: np.ndarray | None = None) -> UnitSolution:
    """Steps 1 and 5: solve ``K u1 = f(1)`` for the bonds ``alive`` (nb,) bool, or their stiffness shares
    (float, :func:`~.quasistatic_state.stiffness_shares`), the prescribed components at
    their final values; ``start`` (n_free,) m, the previous ``u_free``, starts the iterative solve."""
    bonds = problem.bonds
    k_alive = bond_stiffness(bonds.stiffness, alive)
    rhs = problem.body_force - bonds.B.T @ (k_alive * (bonds.B @ problem.prescribed))
    u_free = problem.solver.solve(alive, rhs[problem.solver.dofs], start)
    u = problem.prescribed.copy()
    u[problem.solver.dofs] = u_free
    elongation = bonds.B @ u
    reaction = bonds.B.T @ (k_alive * elongation)
    return UnitSolution(u, u_free, elongation, reaction, float(reaction[problem.control_dofs].sum()))


class Failure(NamedTuple):
    """The next bond failure on the current bonds.

    Attributes:
        load_factor: ``lambda_c = 1 / max(s1 / s0)``, where the most stretched bond fails
        stretch_ratio: (nb,) ``s1 / s0`` at load factor 1; 0 for broken and unbreakable bonds
    """

    load_factor: float
    stretch_ratio: np.ndarray


def next_failure(problem: Problem, state: SolveState, target: float) -> Failure | None:
    """Step 2: the next failure, or None when no intact bond reaches ``(1 - break_band) s0`` before the load
    factor ``target``."""
    unit = state.unit
    inverse = inverse_critical_stretch(problem, state)
    ratio = np.where(state.alive, unit.elongation * problem.inverse_length * inverse, 0.0)
    largest = float(ratio.max()) if ratio.size else 0.0
    if largest * target < 1.0 - problem.break_band:
        return None
    return Failure(1.0 / largest, ratio)


def fail_bonds(problem: Problem, state: SolveState, failing: np.ndarray, elongation: np.ndarray) -> None:
    """The bonds ``failing`` (indices into the bond list) reach their critical stretch at the elongations
    ``elongation`` (nb,) m: brittle bonds break (:func:`break_bonds`); softening bonds drop to their next
    tooth (Rots' sequentially linear analysis), and break after their last one.  The energy the drop
    releases, ``k (g_n - g_n+1) e^2 / 2``, counts as dissipated."""
    if state.tooth is None:
        break_bonds(problem, state, failing, elongation)
        return
    g = problem.saw_g
    tooth = state.tooth[failing]
    last = tooth == len(g) - 1
    after = np.where(last, 0.0, g[np.minimum(tooth + 1, len(g) - 1)])
    state.dissipated += 0.5 * float(
        np.sum(problem.bonds.stiffness[failing] * (g[tooth] - after) * elongation[failing] ** 2)
    )
    state.tooth[failing[~last]] += 1
    break_bonds(problem, state, failing[last], elongation, stored_energy=False)


def break_bonds(
    problem: Problem, state: SolveState, broken: np.ndarray, elongation: np.ndarray, stored_energy: bool = True
) -> None:
    """Break the bonds ``broken`` (indices into the bond list) at the elongations ``elongation`` (nb,) m:
    they leave ``alive``, both directions get code 0 in ``model.bonds.code``, the energy they stored
    counts as dissipated (unless ``stored_energy`` is False: :func:`fail_bonds` counted it), and they
    count as broken."""
    bonds = problem.bonds
    if stored_energy:
        state.dissipated += 0.5 * float(np.sum(bonds.stiffness[broken] * elongation[broken] ** 2))
    state.alive[broken] = False
    code = problem.model.bonds.code
    code[bonds.k[broken], bonds.iy[broken], bonds.ix[broken]] = 0
    code[bonds.kk[broken], bonds.jy[broken], bonds.jx[broken]] = 0
    on_grain_boundary = int(np.count_nonzero(problem.grain_boundary[broken]))
    state.broken_grain_boundary += on_grain_boundary
    state.broken_interior += int(len(broken) - on_grain_boundary)
    state.broken_in_step += len(broken)


def break_round(problem: Problem, state: SolveState, failure: Failure) -> None:
    """One round of failures at the current load factor: every intact bond at ``(1 - break_band) s0`` or
    more breaks (the critical bond and its ties)."""
    lam = state.load_factor
    over = np.flatnonzero(state.alive & (failure.stretch_ratio * lam >= 1.0 - problem.break_band))
    fail_bonds(problem, state, over, lam * state.unit.elongation)
    state.rounds += 1


def snap_back(problem: Problem, state: SolveState, failure: Failure) -> None:
    """Step 4: bonds are over their critical stretch at the current displacement: they break at the fixed
    displacement, one round for ``cascade = "global"`` (the re-solve follows), or rounds re-equilibrated
    locally for ``"local"`` (:func:`local_cascade`)."""
    state.snapback_rounds += 1
    if problem.local is None:
        break_round(problem, state, failure)
    else:
        local_cascade(problem, state)


def local_cascade(problem: Problem, state: SolveState) -> None:
    """Break every overstretched bond at the fixed load factor and relax a window around the bonds just
    broken (:class:`~.stiffness.LocalRelaxation`), until the local estimate has no overstretched bond
    (the global re-solve of step 5 then checks) or after ``max_solves`` rounds.

    Departs from step 4 of the module docstring, where a global solve follows every round.
    """
    lam = state.load_factor
    u = lam * state.unit.u  # (2 N,) m, relaxed in place
    elongation = lam * state.unit.elongation  # (nb,) m
    critical = 1.0 - problem.break_band
    for _ in range(problem.max_solves):
        # (lambda e) / |xi| / s0: the product in another order than Failure.stretch_ratio * lambda of the
        # other rounds (the last bit can differ; kept so the rounds break the bonds they always broke)
        ratio = elongation * problem.inverse_length * inverse_critical_stretch(problem, state)
        over = np.flatnonzero(state.alive & (ratio >= critical))
        if len(over) == 0:
            return
        fail_bonds(problem, state, over, elongation)
        shares = stiffness_shares(problem, state)
        problem.local.relax(u, lam, problem.bonds.i[over], problem.bonds.j[over], shares)
        elongation = problem.bonds.B @ u
        state.rounds += 1


def load_step(problem: Problem, state: SolveState, step: int) -> None:
    """Load step ``step``: from the current load factor to ``step / load_steps`` through steps 2-5 of the
    module docstring, recording the path points; sets ``stop_reason`` when the step needs more than
    ``max_solves`` solves."""
    target = step / problem.load_steps
    begin_step(problem, state, step)
    while (failure := next_failure(problem, state, target)) is not None:  # 2. a bond fails before the target
        if failure.load_factor > state.load_factor:  # 3. stable event: the load rises to the failure
            # or to the step's end, when the failure is within the band above it: the bonds break there
            state.load_factor = min(failure.load_factor, target)
            record_path_point(problem, state, before_failure=True)  # the last equilibrium before the failure
            break_round(problem, state, failure)
        else:  # 4. snap-back: the current displacement already overstretches a bond
            snap_back(problem, state, failure)
        state.unit = unit_solution(problem, stiffness_shares(problem, state), state.unit.u_free)  # 5. re-solve
        # the equilibrium after the failures, at the same displacement (the external work along this
        # vertical drop is that of dead loads only)
        record_path_point(problem, state)
        if solves_in_step(problem, state) > problem.max_solves:
            state.stop_reason = (
                f"step {step}: more than solver.max_solves = {problem.max_solves} solves in one load step "
                f"({state.broken_in_step} bonds broken in it); the run stops here"
            )
            return
    if state.load_factor < target:  # no failure before the step's end: the load rises to it
        state.load_factor = target
        record_path_point(problem, state)


def has_failed_completely(problem: Problem, state: SolveState) -> bool:
    """The stop for complete failure: bonds have broken and the force has fallen below
    ``stop_force_fraction`` of its peak."""
    force, peak = state.load_factor * state.unit.force, state.peak.force
    broken = state.broken_grain_boundary + state.broken_interior
    return abs(peak) > 0 and abs(force) < problem.stop_force_fraction * abs(peak) and broken > 0


def finish(problem: Problem, state: SolveState, wall: float) -> QuasiStaticResult:
    """The result of the solve: the end displacement, the history, the summary and the snapshots (with the
    peak and the end); ``wall`` the solver's time (s)."""
    lattice = problem.model.lattice
    u_end = grid_field(state.load_factor * state.unit.u, lattice.shape)
    snapshots = closing_snapshots(problem, state, u_end, damage(lattice, problem.model.bonds))
    history = history_arrays(state)
    evaluations = problem.solver.solves + problem.solver.cg_iterations
    rate = 2 * problem.bonds.count * evaluations / wall if wall > 0 else math.nan
    return QuasiStaticResult(
        u=u_end,
        history=history,
        summary=summary(problem, state, history, wall),
        snapshots=snapshots,
        wall_seconds=wall,
        bond_updates_per_second=rate,
    )
