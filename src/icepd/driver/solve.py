"""How the driver calls each solver for a case: the dynamic solver's options, the quasi-static run.

The solvers (:mod:`icepd.solvers`) take plain arguments; this module reads
them from the case and adds the observers and measures a run reports.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from icepd.analysis.metrics import FractureObserver, fracture_measures
from icepd.analysis.strength import strength_of
from icepd.case import Case
from icepd.model import Model

if TYPE_CHECKING:  # the quasi-static solver (scipy.sparse) is imported by a quasi-static run only
    from icepd.solvers.quasistatic import QuasiStaticResult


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


def run_case(case, model: Model, quiet: bool = True) -> tuple[QuasiStaticResult, dict]:
    """Solve ``case`` (``solver.kind = 'quasistatic'``) on ``model``: the result and the summary entries
    (solver counters, peak force, fracture work, strength, fracture measures)."""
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
        quiet=quiet,
    )
    summary = dict(res.summary)
    summary.update(strength_of(case, summary["peak_force"], "xy".index(summary["control_component"])))
    measures = fracture_measures(model, res.history)
    summary.update({k: measures[k] for k in FRACTURE_KEYS})
    return res, summary
