"""Peridynamics against FEM on the same plate (paper Sects 5.1-5.3, Figs 4-10).

:func:`validate` runs a static case with :func:`icepd.run` and solves the
same plate with linear plane-stress FEM (:mod:`icepd.analysis.fem`), then compares
the displacements at the real PD nodes.

The FEM material is the PD model's material, element by element: each
element gets ``rotated_stiffness(reduced_stiffness(Q11, Q22, Q12, Q66),
theta)`` with ``Q66 = Q12`` (the constrained stiffness the two-family bond
model represents, ``model.constants``) and ``theta`` the **snapped** c-axis
angle (``model.grain_theta_snapped``) of the grain holding the element
centroid (``model.polycrystal.grain_of``).  The PD model uses snapped
angles, so the FEM must too or the comparison measures snapping, not the
bond model; for the validation cases (45 deg, +-45 deg) snapping changes
nothing.  With ``material.crystal = "fitted"`` the FEM material is the
Cauchy tensor the fitted bonds represent (Q12 = Q66 = (Q12 + 2 Q66)/3 of
the given Q) at the grains' exact angles.  An isotropic case gets the
isotropic Q of E with nu = 1/3.

Real ice (:func:`compare_real_ice`, on by default for ice cases): one more
FEM with the full, unconstrained Q of real ice (:func:`real_ice_q`; Gammon
et al. 1983 unless the fitted law is given Q12, Q66) at the grains' exact
angles, against which both crystal laws are measured, the case's own law
and the other one (solved again on the same grid and grains); reported as
``real_ice`` in ``validation.json``.

The default FEM mesh has one biquadratic element per PD cell (``h = dx``),
aligned with the cells, so each element centroid *is* a PD node: FEM and PD
see exactly the same pixelated grains.  A second solve at ``2 h`` gives the
reported mesh-refinement change.

Errors, per displacement component ``a`` over the real nodes::

    rel_l2        = ||u_a^PD - u_a^FEM|| / ||u_a^FEM||
    max_abs_error = max |u_a^PD - u_a^FEM|      (m)
    max_abs_fem   = max |u_a^FEM|               (m)

With ``cauchy_born=True`` the PD solution is also compared with
:func:`icepd.analysis.cauchy_born.solve_cauchy_born`: a total-Lagrangian FEM of the lattice's own local
energy ``W(F) = sum_k 1/4 c_k (|F n_k| - 1)^2 |xi_k| w_k V`` (the PD bond
energy of a homogeneous deformation), geometrically nonlinear for a
nonlinear case and linearised for a linear one.  At the paper's load
(~6 % strain) linear FEM misses the geometric nonlinearity that nonlinear PD
has; this reference does not (docs/validation.md).

The case must be a static case with a +y traction on the top edge, the
bottom edge clamped in both components by fixed virtual layers, nothing
else held or driven and no pre-cracks: that is the problem the FEM
reference solves.  Anything else raises :class:`icepd.case.CaseError`.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from icepd.analysis.cauchy_born import solve_cauchy_born
from icepd.case import Case, CaseError
from icepd.core import material
from icepd.figures.validation import plot_validation

__all__ = [
    "validate",
    "check_case",
    "fem_stiffness",
    "real_ice_q",
    "real_ice_stiffness",
    "compare_real_ice",
    "field_errors",
]


def check_case(case: Case) -> float:
    """Check that ``case`` is the problem the FEM reference solves; return the traction P (Pa).

    Raises :class:`CaseError` naming what does not fit.
    """
    if case.solver.kind != "static":
        raise CaseError(f"solver.kind: validation against FEM needs a static case, got {case.solver.kind!r}")
    if case.precrack:
        raise CaseError("precrack: validation against FEM needs an uncracked plate; remove the [[precrack]] entries")
    if case.cutout:
        raise CaseError("cutout: validation against FEM solves the full rectangle; remove the [[cutout]] entries")
    if case.plate.shape != "rectangle":
        raise CaseError(f"plate.shape: validation against FEM solves the full rectangle, got '{case.plate.shape}'")
    tractions = [bc for bc in case.bc if bc.type == "traction"]
    if len(tractions) != 1 or tractions[0].edge != "top" or tractions[0].component != "y":
        raise CaseError("bc: validation against FEM needs exactly one traction, on edge 'top' with component 'y'")
    clamp = [bc for bc in case.bc if bc.type == "fixed" and bc.edge == "bottom"]
    if len(clamp) != 1 or set(clamp[0].components) != {"x", "y"}:
        raise CaseError(
            "bc: validation against FEM needs the bottom edge clamped: "
            "[[bc]] type = 'fixed', edge = 'bottom', components = ['x', 'y']"
        )
    others = [f"{bc.type} on {bc.edge or bc.at}" for bc in case.bc if bc not in tractions and bc not in clamp]
    if others:
        raise CaseError(
            f"bc: validation against FEM allows only the top traction and the clamped bottom; "
            f"remove {', '.join(others)}"
        )
    return float(tractions[0].value)


def fem_stiffness(model):
    """``stiffness_at(points) -> (M, 3, 3)`` global plane-stress Q (Pa) of the PD model's material.

    Ice: the grain of each point from ``model.polycrystal.grain_of``, its
    angle ``model.grain_theta_snapped`` (snapped for the paper law, exact for
    the fitted law), and the Q the bonds represent, with Q66 = Q12, from
    ``model.constants``.  Isotropic: Q of E with nu = 1/3 (then Q66 = Q12 too).
    """
    k = model.constants
    q = material.reduced_stiffness(k["q11"], k["q22"], k["q12"], k["q12"])
    if model.polycrystal is None:
        return lambda points: np.broadcast_to(q, (len(points), 3, 3))
    return grain_stiffness(model.polycrystal, q, model.grain_theta_snapped)


def grain_stiffness(polycrystal, q: np.ndarray, theta: np.ndarray):
    """``stiffness_at`` for the crystal-frame Voigt ``q`` (3, 3) rotated per grain to ``theta`` (G,) rad."""
    per_grain = np.array([material.rotated_stiffness(q, t) for t in theta])
    return lambda points: per_grain[polycrystal.grain_of(points)]


def real_ice_q(case: Case) -> tuple[float, float, float, float]:
    """The full, unconstrained crystal-frame ``(Q11, Q22, Q12, Q66)`` (Pa) of real ice for ``case``.

    ``material.q11``/``q22`` of the case; Q12 and Q66 as given for the fitted
    law, else from Gammon et al. (1983) (:func:`icepd.core.material.gammon_q`).
    The paper law's own Q12 = Q66 = Q22/3 is a constraint of its bonds, not
    the material, so it never enters this reference.
    """
    m = case.material
    _, _, g12, g66 = material.gammon_q()
    fitted = m.crystal == "fitted"
    return (
        m.q11,
        m.q22,
        m.q12 if fitted and m.q12 is not None else g12,
        m.q66 if fitted and m.q66 is not None else g66,
    )


def real_ice_stiffness(model):
    """``stiffness_at`` of real ice: :func:`real_ice_q`, rotated to each grain's exact angle."""
    return grain_stiffness(
        model.polycrystal, material.reduced_stiffness(*real_ice_q(model.case)), model.polycrystal.theta
    )


