"""The state of a quasi-static solve and its bookkeeping: history, force-displacement path, snapshots, summary.

Apart from :mod:`.quasistatic` so that the solver module reads as the algorithm of its docstring:
its loop changes the :class:`SolveState` (intact bonds, load factor, unit solution, broken-bond counts,
dissipated energy) and calls the functions here to record it.  Nothing here decides which bond breaks,
and nothing here changes the intact bonds or the load.

Degrees of freedom and ``nb`` as in :mod:`.quasistatic_problem`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields

import numpy as np

from icepd.model.bonds import damage
from icepd.solvers.quasistatic_problem import Problem
from icepd.solvers.stiffness import bond_stiffness

#: the per-step history, in this order (the ``reaction_<name>_<x|y>`` entries follow)
HISTORY_KEYS = (
    "step",
    "load_factor",
    "displacement",
    "force",
    "broken_grain_boundary",
    "broken_interior",
    "broken_in_step",
    "elastic_energy",
    "dissipated_energy",
    "external_work",
    "step_peak_force",
    "solves",
    "cg_iterations",
    "factorisations",
    "rounds",
    "snapback_rounds",
    "unstable",
)
#: the force-displacement path's lists (``SolveState.path``); a checkpoint keeps them beside the history
PATH_KEYS = ("path_displacement", "path_force", "path_step")


@dataclass(frozen=True)
class UnitSolution:
    """The equilibrium for the final prescribed displacements (load factor 1) on the current intact bonds.

    Bonds are linear and the loading proportional, so the equilibrium at load factor ``lambda`` is
    ``lambda`` times this one (``u1``, ``s1``, ... of the module docstring of :mod:`.quasistatic`).

    Attributes:
        u: (2 N,) displacements (m)
        u_free: (n_free,) the free components of ``u`` in solver order (the start of the next solve)
        elongation: (nb,) bond elongations ``e1 = B u1`` (m)
        reaction: (2 N,) ``r1 = K u1`` (N), the force the surroundings apply to each component
        force: ``r1`` summed over the control condition's dofs (N)
    """

    u: np.ndarray
    u_free: np.ndarray
    elongation: np.ndarray
    reaction: np.ndarray
    force: float


@dataclass(frozen=True)
class Peak:
    """The path point with the largest |force| so far; ``u`` is None until a point with a non-zero force.

    Attributes:
        force: control force there (N)
        displacement: control displacement there (m)
        step: its load step
        point: its index on the path
        u: (2, NY, NX) displacements there (m)
        damage: (NY, NX) damage there
    """

    force: float = 0.0
    displacement: float = 0.0
    step: int = 0
    point: int = 0
    u: np.ndarray | None = None
    damage: np.ndarray | None = None


@dataclass
class SolveState:
    """Everything a quasi-static solve changes.

    Attributes:
        alive: (nb,) bool, the intact bonds (softening bonds: not yet past their last tooth)
        tooth: (nb,) int16, each softening bond's tooth (:attr:`Problem.saw_tau`); None for brittle bonds
        unit: the unit solution for ``alive``
        initial_stiffness: control force per control displacement of the intact specimen (N/m)
        load_factor: ``lambda``, the fraction of the final prescribed displacements applied now
        broken_grain_boundary, broken_interior: bond pairs broken so far
        dissipated: energy stored in the bonds when they broke, so far (J)
        work: external work along the path so far (J, trapezoids between path points)
        work_u, work_r: (2 N,) displacements (m) and reactions (N) at the last path point
        step: the current load step (1 .. load_steps; 0 before the first)
        step_solver_start: the solver's (solves, cg_iterations, factorisations) when the step began
        broken_in_step: bond pairs broken in the current step
        rounds: break rounds in the current step (a stable event, or one round of a snap-back cascade)
        snapback_rounds: snap-backs in the current step
        step_peak_force: the largest |force| in the current step so far (N), see :func:`record_path_point`
        stop_reason: why the run stopped before its end (``solver.max_solves``), or None
        complete_failure, failure_step: whether and in which step the force fell below
            ``stop_force_fraction`` of its peak
        history: lists, one entry per completed step (:data:`HISTORY_KEYS`, then the reactions)
        path: lists ``path_displacement`` (m), ``path_force`` (N) and ``path_step``, one entry per point
        peak: the largest force on the path so far
        snapshots: the snapshots taken every ``snapshot_every`` steps (see ``QuasiStaticResult``)
    """

    alive: np.ndarray
    unit: UnitSolution
    initial_stiffness: float
    work_u: np.ndarray
    work_r: np.ndarray
    history: dict[str, list]
    load_factor: float = 0.0
    broken_grain_boundary: int = 0
    broken_interior: int = 0
    dissipated: float = 0.0
    work: float = 0.0
    step: int = 0
    step_solver_start: tuple[int, int, int] = (0, 0, 0)
    broken_in_step: int = 0
    rounds: int = 0
    snapback_rounds: int = 0
    step_peak_force: float = 0.0
    stop_reason: str | None = None
    complete_failure: bool = False
    failure_step: int | None = None
    path: dict[str, list] = field(
        default_factory=lambda: {key: [0.0] if key != "path_step" else [0] for key in PATH_KEYS}
    )
    peak: Peak = field(default_factory=Peak)
    snapshots: list = field(default_factory=list)
    tooth: np.ndarray | None = None


def stiffness_shares(problem: Problem, state: SolveState) -> np.ndarray:
    """(nb,) the bonds' share of their stiffness, as :func:`~.stiffness.bond_stiffness` takes it:
    ``state.alive`` (bool) for brittle bonds, each softening bond's tooth (``saw_g[tooth]``, 0 once broken)."""
    if state.tooth is None:
        return state.alive
    return np.where(state.alive, problem.saw_g[state.tooth], 0.0)


