"""Explicit dynamics: velocity Verlet (central difference) on the force field.

Energy bookkeeping (J): kinetic energy of the free components, elastic energy
of intact bonds, dissipated energy (stored in bonds when they broke), and the
external work of body forces on free nodes plus the work of the prescribed
velocity layers, ``-sum V f_int . du`` with ``f_int`` averaged over the step.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np

from icepd.case import CaseError
from icepd.kernels import numba_threads
from icepd.kernels.bond_state import damage
from icepd.kernels.dispatch import ThreadTuner
from icepd.kernels.integrate import kick_drift, masked_square_sum, sparse_dot
from icepd.model import Model
from icepd.solvers.checkpoint import named_participants
from icepd.solvers.contact import ContactForce
from icepd.solvers.forces import ForceField
from icepd.solvers.progress import progress_bar


class StabilityError(CaseError):
    """The requested time step exceeds the stability bound."""


@dataclass
class DynamicState:
    """What observers see at a history step (arrays are live views; copy to keep)."""

    step: int
    time: float
    u: np.ndarray
    v: np.ndarray
    force: np.ndarray
    elastic_energy: float
    kinetic_energy: float
    external_work: float
    dissipated_energy: float
    broken_bonds: int


Observer = Callable[[Model, DynamicState], dict]


@dataclass
class DynamicResult:
    u: np.ndarray
    v: np.ndarray
    history: dict
    steps: int
    dt: float
    wall_seconds: float
    bond_updates_per_second: float
    snapshots: list = field(default_factory=list)
    thread_steps: dict = field(default_factory=dict)  # steps run on each thread count (ThreadTuner)


def check_time_step(model: Model, dt: float) -> float:
    """Return the stability bound (s); raise :class:`StabilityError` if ``dt`` exceeds it."""
    bound = model.stable_time_step()
    if not (dt > 0 and math.isfinite(dt)):
        raise StabilityError(f"solver.dt: must be a positive number of seconds, got {dt!r}")
    contact_error = model.contact.time_step_error(dt, model.density) if model.contact is not None else None
    if contact_error:  # the contact penalty made dt unstable, or a body moves too far per step
        raise StabilityError(contact_error)
    if dt > bound:
        raise StabilityError(
            f"solver.dt: {dt:.4g} s exceeds the Silling-Askari stability bound {bound:.4g} s "
            f"for this grid and material; choose solver.dt <= {bound:.3g}"
        )
    return bound


def solve_dynamic(
    model: Model,
    *,
    dt: float,
    steps: int,
    linear: bool = False,
    breaking: bool = True,
    history_every: int = 10,
    snapshot_every: int = 0,
    observers: Sequence[Observer] = (),
    quiet: bool = False,
    precision: str = "float64",
    checkpoint=None,
    force_field: type[ForceField] = ForceField,
) -> DynamicResult:
    """Integrate ``steps`` steps of size ``dt`` (s) from rest (u = 0).

    Driven components move at their prescribed velocity from t = 0, or
    speed up linearly from rest over their ramp time (``loads.ramp``; each
    drift uses the velocity at mid-step, so the layer's displacement is the
    exact integral of the ramp); held components stay at zero.  History is
    recorded every ``history_every`` steps (and at the first and last step);
    observers add their own entries.

    Each step is one force evaluation (:class:`ForceField`, elastic energy
    only at history steps) and one fused node pass (:func:`kick_drift`: the
    closing half kick of this step, then, unless the state is recorded in
    between, the opening half kick and drift of the next).  The result is the
    same bit for bit on any number of threads.

    ``precision="float32"`` evaluates bond forces in single precision (see
    :class:`ForceField`); u, v and the energy bookkeeping stay float64, and
    ``state.force`` seen by observers is then float32.

    ``checkpoint`` (an :class:`icepd.solvers.checkpoint.Checkpointer`) writes the
    state after a step when it is due (steps, wall time, or a stop asked for
    by a signal, which then raises :class:`icepd.solvers.checkpoint.Interrupted`), and
    with a loaded ``checkpoint.state`` the run continues from it; the result is
    the same bit for bit as without the interruption.  Observers (and any
    other participant) with ``checkpoint_state()`` / ``restore_state(d)`` have
    their state saved and restored with it.

    ``force_field`` is the class of the internal force field (a
    :class:`ForceField` or a subclass; :mod:`icepd.driver.warm_up` passes one
    without bond forces to compile the other kernels of a run).
    """
    check_time_step(model, dt)
    loads = model.loads
    free = loads.free
    driven = loads.driven
    volume = model.lattice.volume
    rho = model.density
    inv_rho = 1.0 / rho
    hdt = 0.5 * dt
    shape = (2,) + model.lattice.shape
    u = np.zeros(shape)
    v = np.zeros(shape)
    body = np.ascontiguousarray(np.where(free, loads.body_force, 0.0))
    has_body = bool(np.any(body))
    free_u8 = np.ascontiguousarray(free, dtype=np.uint8)
    field_ = force_field(model, linear=linear, breaking=breaking, precision=precision)
    single, u_single = field_.single, field_.u_single  # float32: the drift also updates the kernel's copy of u
    driven_idx = np.flatnonzero(driven).astype(np.int64)
    ramped = bool(np.any(loads.ramp.ravel()[driven_idx] > 0))
    driven_du = dt * loads.velocity_at(0.0, driven_idx)  # prescribed: the same every step unless ramped
    body_idx = np.flatnonzero(body).astype(np.int64)
    body_vals = body.ravel()[body_idx].astype(np.float64)
    row_scratch = np.zeros(shape[1])
    force_flat = field_.force.reshape(-1)
    v_flat = v.reshape(-1)
    v_flat[driven_idx] = loads.velocity_at(0.0, driven_idx)
    if model.case.solver.initial_velocity is not None:  # the whole sheet moves at t = 0 (free components)
        for c in range(2):
            v[c][free[c]] = model.case.solver.initial_velocity[c]
    contact = ContactForce(model.contact, model.lattice.shape) if model.contact is not None else None
    if contact is not None:  # rigid indenters: a second force contribution, and an observer of its history
        observers = (*observers, contact)

    def is_history(step: int) -> bool:
        return step % history_every == 0 or step == steps

    def drive(t_mid: float) -> None:
        """Ramped layers: the velocity of the coming drift (the one to mid-step time ``t_mid``)."""
        if ramped:
            v_flat[driven_idx] = loads.velocity_at(t_mid, driven_idx)

    elastic, broken_energy, broken = field_.evaluate(u, energy=True)
    if contact is not None:
        contact.apply(u, v, 0.0, field_.force)
    power = sparse_dot(force_flat, driven_idx, driven_du)  # f . du of the driven components, this force
    force_driven = force_flat[driven_idx].astype(np.float64) if ramped else None  # f_{n-1} at the driven components
    work = 0.0
    dissipated = broken_energy
    broken_total = broken
    history: dict[str, list] = {}
    snapshots = []
    first = 1  # the first step this call integrates
    # what a checkpoint holds besides the scalars: arrays changed in place, participants with state
    state_arrays = {"u": u, "v": v, "code": model.bonds.code, **({"u_single": u_single} if single else {})}
    participants = named_participants(observers)
    resume = checkpoint.state if checkpoint is not None else None
    if resume is not None:  # continue after the checkpoint's step: its u, v, codes and accumulators
        checkpoint.restore({**state_arrays, **({"force_driven": force_driven} if ramped else {})}, participants)
        first = resume.step + 1
        work, dissipated, broken_total, power = (
            resume.scalars[k] for k in ("work", "dissipated", "broken_total", "power")
        )
        history, snapshots = resume.history, resume.snapshots

    def record(step: int, elastic: float):
        kinetic = 0.5 * rho * volume * masked_square_sum(v, free_u8, row_scratch)
        state = DynamicState(step, step * dt, u, v, field_.force, elastic, kinetic, work, dissipated, broken_total)
        row = {
            "step": step,
            "time": state.time,
            "kinetic_energy": kinetic,
            "elastic_energy": elastic,
            "external_work": work,
            "dissipated_energy": dissipated,
            "broken_bonds": broken_total,
        }
        for obs in observers:
            row.update(obs(model, state))
        for key, value in row.items():
            history.setdefault(key, []).append(value)

    tuner = ThreadTuner(field_.threads)  # the faster of field_.threads and 1, by timed steps
    with numba_threads(field_.threads):  # node passes as the force kernel
        if resume is None:
            record(0, elastic)
        t0 = time.perf_counter()
        bar = progress_bar(steps, "dynamic", quiet)
        if resume is None:  # opening half kick and drift of step 1
            drive(0.5 * dt)
            kick_drift(u, v, field_.force, body, free_u8, has_body, inv_rho, hdt, dt, 1, True, u_single, single)
        for step in range(first, steps + 1):
            field_.threads = tuner.begin()
            # u, v now hold u_n and v_{n-1/2}; du = dt v_{n-1/2}
            if has_body:
                work += volume * sparse_dot(v_flat, body_idx, body_vals) * dt
            if ramped:  # this step's du of the driven components, against the previous force
                driven_du = dt * v_flat[driven_idx]
                power_old = float(np.dot(force_driven, driven_du))
            else:
                power_old = power
            want = is_history(step)
            elastic, broken_energy, broken = field_.evaluate(u, energy=want, u_is_current=True)
            if contact is not None:  # contact forces after the bond forces; the indenters' work is external work
                work += contact.apply(u, v, step * dt, field_.force)
            power = sparse_dot(force_flat, driven_idx, driven_du)
            work -= 0.5 * volume * (power_old + power)
            if ramped:
                force_driven = force_flat[driven_idx].astype(np.float64)
            dissipated += broken_energy
            broken_total += broken
            snap = bool(snapshot_every) and step % snapshot_every == 0
            if want or snap or step == steps:
                kick_drift(u, v, field_.force, body, free_u8, has_body, inv_rho, hdt, dt, 1, False, u_single, single)
                if want:
                    record(step, elastic)
                    bar.update(step - bar.n)
                if snap:
                    snapshots.append(
                        {
                            "step": step,
                            "time": step * dt,
                            "u": u.copy(),
                            "v": v.copy(),
                            "damage": damage(model.lattice, model.bonds),
                        }
                    )
                if step < steps:
                    drive((step + 0.5) * dt)
                    kick_drift(u, v, field_.force, body, free_u8, has_body, inv_rho, hdt, dt, 1, True, u_single, single)
            else:
                drive((step + 0.5) * dt)
                kick_drift(u, v, field_.force, body, free_u8, has_body, inv_rho, hdt, dt, 2, True, u_single, single)
            tuner.end(timed=not (want or snap))
            if checkpoint is not None and step < steps and checkpoint.due(step):
                # u, v hold u_{n+1}, v_{n+1/2}: the state at the top of the next step
                ramp_state = {"force_driven": force_driven} if ramped else {}
                if checkpoint.stop_signal is not None:
                    bar.close()  # the write raises Interrupted: clear the bar for the message
                checkpoint.write(
                    step,
                    steps,
                    arrays={**state_arrays, **ramp_state},
                    scalars={"work": work, "dissipated": dissipated, "broken_total": broken_total, "power": power},
                    history=history,
                    snapshots=snapshots,
                    parts=participants,
                    meta={"solver": "dynamic", "dt": dt},
                )
        bar.close()
    wall = time.perf_counter() - t0
    hist = {k: np.asarray(vals) for k, vals in history.items()}
    rate = field_.bond_updates * (steps - first + 1) / wall if wall > 0 else float("nan")
    return DynamicResult(
        u=u,
        v=v,
        history=hist,
        steps=steps,
        dt=dt,
        wall_seconds=wall,
        bond_updates_per_second=rate,
        snapshots=snapshots,
        thread_steps=dict(tuner.counts),
    )