def field_errors(u_pd: np.ndarray, u_fem: np.ndarray) -> dict:
    """Per-component errors of (N, 2) displacement arrays (m): rel_l2, max_abs_error, max_abs_fem."""
    out = {}
    for a, name in enumerate(("u_x", "u_y")):
        diff = u_pd[:, a] - u_fem[:, a]
        norm = float(np.linalg.norm(u_fem[:, a]))
        out[name] = {
            "rel_l2": float(np.linalg.norm(diff) / norm) if norm > 0 else float("inf"),
            "max_abs_error": float(np.max(np.abs(diff))) if len(diff) else 0.0,
            "max_abs_fem": float(np.max(np.abs(u_fem[:, a]))) if len(diff) else 0.0,
        }
    return out


def _solve_fem(case: Case, stiffness_at, traction: float, mesh_size: float):
    from icepd.analysis.fem import solve_plate

    return solve_plate(
        case.plate.lx, case.plate.ly, stiffness_at, traction, bottom="clamped", mesh_size=mesh_size, element="quad2"
    )


def other_law_case(case: Case) -> Case:
    """``case`` with the other crystal law (paper <-> fitted), Q12/Q66 left at their defaults."""
    from icepd.case import case_from_dict

    data = case.to_dict()
    data["material"]["crystal"] = "paper" if case.material.crystal == "fitted" else "fitted"
    for key in ("q12", "q66"):
        data["material"].pop(key, None)
    return case_from_dict(data, source=case.source)


