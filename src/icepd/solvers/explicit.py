"""Explicit dynamics: velocity Verlet (central difference) on the force field.

Energy bookkeeping (J): kinetic energy of the free components, elastic energy
of intact bonds, dissipated energy (stored in bonds when they broke), and the
external work of body forces on free nodes plus the work of the prescribed
velocity layers, ``-sum V f_int . du`` with ``f_int`` averaged over the step.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Callable, Sequence

import numpy as np

from ..bonds import damage
from ..case import CaseError
from ..model import Model
from .forces import ForceField, ForceResult
from .progress import progress_bar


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


def check_time_step(model: Model, dt: float) -> float:
    """Return the stability bound (s); raise :class:`StabilityError` if ``dt`` exceeds it."""
    bound = model.stable_time_step()
    if not (dt > 0 and math.isfinite(dt)):
        raise StabilityError(f"solver.dt: must be a positive number of seconds, got {dt!r}")
    if dt > bound:
        raise StabilityError(
            f"solver.dt: {dt:.4g} s exceeds the Silling-Askari stability bound {bound:.4g} s "
            f"for this grid and material; choose solver.dt <= {bound:.3g}"
        )
    return bound


def solve_dynamic(model: Model, *, dt: float, steps: int, linear: bool = False, breaking: bool = True,
                  history_every: int = 10, snapshot_every: int = 0, observers: Sequence[Observer] = (),
                  quiet: bool = False) -> DynamicResult:
    """Integrate ``steps`` steps of size ``dt`` (s) from rest (u = 0).

    Driven components move at their prescribed velocity from t = 0; held
    components stay at zero.  History is recorded every ``history_every`` steps
    (and at the first and last step); observers add their own entries.
    """
    check_time_step(model, dt)
    loads = model.loads
    free = loads.free
    driven = loads.driven
    volume = model.lattice.volume
    rho = model.density
    shape = (2,) + model.lattice.shape
    u = np.zeros(shape)
    v = np.where(driven, loads.velocity, 0.0)
    body = np.where(free, loads.body_force, 0.0)
    field_ = ForceField(model, linear=linear, breaking=breaking)
    driven_idx = np.flatnonzero(driven)
    body_idx = np.flatnonzero(body)
    body_vals = body.ravel()[body_idx]

    res = field_(u)
    acc = np.where(free, (res.force + body) / rho, 0.0)
    work = 0.0
    dissipated = res.broken_energy
    broken_total = res.broken
    history: dict[str, list] = {}
    snapshots = []

    def record(step: int, res: ForceResult):
        kinetic = 0.5 * rho * volume * float(np.sum(np.where(free, v * v, 0.0)))
        state = DynamicState(step, step * dt, u, v, res.force, res.elastic_energy, kinetic, work, dissipated, broken_total)
        row = {"step": step, "time": state.time, "kinetic_energy": kinetic, "elastic_energy": res.elastic_energy,
               "external_work": work, "dissipated_energy": dissipated, "broken_bonds": broken_total}
        for obs in observers:
            row.update(obs(model, state))
        for key, value in row.items():
            history.setdefault(key, []).append(value)

    record(0, res)
    t0 = time.perf_counter()
    bar = progress_bar(steps, "dynamic", quiet)
    for step in range(1, steps + 1):
        v += 0.5 * dt * acc
        du = dt * v
        u += du
        du_flat = du.ravel()
        power_old = float(np.dot(res.force.ravel()[driven_idx], du_flat[driven_idx]))
        work += volume * float(np.dot(body_vals, du_flat[body_idx]))
        res = field_(u)
        power_new = float(np.dot(res.force.ravel()[driven_idx], du_flat[driven_idx]))
        work -= 0.5 * volume * (power_old + power_new)
        dissipated += res.broken_energy
        broken_total += res.broken
        np.add(res.force, body, out=acc)
        acc *= free / rho
        v += 0.5 * dt * acc
        if step % history_every == 0 or step == steps:
            record(step, res)
            bar.update(step - bar.n)
        if snapshot_every and step % snapshot_every == 0:
            snapshots.append({"step": step, "time": step * dt, "u": u.copy(), "v": v.copy(),
                              "damage": damage(model.lattice, model.bonds)})
    bar.close()
    wall = time.perf_counter() - t0
    hist = {k: np.asarray(vals) for k, vals in history.items()}
    rate = field_.bond_updates * steps / wall if wall > 0 else float("nan")
    return DynamicResult(u=u, v=v, history=hist, steps=steps, dt=dt, wall_seconds=wall,
                         bond_updates_per_second=rate, snapshots=snapshots)
