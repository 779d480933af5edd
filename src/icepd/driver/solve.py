"""How the driver calls each solver for a case: :data:`SOLVE` maps ``solver.kind`` to a function.

The solvers (:mod:`icepd.solvers`) take plain arguments; these functions read
them from the case, add the observers, the checkpoints and the measures a run
reports, and hand back a :class:`Solved`.
"""

from __future__ import annotations

import contextlib
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from icepd.analysis.metrics import FractureObserver, energy_balance_error, fracture_measures
from icepd.analysis.strength import strength_of
from icepd.case import Case
from icepd.driver.resume import for_run
from icepd.model import Model
from icepd.solvers import solve_dynamic, solve_static
from icepd.solvers.checkpoint import Checkpointer
from icepd.solvers.explicit import check_time_step

if TYPE_CHECKING:  # the quasi-static solver (scipy.sparse) is imported by a quasi-static run only
    from icepd.solvers.quasistatic import QuasiStaticResult


@dataclass
class Solved:
    """A solver's outcome as the driver uses it.

    ``res``: the solver's result (``DynamicResult``, ``StaticResult`` or
    ``QuasiStaticResult``: ``u`` (2, NY, NX) m, ``wall_seconds``,
    ``bond_updates_per_second``); ``v`` (2, NY, NX) the final velocity (m/s;
    zero for statics); ``entries`` the summary's solver entries, in order;
    ``checkpointer`` the run's checkpoints (dynamic and quasi-static; None without a run directory).
    """

    res: object
    v: np.ndarray
    history: dict
    snapshots: list
    entries: dict
    checkpointer: Checkpointer | None = None


def dynamic_solver_options(case: Case, model: Model) -> dict:
    """The keyword arguments of :func:`~icepd.solvers.solve_dynamic` for a run of ``case``
    (its observers: a :class:`~icepd.analysis.metrics.FractureObserver`)."""
    s = case.solver
    return dict(
        dt=s.dt,
        steps=s.steps,
        linear=s.kinematics == "linear",
        breaking=case.breaking,
        history_every=s.history_every,
        snapshot_every=s.snapshot_every,
        observers=[FractureObserver(model)],
        precision=s.precision,
    )


#: fracture measures of :func:`~icepd.analysis.metrics.fracture_measures` that a quasi-static summary reports
FRACTURE_KEYS = (
    "broken_bonds",
    "broken_grain_boundary",
    "broken_interior",
    "intergranular_fraction",
    "gb_bond_share",
    "intergranular_ratio",
    "damaged_area_fraction",
)


def material_scales(case) -> dict:
    """For a softening bond law: ``tensile_strength`` f_t (Pa), ``characteristic_length`` Hillerborg's
    ``l_ch = E Gc / f_t^2`` (m) and ``specimen_depth`` D = ``plate.ly`` (m), the scales of a size-effect
    series (:mod:`icepd.analysis.size_effect`); empty for brittle bonds."""
    from icepd.core.softening import characteristic_length

    m = case.material
    if m.bond_law == "pmb":
        return {}
    return {
        "tensile_strength": m.tensile_strength,
        "characteristic_length": characteristic_length(m.E, m.Gc, m.tensile_strength),
        "specimen_depth": case.plate.ly,
    }


def run_case(case, model: Model, quiet: bool = True, checkpoint=None) -> tuple[QuasiStaticResult, dict]:
    """Solve ``case`` (``solver.kind = 'quasistatic'``) on ``model``: the result and the summary entries
    (solver counters, peak force, fracture work, strength, fracture measures); ``checkpoint`` a
    :class:`~icepd.solvers.checkpoint.Checkpointer` (or None) that writes the load steps' state and may
    hold the state to continue from."""
    from icepd.solvers.quasistatic import solve_quasistatic

    s = case.solver
    res = solve_quasistatic(
        model,
        load_steps=s.load_steps,
        break_band=s.break_band,
        max_solves=s.max_solves,
        stop_force_fraction=s.stop_force_fraction,
        breaking=case.breaking,
        snapshot_every=s.snapshot_every,
        cascade=s.cascade,
        teeth=s.teeth,
        quiet=quiet,
        checkpoint=checkpoint,
    )
    summary = dict(res.summary)
    summary.update(strength_of(case, summary["peak_force"], "xy".index(summary["control_component"]), res.history))
    summary.update(material_scales(case))
    measures = fracture_measures(model, res.history)
    summary.update({k: measures[k] for k in FRACTURE_KEYS})
    return res, summary


def solve_dynamic_case(
    case: Case, model: Model, *, quiet: bool, observers: Sequence = (), out: Path | None = None, resume: bool = False
) -> Solved:
    """Explicit dynamics with the fracture observer (and ``observers``), checkpoints beside ``out`` and
    SIGTERM / SIGINT handled (:mod:`icepd.solvers.checkpoint`); energy balance, fracture and contact
    measures."""
    s = case.solver
    check_time_step(model, s.dt)
    ckpt = for_run(out, case, resume=resume) if out is not None else None
    options = dynamic_solver_options(case, model)
    options["observers"] += list(observers)
    with signals(ckpt):
        res = solve_dynamic(model, **options, quiet=quiet, checkpoint=ckpt)
    entries = resumed_entries(ckpt)
    entries.update(
        steps=s.steps, dt=s.dt, final_time=s.steps * s.dt, energy_balance_error=energy_balance_error(res.history)
    )
    entries.update(fracture_measures(model, res.history))
    if model.contact is not None:
        from icepd.analysis.contact import contact_measures

        entries.update(contact_measures(model.contact, res.history, s.dt, s.history_every))
    return Solved(res, res.v, res.history, res.snapshots, entries, ckpt)


def solve_quasistatic_case(
    case: Case, model: Model, *, quiet: bool, out: Path | None = None, resume: bool = False, **_
) -> Solved:
    """The event-driven quasi-static solve (:func:`run_case`), with checkpoints beside ``out`` after load
    steps and SIGTERM / SIGINT handled as for dynamic runs."""
    ckpt = for_run(out, case, resume=resume) if out is not None else None
    with signals(ckpt):
        res, measures = run_case(case, model, quiet=quiet, checkpoint=ckpt)
    entries = resumed_entries(ckpt)
    entries.update(measures)
    return Solved(res, np.zeros_like(res.u), res.history, res.snapshots, entries, ckpt)


def signals(ckpt: Checkpointer | None):
    """SIGTERM / SIGINT stop the run with a checkpoint inside this block (nothing without a checkpointer)."""
    return ckpt.signals() if ckpt is not None else contextlib.nullcontext()


def resumed_entries(ckpt: Checkpointer | None) -> dict:
    """``resumed_from_step`` (the checkpoint's step) for a resumed run, first among the summary's entries."""
    return {"resumed_from_step": ckpt.state.step} if ckpt is not None and ckpt.state is not None else {}


def solve_static_case(case: Case, model: Model, *, quiet: bool, **_) -> Solved:
    """Adaptive dynamic relaxation to the static solution; converged, iterations, residual."""
    s = case.solver
    res = solve_static(
        model,
        linear=s.kinematics == "linear",
        tolerance=s.tolerance,
        max_iterations=s.max_iterations,
        check_every=s.check_every,
        quiet=quiet,
        precision=s.precision,
    )
    entries = dict(converged=res.converged, iterations=res.iterations, residual=res.residual, tolerance=s.tolerance)
    return Solved(res, np.zeros_like(res.u), res.history, [], entries)


#: ``solver.kind`` -> the function that solves a case of that kind
SOLVE = {"dynamic": solve_dynamic_case, "quasistatic": solve_quasistatic_case, "static": solve_static_case}