def inverse_critical_stretch(problem: Problem, state: SolveState) -> np.ndarray:
    """(nb,) ``1 / s0`` of the bonds' present critical stretch: the brittle one, or the present tooth's
    ``saw_tau[tooth] s0`` (0 where a bond cannot break)."""
    if state.tooth is None:
        return problem.inverse_critical_stretch
    return problem.inverse_critical_stretch / problem.saw_tau[state.tooth]


def new_state(problem: Problem, alive: np.ndarray, unit: UnitSolution) -> SolveState:
    """The state before the first load step: bonds ``alive`` with their unit solution ``unit``, no load.

    The path starts at the unloaded body (0 m, 0 N).
    """
    return SolveState(
        alive=alive,
        tooth=None if problem.saw_g is None else np.zeros(problem.bonds.count, dtype=np.int16),
        unit=unit,
        initial_stiffness=unit.force / problem.final_displacement,
        work_u=np.zeros_like(unit.u),
        work_r=np.zeros_like(unit.reaction),
        history={key: [] for key in (*HISTORY_KEYS, *problem.reaction_dofs)},
    )


def grid_field(u: np.ndarray, shape: tuple[int, int]) -> np.ndarray:
    """(2, NY, NX) from a (2 N,) dof vector (``dof = 2 (iy NX + ix) + a``)."""
    ny, nx = shape
    return np.stack([u[0::2].reshape(ny, nx), u[1::2].reshape(ny, nx)])


def begin_step(problem: Problem, state: SolveState, step: int) -> None:
    """Start load step ``step``: its counters at zero, its peak force at the force of its start."""
    solver = problem.solver
    state.step = step
    state.step_solver_start = (solver.solves, solver.cg_iterations, solver.factorisations)
    state.broken_in_step = state.rounds = state.snapback_rounds = 0
    state.step_peak_force = abs(state.load_factor * state.unit.force)


def solves_in_step(problem: Problem, state: SolveState) -> int:
    """Linear solves since the current load step began."""
    return problem.solver.solves - state.step_solver_start[0]


def add_work(state: SolveState, u_now: np.ndarray, r_now: np.ndarray) -> None:
    """Add the external work from the last path point to displacements ``u_now`` (2 N,) m under reactions
    ``r_now`` (2 N,) N: the trapezoid ``(r + r_last) . (u - u_last) / 2`` (J)."""
    state.work += 0.5 * float((r_now + state.work_r) @ (u_now - state.work_u))
    state.work_u, state.work_r = u_now, r_now


def record_path_point(problem: Problem, state: SolveState, before_failure: bool = False) -> None:
    """Add the current equilibrium (``load_factor`` times the unit solution) to the force-displacement path,
    its external work and, when its force is the largest so far, the peak (with u and damage there).

    ``before_failure``: the point is the last equilibrium before a stable failure; only such points (and
    the start of the step, :func:`begin_step`) count for the step's ``step_peak_force``, not the points
    after failures nor the step's end.
    """
    lam, unit, path = state.load_factor, state.unit, state.path
    force = lam * unit.force
    path["path_displacement"].append(lam * problem.final_displacement)
    path["path_force"].append(force)
    path["path_step"].append(state.step)
    add_work(state, lam * unit.u, lam * unit.reaction)
    if before_failure:
        state.step_peak_force = max(state.step_peak_force, abs(force))
    if abs(force) > abs(state.peak.force):
        model = problem.model
        state.peak = Peak(
            force=force,
            displacement=lam * problem.final_displacement,
            step=state.step,
            point=len(path["path_force"]) - 1,
            u=grid_field(lam * unit.u, model.lattice.shape),
            damage=damage(model.lattice, model.bonds),
        )


