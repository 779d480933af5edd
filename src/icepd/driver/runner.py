"""Run a case end to end: model, solver, result, outputs."""

from __future__ import annotations

import time
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from icepd.case import Case, CaseError
from icepd.driver.background import figure_writer, start_for_run
from icepd.driver.solve import SOLVE
from icepd.driver.warm_up import finish_warm_up
from icepd.kernels.jit_time import jit_seconds, start_recording
from icepd.model import Model, build_model
from icepd.model.bonds import damage
from icepd.output.result import Result, node_arrays
from icepd.solvers import checkpoint

#: the solver kinds whose runs write checkpoints and resume (``solver.kind``)
CHECKPOINTED = ("dynamic", "quasistatic")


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
    if "surface_factor_max" in model.constants:  # grid.surface_correction
        out["surface_factor_max"] = model.constants["surface_factor_max"]
    if case.solver.kind == "dynamic":
        out["dt"] = case.solver.dt
        out["steps"] = case.solver.steps
    if model.polycrystal is not None:
        out["grains"] = model.polycrystal.count
        out.update(model.crystal_summary())
    if model.contact is not None:
        from icepd.model.contact import contact_info

        out.update(contact_info(model.contact))
    if model.sheet is not None:  # the far-field layer as resolved (defaults from the wave speed)
        from icepd.model.sheet import sheet_info

        out.update(sheet_info(model.sheet))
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
        for i in range(1, b.classes)  # without the crushed twins (BondSet.crush_instead)
    ]


#: ``run(background=AUTO)``: the run starts its own background process where it helps
AUTO = "auto"


def run(
    case: Case,
    out: str | Path | None = None,
    *,
    quiet: bool = True,
    observers: Sequence = (),
    model: Model | None = None,
    figures: bool = True,
    resume: bool = False,
    background=AUTO,
) -> Result:
    """Run ``case``; write a run directory to ``out`` when given.  Returns a :class:`Result`.

    A dynamic or quasi-static run with ``out`` writes checkpoints beside it (``solver.checkpoint_every``,
    ``solver.checkpoint_seconds``; :mod:`icepd.solvers.checkpoint`), and in the main thread
    SIGTERM / SIGINT stop it after the current (time or load) step with a checkpoint, raising
    :class:`icepd.solvers.checkpoint.Interrupted`.  ``resume=True`` continues from the
    checkpoint of ``out`` (same case); the checkpoint is removed once ``out`` is written.
    ``background`` (an :class:`icepd.driver.process.BackgroundProcess`) draws the figures
    while the other files are written, and, given the ``"warm_up"`` job, compiles the
    node kernels on a cold cache while this process compiles the force kernel
    (:mod:`icepd.driver.warm_up`; the wait for it counts as ``compile_seconds``).  By
    default (:data:`AUTO`, ``icepd.run()`` from Python) the run starts one itself when it
    has figures to draw or a cold cache to warm up (:func:`icepd.driver.background.start_for_run`)
    and closes it before it returns; ``background=None``: none.

    The summary's ``compile_seconds`` is the wall time numba spent compiling
    kernels, or loading them from its cache, during this call and while
    building ``model`` when one is passed in; ``solver_seconds`` and
    ``bond_updates_per_second`` count the solver's own work only.
    """
    start_recording()
    t0 = time.perf_counter()
    own = None
    if background is AUTO:  # before the model build: the process imports and compiles meanwhile
        background = own = start_for_run(case, out is not None and figures and case.output.figures)
    try:
        return _run(case, out, quiet, observers, model, figures, resume, background, t0)
    finally:
        if own is not None:
            own.close()


def _run(case, out, quiet, observers, model, figures, resume, background, t0) -> Result:
    """:func:`run`'s work, ``t0`` its start (``time.perf_counter``)."""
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
    if resume and (s.kind not in CHECKPOINTED or out is None):
        raise CaseError(f"resume: only {' and '.join(CHECKPOINTED)} runs with a run directory (out) have checkpoints")
    solved = SOLVE[s.kind](case, model, quiet=quiet, observers=observers, out=out, resume=resume)
    summary: dict = {
        "name": case.name,
        "kind": s.kind,
        "nodes": model.nodes,
        "bonds": model.bonds.count,
        "kinematics": s.kinematics,
        **solved.entries,
    }
    solve_end = time.perf_counter()
    summary.update(timing_entries(solved.res, solve_end))
    summary["compile_seconds"] = built_before[1] + jit_seconds(t0, solve_end) + waited_for_compile
    result = make_result(case, model, solved, summary)
    summary["wall_seconds"] = built_before[0] + time.perf_counter() - t0
    if out is not None:
        from icepd.output.run_dir import write_run  # h5py and meshio: only a run that writes

        draw = figures and case.output.figures
        write_run(Path(out), result, figures=figure_writer(background) if draw else None)
        if solved.checkpointer is not None:
            checkpoint.discard(out)
    return result


def timing_entries(res, solve_end: float) -> dict:
    """``solver_seconds`` (the solver's own work: its loop's wall time less the compiles inside it, s),
    ``thread_steps`` (steps or iterations run on each thread count) and ``bond_updates_per_second``."""
    # the solver's loop began wall_seconds before it returned; compiles inside it are not solver work
    in_solver = jit_seconds(solve_end - res.wall_seconds, solve_end)
    work = max(res.wall_seconds - in_solver, 1e-12)
    out: dict = {"solver_seconds": work}
    if getattr(res, "thread_steps", None):
        out["thread_steps"] = {str(n): c for n, c in sorted(res.thread_steps.items())}
    out["bond_updates_per_second"] = res.bond_updates_per_second * res.wall_seconds / work
    return out


def make_result(case: Case, model: Model, solved, summary: dict) -> Result:
    """The :class:`Result` of a solve: node arrays (N, 2) / (N,) over the existing nodes, in SI units."""
    lat = model.lattice
    iy, ix = np.nonzero(lat.exists)
    grain = node_arrays(model, model.grain) if model.polycrystal is not None else None
    if model.polycrystal is not None:
        summary["grains"] = model.polycrystal.count
    return Result(
        case=case,
        model=model,
        kind=case.solver.kind,
        x=node_arrays(model, np.stack(lat.coordinates)),
        u=node_arrays(model, solved.res.u),
        v=node_arrays(model, solved.v),
        damage=node_arrays(model, damage(lat, model.bonds)),
        region=node_arrays(model, lat.region).astype(np.int8),
        grid_index=np.column_stack([iy, ix]).astype(np.int32),
        grain=grain,
        history=solved.history,
        summary=summary,
        snapshots=solved.snapshots,
    )
