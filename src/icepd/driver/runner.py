"""Run a case end to end: model, solver, result, outputs."""

from __future__ import annotations

import contextlib
import time
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from icepd.analysis.metrics import energy_balance_error, fracture_measures
from icepd.case import Case, CaseError
from icepd.driver.background import figure_writer
from icepd.driver.resume import for_run
from icepd.driver.solve import dynamic_solver_options
from icepd.driver.solve import run_case as run_quasistatic
from icepd.driver.warm_up import finish_warm_up
from icepd.kernels.jit_time import jit_seconds, start_recording
from icepd.model import Model, build_model
from icepd.model.bonds import damage
from icepd.output.result import Result, node_arrays
from icepd.solvers import checkpoint, solve_dynamic, solve_static
from icepd.solvers.explicit import check_time_step


def info(case: Case, model: Model | None = None) -> dict:
    """Size of a case without running it: nodes, bonds, stable dt (s), memory (bytes)."""
    model = model or build_model(case)
    ny, nx = model.lattice.shape
    out = {
        "name": case.name,
        "kind": case.solver.kind,
        "nodes": model.nodes,
        "real_nodes": int(np.count_nonzero(model.lattice.real)),  # less the nodes inside cut-outs
        "grid": [ny, nx],
        "bonds": model.bonds.count,
        "bonds_per_interior_node": model.lattice.stencil.size,
        "dx": case.dx,
        "horizon": case.horizon,
        "dt_stable": model.stable_time_step(),
        "memory_bytes": model.memory_bytes(),
        "c1": model.constants["c1"],
        "calibration": model.constants["calibration"],
        "s0_interior": model.constants["s0_interior"],
        "s0_grain_boundary": model.constants["s0_grain_boundary"],
        "precrack_bonds_removed": int(np.count_nonzero(model.bonds.precrack_cut)) // 2,
    }
    if case.solver.kind == "dynamic":
        out["dt"] = case.solver.dt
        out["steps"] = case.solver.steps
    if model.polycrystal is not None:
        out["grains"] = model.polycrystal.count
        out.update(model.crystal_summary())
    if model.contact is not None:
        from icepd.model.contact import contact_info

        out.update(contact_info(model.contact))
    out["bond_classes"] = bond_classes(model)
    return out


def bond_classes(model: Model) -> list[dict]:
    """The bond class table: kind, constant c (N/m^6), critical stretch and number
    of bonds (pairs) of each class at t = 0.  ``s0 = inf`` marks no-fail bonds."""
    from icepd.model.bonds import KIND_NAMES

    b = model.bonds
    counts = np.bincount(b.initial_code.ravel(), minlength=len(b.c_table)) // 2
    return [
        {
            "code": i,
            "kind": KIND_NAMES[int(b.kind_table[i])],
            "c": float(b.c_table[i]),
            "s0": float(b.s0_table[i]),
            "bonds": int(counts[i]),
        }
        for i in range(1, len(b.c_table))
    ]