def compare_real_ice(
    case: Case,
    model,
    x: np.ndarray,
    u_pd: np.ndarray,
    u_fem: np.ndarray,
    traction: float,
    mesh_size: float,
    inner: np.ndarray,
    *,
    other_law: bool = True,
    other_fem: bool = False,
    quiet: bool = True,
) -> dict:
    """Both crystal laws against one FEM of real ice (:func:`real_ice_stiffness`, exact angles).

    ``x`` (N, 2) real PD nodes (m), ``u_pd`` this case's PD and ``u_fem`` its
    represented-material FEM displacements there (m), ``inner`` (N,) the
    away-from-edges mask.  With ``other_law`` the case is also solved with
    the other crystal law (same grid and grains); with ``other_fem`` also the
    FEM of the material the other law represents (``other_represented_vs_real``,
    one more FEM solve).  Returns
    ``{"q": real Q, "seconds", "laws": {law: errors + away_from_edges},
    "represented_vs_real": errors of the represented-material FEM}``; the
    last is the material's own gap (for the fitted law: the Cauchy relation;
    for the paper law: Q12 = Q66 = Q22/3 and snapping).
    """
    from icepd.driver.runner import run
    from icepd.model import build_model

    t0 = time.perf_counter()
    u_real = _solve_fem(case, real_ice_stiffness(model), traction, mesh_size).sample(x)
    report = {
        "q": list(real_ice_q(case)),
        "fem_seconds": time.perf_counter() - t0,
        "laws": {},
        "represented_vs_real": field_errors(u_fem, u_real),
    }
    solutions = {case.material.crystal: u_pd}
    try:
        other = other_law_case(case) if other_law else None
    except CaseError as exc:  # e.g. Q11 < Q22, which only the fitted law accepts
        other, report["other_law_skipped"] = None, str(exc)
    if other is not None:
        result = run(other, out=None, quiet=quiet, model=build_model(other), figures=False)
        solutions[other.material.crystal] = result.u[result.real]
        report["other_law_pd"] = {k: result.summary[k] for k in ("converged", "iterations", "solver_seconds")}
        if other_fem:
            u_other = _solve_fem(other, fem_stiffness(result.model), traction, mesh_size).sample(x)
            report["other_represented_vs_real"] = field_errors(u_other, u_real)
    for law, u in solutions.items():
        report["laws"][law] = {**field_errors(u, u_real), "away_from_edges": field_errors(u[inner], u_real[inner])}
    return report