def record_history(problem: Problem, state: SolveState) -> None:
    """Append the end of the current load step to the history (the keys: ``solve_quasistatic``)."""
    lam, unit, history = state.load_factor, state.unit, state.history
    solver = problem.solver
    solves0, cg0, factorisations0 = state.step_solver_start
    history["step"].append(state.step)
    history["load_factor"].append(lam)
    history["displacement"].append(lam * problem.final_displacement)
    history["force"].append(lam * unit.force)
    for key, dofs in problem.reaction_dofs.items():
        history[key].append(lam * float(unit.reaction[dofs].sum()))
    history["broken_grain_boundary"].append(state.broken_grain_boundary)
    history["broken_interior"].append(state.broken_interior)
    history["broken_in_step"].append(state.broken_in_step)
    k_alive = bond_stiffness(problem.bonds.stiffness, stiffness_shares(problem, state))
    history["elastic_energy"].append(0.5 * lam * lam * float(k_alive @ (unit.elongation * unit.elongation)))
    history["dissipated_energy"].append(state.dissipated)
    history["external_work"].append(state.work)
    history["step_peak_force"].append(state.step_peak_force)
    history["solves"].append(solver.solves - solves0)
    history["cg_iterations"].append(solver.cg_iterations - cg0)
    history["factorisations"].append(solver.factorisations - factorisations0)
    history["rounds"].append(state.rounds)
    history["snapback_rounds"].append(state.snapback_rounds)
    history["unstable"].append(int(state.snapback_rounds > 0))


def take_snapshot(problem: Problem, state: SolveState, label: str) -> None:
    """Keep u (2, NY, NX) m and damage (NY, NX) of the current equilibrium, at the last path point."""
    model = problem.model
    state.snapshots.append(
        {
            "step": len(state.path["path_force"]) - 1,
            "time": state.load_factor * problem.final_displacement,
            "u": grid_field(state.load_factor * state.unit.u, model.lattice.shape),
            "damage": damage(model.lattice, model.bonds),
            "label": label,
        }
    )


def show_progress(bar, state: SolveState) -> None:
    """Advance the progress bar by one load step, with the force (N) and the broken bonds."""
    bar.update(1)
    force = state.load_factor * state.unit.force
    bar.set_postfix(force=f"{force:.3g} N", broken=state.broken_grain_boundary + state.broken_interior, refresh=False)


def end_step(problem: Problem, state: SolveState, bar) -> None:
    """The bookkeeping of a completed load step: its history entry, a snapshot every ``snapshot_every``
    steps, the progress bar."""
    record_history(problem, state)
    if problem.snapshot_every and state.step % problem.snapshot_every == 0:
        take_snapshot(problem, state, f"step {state.step}")
    show_progress(bar, state)


def closing_snapshots(problem: Problem, state: SolveState, u_end: np.ndarray, end_damage: np.ndarray) -> list:
    """The snapshots of the run: those taken, the peak and the end (``u_end`` (2, NY, NX) m, ``end_damage``
    (NY, NX)), in path order, one per path point."""
    snapshots = list(state.snapshots)
    peak = state.peak
    if peak.u is not None:
        snapshots.append(
            {"step": peak.point, "time": peak.displacement, "u": peak.u, "damage": peak.damage, "label": "peak"}
        )
    last_point = len(state.path["path_force"]) - 1
    if peak.u is None or peak.point != last_point:
        end_time = state.load_factor * problem.final_displacement
        snapshots.append({"step": last_point, "time": end_time, "u": u_end, "damage": end_damage, "label": "end"})
    snapshots.sort(key=lambda s: s["step"])
    return list({s["step"]: s for s in snapshots}.values())


def history_arrays(state: SolveState) -> dict[str, np.ndarray]:
    """The history and the path as arrays (the ``history`` of ``QuasiStaticResult``)."""
    history = {k: np.asarray(v) for k, v in state.history.items()}
    history.update({k: np.asarray(v) for k, v in state.path.items()})
    return history