def run(
    case: Case,
    out: str | Path | None = None,
    *,
    quiet: bool = True,
    observers: Sequence = (),
    model: Model | None = None,
    figures: bool = True,
    resume: bool = False,
    background=None,
) -> Result:
    """Run ``case``; write a run directory to ``out`` when given.  Returns a :class:`Result`.

    A dynamic run with ``out`` writes checkpoints beside it (``solver.checkpoint_every``,
    ``solver.checkpoint_seconds``; :mod:`icepd.solvers.checkpoint`), and in the main thread
    SIGTERM / SIGINT stop it after the current step with a checkpoint, raising
    :class:`icepd.solvers.checkpoint.Interrupted`.  ``resume=True`` continues from the
    checkpoint of ``out`` (same case); the checkpoint is removed once ``out`` is written.
    ``background`` (an :class:`icepd.driver.process.BackgroundProcess`) draws the figures
    while the other files are written, and, given the ``"warm_up"`` job, compiles the
    node kernels on a cold cache while this process compiles the force kernel
    (:mod:`icepd.driver.warm_up`; the wait for it counts as ``compile_seconds``).

    The summary's ``compile_seconds`` is the wall time numba spent compiling
    kernels, or loading them from its cache, during this call and while
    building ``model`` when one is passed in; ``solver_seconds`` and
    ``bond_updates_per_second`` count the solver's own work only.
    """
    start_recording()
    t0 = time.perf_counter()
    # a model built by the caller: its build (and compile) time counts as this run's
    built_before = (
        (getattr(model, "build_seconds", 0.0), getattr(model, "build_compile_seconds", 0.0))
        if model is not None
        else (0.0, 0.0)
    )
    model = model or build_model(case)
    s = case.solver
    # a cold cache: the force kernel compiles here while the background process compiles the rest
    waited_for_compile = finish_warm_up(case, model, background)
    linear = s.kinematics == "linear"
    summary: dict = {
        "name": case.name,
        "kind": s.kind,
        "nodes": model.nodes,
        "bonds": model.bonds.count,
        "kinematics": s.kinematics,
    }
    ckpt = None
    if resume and (s.kind != "dynamic" or out is None):
        raise CaseError("resume: only dynamic runs with a run directory (out) have checkpoints")
    if s.kind == "dynamic":
        check_time_step(model, s.dt)
        ckpt = for_run(out, case, resume=resume) if out is not None else None
        options = dynamic_solver_options(case, model)
        options["observers"] += list(observers)
        with ckpt.signals() if ckpt is not None else contextlib.nullcontext():
            res = solve_dynamic(model, **options, quiet=quiet, checkpoint=ckpt)
        if ckpt is not None and ckpt.state is not None:
            summary["resumed_from_step"] = ckpt.state.step
        v, history, snapshots = res.v, res.history, res.snapshots
        summary.update(
            steps=s.steps, dt=s.dt, final_time=s.steps * s.dt, energy_balance_error=energy_balance_error(history)
        )
        summary.update(fracture_measures(model, history))
        if model.contact is not None:
            from icepd.analysis.contact import contact_measures

            summary.update(contact_measures(model.contact, history, s.dt, s.history_every))
    elif s.kind == "quasistatic":
        res, measures = run_quasistatic(case, model, quiet=quiet)
        v, history, snapshots = np.zeros_like(res.u), res.history, res.snapshots
        summary.update(measures)
    else:
        res = solve_static(
            model,
            linear=linear,
            tolerance=s.tolerance,
            max_iterations=s.max_iterations,
            check_every=s.check_every,
            quiet=quiet,
            precision=s.precision,
        )
        v, history, snapshots = np.zeros_like(res.u), res.history, []
        summary.update(converged=res.converged, iterations=res.iterations, residual=res.residual, tolerance=s.tolerance)
    solve_end = time.perf_counter()
    # the solver's loop began wall_seconds before it returned; compiles inside it are not solver work
    in_solver = jit_seconds(solve_end - res.wall_seconds, solve_end)
    work = max(res.wall_seconds - in_solver, 1e-12)
    summary["solver_seconds"] = work
    if getattr(res, "thread_steps", None):  # steps (iterations) run on each thread count
        summary["thread_steps"] = {str(n): c for n, c in sorted(res.thread_steps.items())}
    summary["bond_updates_per_second"] = res.bond_updates_per_second * res.wall_seconds / work
    summary["compile_seconds"] = built_before[1] + jit_seconds(t0, solve_end) + waited_for_compile
    lat = model.lattice
    iy, ix = np.nonzero(lat.exists)
    grain = node_arrays(model, model.grain) if model.polycrystal is not None else None
    if model.polycrystal is not None:
        summary["grains"] = model.polycrystal.count
    result = Result(
        case=case,
        model=model,
        kind=s.kind,
        x=node_arrays(model, np.stack(lat.coordinates)),
        u=node_arrays(model, res.u),
        v=node_arrays(model, v),
        damage=node_arrays(model, damage(lat, model.bonds)),
        region=node_arrays(model, lat.region).astype(np.int8),
        grid_index=np.column_stack([iy, ix]).astype(np.int32),
        grain=grain,
        history=history,
        summary=summary,
        snapshots=snapshots,
    )
    summary["wall_seconds"] = built_before[0] + time.perf_counter() - t0
    if out is not None:
        from icepd.output.run_dir import write_run  # h5py and meshio: only a run that writes

        draw = figures and case.output.figures
        write_run(Path(out), result, figures=figure_writer(background) if draw else None)
        if ckpt is not None:
            checkpoint.discard(out)
    return result