def validate(
    case: Case,
    out: str | Path | None,
    quiet: bool = True,
    *,
    fem_mesh_size: float | None = None,
    refinement: bool = True,
    figures: bool = True,
    cauchy_born: bool = False,
    real_ice: bool = True,
    other_fem: bool = False,
) -> dict:
    """Compare the PD solution of ``case`` with FEM; write ``validation.json`` and figures to ``out``.

    ``fem_mesh_size``: FEM element size h (m), default the PD grid spacing
    (one element per PD cell).  ``refinement``: also solve at 2h and report
    the change.  ``cauchy_born``: also compare with :func:`solve_cauchy_born`, the
    geometrically nonlinear FEM of the lattice's local continuum (linearised for a
    linear case), reported as ``cauchy_born_fem``.  ``real_ice`` (ice cases): also
    solve an FEM of real ice (full Q, exact angles) and compare both crystal laws
    with it (:func:`compare_real_ice`, reported as ``real_ice``; one more FEM solve
    and one more PD solve; ``other_fem``: and the other law's represented-material
    FEM).  Returns the report written to ``validation.json``::

        {"u_x": {"rel_l2", "max_abs_error", "max_abs_fem"}, "u_y": {...},
         "nodes": real nodes compared, "kinematics": "linear" | "nonlinear",
         "away_from_edges": same errors over nodes farther than 3 delta from
             the free and loaded edges (left, right, top),
         "pd": ADR iterations, residual, ..., "fem": mesh, refinement, ...}
    """
    from icepd.driver.runner import run
    from icepd.model import build_model

    traction = check_case(case)
    model = build_model(case)
    result = run(case, out=None, quiet=quiet, model=model, figures=False)
    real = result.real
    x, u_pd = result.x[real], result.u[real]
    gi = result.grid_index[real] - result.grid_index[real].min(axis=0)  # (iy, ix) in the real plate

    stiffness_at = fem_stiffness(model)
    h = float(fem_mesh_size) if fem_mesh_size is not None else case.dx
    t0 = time.perf_counter()
    sol = _solve_fem(case, stiffness_at, traction, h)
    u_fem = sol.sample(x)
    fem_seconds = time.perf_counter() - t0

    report: dict = field_errors(u_pd, u_fem)
    report["nodes"] = int(real.sum())
    report["kinematics"] = case.solver.kinematics
    p = case.plate
    margin = 3.0 * case.horizon
    inner = (x[:, 0] > margin) & (x[:, 0] < p.lx - margin) & (x[:, 1] < p.ly - margin)
    report["away_from_edges"] = {
        "margin_m": margin,
        "nodes": int(inner.sum()),
        **field_errors(u_pd[inner], u_fem[inner]),
    }
    s = result.summary
    report["pd"] = {
        "converged": s["converged"],
        "iterations": s["iterations"],
        "residual": s["residual"],
        "tolerance": s["tolerance"],
        "solver_seconds": s["solver_seconds"],
        "dx": case.dx,
        "horizon": case.horizon,
        "grid": [case.grid.nx, case.grid.ny],
        "c1": model.constants["c1"],
        "calibration": model.constants["calibration"],
    }
    fem: dict = {
        "element": "quad2",
        "bottom": "clamped",
        "mesh_size": sol.mesh_size,
        "n_elements": sol.n_elements,
        "traction": traction,
        "seconds": fem_seconds,
        "q": {k: model.constants[k] for k in ("q11", "q22", "q12")} | {"q66": model.constants["q12"]},
    }
    if refinement:
        coarse = _solve_fem(case, stiffness_at, traction, 2.0 * h)
        u_coarse = coarse.sample(x)
        fem["refinement"] = {
            "coarse_mesh_size": coarse.mesh_size,
            "u_x": float(np.linalg.norm(u_coarse[:, 0] - u_fem[:, 0]) / np.linalg.norm(u_fem[:, 0])),
            "u_y": float(np.linalg.norm(u_coarse[:, 1] - u_fem[:, 1]) / np.linalg.norm(u_fem[:, 1])),
            "note": "||u(2h) - u(h)|| / ||u(h)|| at the PD nodes",
        }
    report["fem"] = fem
    if real_ice and model.polycrystal is not None:
        report["real_ice"] = compare_real_ice(
            case, model, x, u_pd, u_fem, traction, h, inner, other_fem=other_fem, quiet=quiet
        )
    u_cb = None
    if cauchy_born:
        t0 = time.perf_counter()
        linearised = case.solver.kinematics == "linear"
        cb, iterations, residual = solve_cauchy_born(model, traction, h, linearised=linearised)
        u_cb = cb.sample(x)
        report["cauchy_born_fem"] = {
            "linearised": linearised,
            "newton_iterations": iterations,
            "residual": residual,
            "seconds": time.perf_counter() - t0,
            **field_errors(u_pd, u_cb),
            "away_from_edges": field_errors(u_pd[inner], u_cb[inner]),
            "vs_linear_fem": field_errors(u_cb, u_fem),
        }
    if model.polycrystal is not None:
        theta = model.polycrystal.theta
        snapped = model.grain_theta_snapped
        diff = np.abs(np.mod(theta - snapped + np.pi / 2, np.pi) - np.pi / 2)
        report["grains"] = {
            "count": model.polycrystal.count,
            **model.crystal_summary(),
            "theta_deg": np.degrees(theta).tolist(),
            "theta_snapped_deg": np.degrees(snapped).tolist(),
            "max_snap_deg": float(np.degrees(diff.max())),
        }
    report["wall_seconds"] = s["wall_seconds"] + fem_seconds

    if out is not None:
        from icepd.output.run_dir import atomic_directory, write_json

        def build(tmp: Path):
            (tmp / "case.toml").write_text(case.to_toml())
            extra = {"u_cauchy_born": u_cb} if u_cb is not None else {}
            np.savez_compressed(tmp / "fields.npz", x=x, u_pd=u_pd, u_fem=u_fem, grid_index=gi, **extra)
            if figures:
                files = plot_validation(model, x, gi, u_pd, u_fem, sol, tmp, report, cb if u_cb is not None else None)
                report["figures"] = [f.name for f in files]
            write_json(tmp / "validation.json", report)

        atomic_directory(Path(out), build)
    return report
