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
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from icepd.model import Model
from icepd.model.bonds import KIND_GRAIN_BOUNDARY, damage
from icepd.solvers.progress import progress_bar
from icepd.solvers.stiffness import LocalRelaxation, StiffnessSolver, bond_list

AXIS = {"x": 0, "y": 1}
#: cascade rounds re-equilibrate the nodes within this many stencil reaches of the broken bonds
LOCAL_RADIUS = 3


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


@dataclass(frozen=True)
class Condition:
    """A node set with a condition: name, type, (NY, NX) mask, components (axis indices)."""

    name: str
    type: str
    mask: np.ndarray
    components: tuple[int, ...]


def conditions(model: Model) -> list[Condition]:
    """The model's conditions (``loads.conditions``), for reactions and the control condition."""
    out = []
    for c in getattr(model.loads, "conditions", ()) or ():
        comps = tuple(AXIS[a] if isinstance(a, str) else int(a) for a in c.components)
        out.append(Condition(name=c.name, type=c.type, mask=np.asarray(c.mask, dtype=bool), components=comps))
    return out


def control_condition(model: Model, conds: list[Condition]) -> tuple[Condition, int, float]:
    """(condition, axis, final displacement in m) of the first displacement condition with a non-zero value."""
    disp = model.loads.displacement
    for c in conds:
        if c.type != "displacement":
            continue
        for a in c.components:
            values = disp[a][c.mask]
            if values.size and np.any(values != 0.0):
                return c, a, float(values[np.argmax(np.abs(values))])
    raise ValueError(
        "quasi-static runs are displacement-controlled: add a [[bc]] type = 'displacement' with a non-zero value"
    )