def summary(problem: Problem, state: SolveState, history: dict[str, np.ndarray], wall: float) -> dict:
    """The scalars of ``summary.json``: control condition, peak, energies (J), stop reason, solver counters;
    ``history`` from :func:`history_arrays`, ``wall`` the solver's time (s)."""
    solver, peak = problem.solver, state.peak
    steps_done = len(state.history["step"])
    pd, pf = history["path_displacement"], history["path_force"]
    fracture_work = float(np.sum(0.5 * (pf[1:] + pf[:-1]) * np.diff(pd)))
    unstable_steps = [int(s) for s, flag in zip(history["step"], history["unstable"]) if flag]
    return {
        "control_condition": problem.control_name,
        "control_component": "xy"[problem.control_axis],
        "final_displacement": problem.final_displacement,
        "load_steps": problem.load_steps,
        "steps_done": steps_done,
        "peak_force": peak.force if peak.u is not None else None,
        "displacement_at_peak": peak.displacement if peak.u is not None else None,
        "peak_step": peak.step,
        "peak_path_point": peak.point,
        "fracture_work": fracture_work,
        "external_work": state.work,
        "elastic_energy": float(history["elastic_energy"][-1]) if len(history["elastic_energy"]) else 0.0,
        "dissipated_energy": state.dissipated,
        "initial_stiffness": state.initial_stiffness,
        "unstable_steps": unstable_steps,
        "complete_failure": state.complete_failure,
        "failure_step": state.failure_step,
        "stopped": state.stop_reason,
        "stop_force_fraction": problem.stop_force_fraction,
        "cascade": problem.cascade,
        "solves": solver.solves,
        "cg_iterations": solver.cg_iterations,
        "factorisations": solver.factorisations,
        "factor_seconds": solver.factor_seconds,
        "linear_solve_seconds": solver.solve_seconds,
        "solves_per_step": solver.solves / max(1, steps_done),
        "solves_per_second": solver.solves / wall if wall > 0 else math.nan,
        "degrees_of_freedom": int(solver.n),
    }


# --------------------------------------------------------------------------- checkpoints

#: the :class:`SolveState` fields that are not plain numbers (each saved in its own way); every other
#: field is a scalar of the checkpoint, so a field added to the state is saved without more code
_STRUCTURED = (
    "alive",
    "tooth",
    "unit",
    "work_u",
    "work_r",
    "history",
    "path",
    "peak",
    "snapshots",
    "step_solver_start",
)
#: the unit solution's arrays, saved as ``unit_<name>``
_UNIT_ARRAYS = ("u", "u_free", "elongation", "reaction")


def checkpoint_contents(state: SolveState) -> dict:
    """``state`` after a completed load step as the ``arrays``, ``scalars``, ``history`` and ``snapshots``
    of a checkpoint (:meth:`icepd.solvers.checkpoint.Checkpointer.write`); :func:`restored_state` reads
    it back.  The arrays are the intact bonds, the unit solution (``unit_*``) and the last path point
    (``work_*``); the scalars every number field, the solver counters of the step's start and the peak;
    the history the per-step lists and the path's."""
    arrays = {"alive": state.alive, "work_u": state.work_u, "work_r": state.work_r}
    if state.tooth is not None:
        arrays["tooth"] = state.tooth
    arrays.update({f"unit_{name}": getattr(state.unit, name) for name in _UNIT_ARRAYS})
    scalars = {f.name: getattr(state, f.name) for f in fields(SolveState) if f.name not in _STRUCTURED}
    scalars["unit_force"] = state.unit.force
    scalars["step_solver_start"] = list(state.step_solver_start)
    scalars["peak"] = {f.name: getattr(state.peak, f.name) for f in fields(Peak)}
    return {
        "arrays": arrays,
        "scalars": scalars,
        "history": {**state.history, **state.path},
        "snapshots": list(state.snapshots),
    }


def state_arrays(problem: Problem) -> dict[str, np.ndarray]:
    """Empty arrays of the shapes and dtypes of :func:`checkpoint_contents`'s arrays for ``problem``,
    to be filled from a checkpoint (which checks them against this set-up)."""
    n_dofs = problem.prescribed.shape[0]
    sizes = {"u": n_dofs, "u_free": problem.solver.n, "elongation": problem.bonds.count, "reaction": n_dofs}
    arrays = {"alive": np.zeros(problem.bonds.count, dtype=bool)}
    if problem.saw_g is not None:
        arrays["tooth"] = np.zeros(problem.bonds.count, dtype=np.int16)
    arrays.update({name: np.zeros(n_dofs) for name in ("work_u", "work_r")})
    arrays.update({f"unit_{name}": np.zeros(sizes[name]) for name in _UNIT_ARRAYS})
    return arrays


def restored_state(arrays: dict[str, np.ndarray], scalars: dict, history: dict, snapshots: list) -> SolveState:
    """The :class:`SolveState` saved by :func:`checkpoint_contents`: ``arrays`` filled from the
    checkpoint (:func:`state_arrays`), and its scalars, history and snapshots."""
    scalars = dict(scalars)
    unit = UnitSolution(**{name: arrays[f"unit_{name}"] for name in _UNIT_ARRAYS}, force=scalars.pop("unit_force"))
    peak = Peak(**scalars.pop("peak"))
    start = tuple(int(n) for n in scalars.pop("step_solver_start"))
    return SolveState(
        alive=arrays["alive"],
        tooth=arrays.get("tooth"),
        unit=unit,
        work_u=arrays["work_u"],
        work_r=arrays["work_r"],
        history={k: list(v) for k, v in history.items() if k not in PATH_KEYS},
        path={k: list(history[k]) for k in PATH_KEYS},
        peak=peak,
        snapshots=list(snapshots),
        step_solver_start=start,
        **scalars,
    )