def prescribed_components(model: Model) -> tuple[np.ndarray, np.ndarray]:
    """(2, NY, NX) bool of the prescribed components and their final values (m).

    Held components (fixed layers, pins, absent nodes) are prescribed at 0,
    displaced ones at their final value; velocity conditions are refused by
    the case checks and would be held here.
    """
    loads = model.loads
    displaced = loads.displaced
    fixed = loads.held | displaced | loads.driven
    values = np.where(displaced & ~loads.held, loads.displacement, 0.0)
    return fixed, values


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
    quiet: bool = True,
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
    """
    if cascade not in ("global", "local"):
        raise ValueError(f"cascade must be 'global' or 'local', got {cascade!r}")
    t0 = time.perf_counter()
    lat, loads = model.lattice, model.loads
    ny, nx = lat.shape
    conds = conditions(model)
    control, axis, final = control_condition(model, conds)
    fixed, values = prescribed_components(model)
    bonds = bond_list(model)
    # dofs: 2 (iy NX + ix) + a
    fixed_dof = np.stack([fixed[0].ravel(), fixed[1].ravel()], axis=1).ravel()
    up = np.stack([values[0].ravel(), values[1].ravel()], axis=1).ravel()
    f_ext = np.stack([loads.body_force[0].ravel(), loads.body_force[1].ravel()], axis=1).ravel() * lat.volume
    f_ext = np.where(fixed_dof, 0.0, f_ext)
    width = int(max(np.abs(lat.stencil.di).max(), np.abs(lat.stencil.dj).max()))
    solver = StiffnessSolver(bonds, ~fixed_dof, nx, width)
    local = (
        None
        if cascade == "global"
        else LocalRelaxation(bonds, ~fixed_dof, f_ext, lat.shape, radius=LOCAL_RADIUS * width, width=width)
    )
    dofs = solver.dofs
    breakable = np.isfinite(bonds.s0) & breaking
    alive = np.ones(bonds.count, dtype=bool)
    gb = bonds.kind == KIND_GRAIN_BOUNDARY
    inv_len = 1.0 / bonds.length
    inv_s0 = np.where(breakable, 1.0 / np.where(breakable, bonds.s0, 1.0), 0.0)

    cond_dofs = {}
    for c in conds:
        nodes = np.flatnonzero(c.mask.ravel())
        for a, name in ((0, "x"), (1, "y")):
            cond_dofs[f"reaction_{c.name}_{name}"] = 2 * nodes + a
    control_dofs = 2 * np.flatnonzero(control.mask.ravel()) + axis

    def unit_solution(x0=None):
        """u1 (full dofs), its bond elongations e1 and reactions r1 = K u1 for the current bonds."""
        k_alive = np.where(alive, bonds.stiffness, 0.0)
        rhs_full = f_ext - bonds.B.T @ (k_alive * (bonds.B @ up))
        uf = solver.solve(alive, rhs_full[dofs], x0)
        u = up.copy()
        u[dofs] = uf
        e = bonds.B @ u
        r = bonds.B.T @ (k_alive * e)
        return u, uf, e, r

    hist: dict[str, list] = {
        k: []
        for k in (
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
    }
    for key in cond_dofs:
        hist[key] = []
    path = {"path_displacement": [0.0], "path_force": [0.0], "path_step": [0]}
    snapshots = []
    lam = 0.0
    u1, uf1, e1, r1 = unit_solution()
    F1 = float(r1[control_dofs].sum())
    stiffness0 = F1 / final  # N/m, intact specimen
    dissipated = 0.0
    work = 0.0
    prev_u, prev_r = np.zeros_like(u1), np.zeros_like(r1)  # state at the last path point (lam u1, lam r1)
    peak = {"force": 0.0, "displacement": 0.0, "lam": 0.0, "step": 0, "point": 0, "u": None, "damage": None}
    n_gb = n_int = 0
    stop_reason, complete_failure, failure_step = None, False, None
    bar = progress_bar(load_steps, "quasi-static", quiet)

    def remove(idx, e_now):
        """Break the bonds ``idx`` at elongations ``e_now`` (m)."""
        nonlocal dissipated, n_gb, n_int, broken_step
        dissipated += 0.5 * float(np.sum(bonds.stiffness[idx] * e_now[idx] ** 2))
        alive[idx] = False
        code = model.bonds.code
        code[bonds.k[idx], bonds.iy[idx], bonds.ix[idx]] = 0
        code[bonds.kk[idx], bonds.jy[idx], bonds.jx[idx]] = 0
        n_gb += int(np.count_nonzero(gb[idx]))
        n_int += int(len(idx) - np.count_nonzero(gb[idx]))
        broken_step += len(idx)

    def local_cascade(lam_now):
        """Break every overstretched bond at the fixed load factor, re-equilibrating locally, until none is
        left by the local estimate (the caller's global solve then checks); returns the rounds."""
        u = lam_now * u1
        e = lam_now * e1
        n = 0
        while True:
            idx = np.flatnonzero(alive & (e * inv_len * inv_s0 >= 1.0 - break_band))
            if len(idx) == 0 or n >= max_solves:
                return n
            remove(idx, e)
            local.relax(u, lam_now, bonds.i[idx], bonds.j[idx], alive)
            e = bonds.B @ u
            n += 1

    def grid_u(u_flat):
        return np.stack([u_flat[0::2].reshape(ny, nx), u_flat[1::2].reshape(ny, nx)])

    def add_work(u_now, r_now):
        nonlocal work, prev_u, prev_r
        work += 0.5 * float((r_now + prev_r) @ (u_now - prev_u))
        prev_u, prev_r = u_now, r_now

    def path_point(step, lam_now):
        force = lam_now * F1
        path["path_displacement"].append(lam_now * final)
        path["path_force"].append(force)
        path["path_step"].append(step)
        add_work(lam_now * u1, lam_now * r1)
        if abs(force) > abs(peak["force"]):
            peak.update(
                force=force,
                displacement=lam_now * final,
                lam=lam_now,
                step=step,
                point=len(path["path_force"]) - 1,
                u=grid_u(lam_now * u1),
                damage=damage(lat, model.bonds),
            )

    for m in range(1, load_steps + 1):
        target = m / load_steps
        counters0 = (solver.solves, solver.cg_iterations, solver.factorisations)
        rounds = snapback = broken_step = 0
        step_peak = abs(lam * F1)
        while True:
            ratio = np.where(alive, e1 * inv_len * inv_s0, 0.0)
            rmax = float(ratio.max()) if ratio.size else 0.0
            if rmax * target < 1.0 - break_band:
                break
            lam_c = 1.0 / rmax
            if lam_c > lam:  # stable event: the load rises to the next failure (or to the step's end)
                lam = min(lam_c, target)
                path_point(m, lam)
                step_peak = max(step_peak, abs(lam * F1))
                idx = np.flatnonzero(alive & (ratio * lam >= 1.0 - break_band))
                remove(idx, lam * e1)
                rounds += 1
            else:  # the current displacement already overstretches a bond: snap-back, cascade
                snapback += 1
                if cascade == "local":
                    rounds += local_cascade(lam)
                else:
                    remove(np.flatnonzero(alive & (ratio * lam >= 1.0 - break_band)), lam * e1)
                    rounds += 1
            # the state at lam with the new bonds (external work along a vertical drop: dead loads only)
            u1, uf1, e1, r1 = unit_solution(uf1)
            F1 = float(r1[control_dofs].sum())
            path_point(m, lam)  # the equilibrium after the failures, at the same displacement
            if solver.solves - counters0[0] > max_solves:
                stop_reason = (
                    f"step {m}: more than solver.max_solves = {max_solves} solves in one load step "
                    f"({broken_step} bonds broken in it); the run stops here"
                )
                break
        if stop_reason is None and lam < target:
            lam = target
            path_point(m, lam)
        force = lam * F1
        hist["step"].append(m)
        hist["load_factor"].append(lam)
        hist["displacement"].append(lam * final)
        hist["force"].append(force)
        for key, d in cond_dofs.items():
            hist[key].append(lam * float(r1[d].sum()))
        hist["broken_grain_boundary"].append(n_gb)
        hist["broken_interior"].append(n_int)
        hist["broken_in_step"].append(broken_step)
        k_alive = np.where(alive, bonds.stiffness, 0.0)
        hist["elastic_energy"].append(0.5 * lam * lam * float(k_alive @ (e1 * e1)))
        hist["dissipated_energy"].append(dissipated)
        hist["external_work"].append(work)
        hist["step_peak_force"].append(step_peak)
        hist["solves"].append(solver.solves - counters0[0])
        hist["cg_iterations"].append(solver.cg_iterations - counters0[1])
        hist["factorisations"].append(solver.factorisations - counters0[2])
        hist["rounds"].append(rounds)
        hist["snapback_rounds"].append(snapback)
        hist["unstable"].append(int(snapback > 0))
        if snapshot_every and m % snapshot_every == 0:
            snapshots.append(
                {
                    "step": len(path["path_force"]) - 1,
                    "time": lam * final,
                    "u": grid_u(lam * u1),
                    "damage": damage(lat, model.bonds),
                    "label": f"step {m}",
                }
            )
        bar.update(1)
        bar.set_postfix(force=f"{force:.3g} N", broken=n_gb + n_int, refresh=False)
        if stop_reason is not None:
            break
        if abs(peak["force"]) > 0 and abs(force) < stop_force_fraction * abs(peak["force"]) and n_gb + n_int > 0:
            complete_failure, failure_step = True, m
            break
    bar.close()
    wall = time.perf_counter() - t0
    u_end = grid_u(lam * u1)
    end_damage = damage(lat, model.bonds)
    if peak["u"] is not None:
        snapshots.append(
            {
                "step": peak["point"],
                "time": peak["displacement"],
                "u": peak["u"],
                "damage": peak["damage"],
                "label": "peak",
            }
        )
    last_point = len(path["path_force"]) - 1
    if peak["u"] is None or peak["point"] != last_point:
        snapshots.append({"step": last_point, "time": lam * final, "u": u_end, "damage": end_damage, "label": "end"})
    snapshots.sort(key=lambda s: s["step"])
    snapshots = list({s["step"]: s for s in snapshots}.values())
    history = {k: np.asarray(v) for k, v in hist.items()}
    history.update({k: np.asarray(v) for k, v in path.items()})
    pd, pf = history["path_displacement"], history["path_force"]
    fracture_work = float(np.sum(0.5 * (pf[1:] + pf[:-1]) * np.diff(pd)))
    unstable_steps = [int(s) for s, flag in zip(history["step"], history["unstable"]) if flag]
    directed = 2 * bonds.count
    evaluations = solver.solves + solver.cg_iterations
    summary = {
        "control_condition": control.name,
        "control_component": "xy"[axis],
        "final_displacement": final,
        "load_steps": load_steps,
        "steps_done": len(hist["step"]),
        "peak_force": peak["force"] if peak["u"] is not None else None,
        "displacement_at_peak": peak["displacement"] if peak["u"] is not None else None,
        "peak_step": peak["step"],
        "peak_path_point": peak["point"],
        "fracture_work": fracture_work,
        "external_work": work,
        "elastic_energy": float(history["elastic_energy"][-1]) if len(history["elastic_energy"]) else 0.0,
        "dissipated_energy": dissipated,
        "initial_stiffness": stiffness0,
        "unstable_steps": unstable_steps,
        "complete_failure": complete_failure,
        "failure_step": failure_step,
        "stopped": stop_reason,
        "stop_force_fraction": stop_force_fraction,
        "cascade": cascade,
        "solves": solver.solves,
        "cg_iterations": solver.cg_iterations,
        "factorisations": solver.factorisations,
        "factor_seconds": solver.factor_seconds,
        "linear_solve_seconds": solver.solve_seconds,
        "solves_per_step": solver.solves / max(1, len(hist["step"])),
        "solves_per_second": solver.solves / wall if wall > 0 else math.nan,
        "degrees_of_freedom": int(solver.n),
    }
    rate = directed * evaluations / wall if wall > 0 else math.nan
    return QuasiStaticResult(
        u=u_end, history=history, summary=summary, snapshots=snapshots, wall_seconds=wall, bond_updates_per_second=rate
    )
