"""Peridynamics against FEM on the same plate (paper Sects 5.1-5.3, Figs 4-10).

:func:`validate` runs a static case with :func:`icepd.run` and solves the
same plate with linear plane-stress FEM (:mod:`icepd.fem`), then compares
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
:func:`solve_cauchy_born`: a total-Lagrangian FEM of the lattice's own local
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

from . import material
from .case import Case, CaseError

__all__ = ["validate", "check_case", "fem_stiffness", "real_ice_q", "real_ice_stiffness", "compare_real_ice",
           "field_errors", "solve_cauchy_born"]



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
    tractions = [bc for bc in case.bc if bc.type == "traction"]
    if len(tractions) != 1 or tractions[0].edge != "top" or tractions[0].component != "y":
        raise CaseError("bc: validation against FEM needs exactly one traction, on edge 'top' with component 'y'")
    clamp = [bc for bc in case.bc if bc.type == "fixed" and bc.edge == "bottom"]
    if len(clamp) != 1 or set(clamp[0].components) != {"x", "y"}:
        raise CaseError("bc: validation against FEM needs the bottom edge clamped: "
                        "[[bc]] type = 'fixed', edge = 'bottom', components = ['x', 'y']")
    others = [f"{bc.type} on {bc.edge or bc.at}" for bc in case.bc if bc not in tractions and bc not in clamp]
    if others:
        raise CaseError(f"bc: validation against FEM allows only the top traction and the clamped bottom; "
                        f"remove {', '.join(others)}")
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
    law, else from Gammon et al. (1983) (:func:`icepd.material.gammon_q`).
    The paper law's own Q12 = Q66 = Q22/3 is a constraint of its bonds, not
    the material, so it never enters this reference.
    """
    m = case.material
    _, _, g12, g66 = material.gammon_q()
    fitted = m.crystal == "fitted"
    return (m.q11, m.q22, m.q12 if fitted and m.q12 is not None else g12,
            m.q66 if fitted and m.q66 is not None else g66)


def real_ice_stiffness(model):
    """``stiffness_at`` of real ice: :func:`real_ice_q`, rotated to each grain's exact angle."""
    return grain_stiffness(model.polycrystal, material.reduced_stiffness(*real_ice_q(model.case)),
                           model.polycrystal.theta)


def field_errors(u_pd: np.ndarray, u_fem: np.ndarray) -> dict:
    """Per-component errors of (N, 2) displacement arrays (m): rel_l2, max_abs_error, max_abs_fem."""
    out = {}
    for a, name in enumerate(("u_x", "u_y")):
        diff = u_pd[:, a] - u_fem[:, a]
        norm = float(np.linalg.norm(u_fem[:, a]))
        out[name] = {"rel_l2": float(np.linalg.norm(diff) / norm) if norm > 0 else float("inf"),
                     "max_abs_error": float(np.max(np.abs(diff))) if len(diff) else 0.0,
                     "max_abs_fem": float(np.max(np.abs(u_fem[:, a]))) if len(diff) else 0.0}
    return out


def _solve_fem(case: Case, stiffness_at, traction: float, mesh_size: float):
    from .fem import solve_plate

    return solve_plate(case.plate.lx, case.plate.ly, stiffness_at, traction, bottom="clamped",
                       mesh_size=mesh_size, element="quad2")


def lattice_bond_weights(model) -> np.ndarray:
    """(G, K) ``A_gk = 1/4 c_k |xi_k| w_k V`` of an interior node of each grain (J/m^3 per stretch^2).

    The local (Cauchy-Born) energy density of the PD lattice is
    ``W(F) = sum_k A_k (|F n_k| - 1)^2`` with the model's own bond constants:
    c1 for every offset plus c2 along the grain's snapped c-axis (Eq 9), or
    the fitted law's constants.  An isotropic model has one row.
    """
    from .bonds import direction_index

    lat, st = model.lattice, model.lattice.stencil
    c1 = model.constants["c1"]
    if "c_by_grain_direction" in model.constants:  # fitted law: grain g's constant per direction
        c = model.constants["c_by_grain_direction"][:, direction_index(lat)]
    elif model.polycrystal is None:
        c = np.full((1, st.size), c1)
    else:
        c2 = np.asarray(model.constants["c2_by_direction"])
        dirs = direction_index(lat)
        c = c1 + np.where(dirs[None, :] == model.grain_direction[:, None], c2[dirs][None, :], 0.0)
    return 0.25 * c * (st.length * st.weight * lat.volume)[None, :]


def solve_cauchy_born(model, traction: float, mesh_size: float, *, linearised: bool = False,
                      tolerance: float = 1e-10, max_iterations: int = 30):
    """Geometrically nonlinear FEM of the PD lattice's own local continuum (Cauchy-Born rule).

    Energy density ``W(F) = sum_k A_k (|F n_k| - 1)^2`` (:func:`lattice_bond_weights`), i.e. the
    exact-stretch bond energy of a homogeneous deformation ``F``; first Piola stress
    ``P = sum_k 2 A_k s_k m_k (x) n_k`` with ``m_k = F n_k / |F n_k|``.  Same plate, clamped
    bottom and dead traction on the top as the linear reference; total Lagrangian, Newton.
    Its linearisation at ``F = I`` is the lattice's small-strain stiffness, which differs
    from Q by the lattice's small anisotropy (tests/test_crystal.py (a)).
    ``linearised=True`` stops after the first Newton step (the linear solution).
    Returns ``(FemSolution, newton_iterations, residual)`` (residual ``||R|| / ||f||`` over the
    free dofs, None when linearised).
    """
    from skfem import (Basis, BilinearForm, ElementQuad2, ElementVector, FacetBasis, LinearForm, MeshQuad,
                       condense, solve, solver_direct_scipy)

    from .fem.reference import FemSolution

    p = model.case.plate
    lx, ly = p.lx, p.ly
    nx, ny = max(1, int(np.ceil(lx / mesh_size - 1e-9))), max(1, int(np.ceil(ly / mesh_size - 1e-9)))
    mesh = MeshQuad.init_tensor(np.linspace(0.0, lx, nx + 1), np.linspace(0.0, ly, ny + 1))
    basis = Basis(mesh, ElementVector(ElementQuad2()))
    centroids = mesh.p[:, mesh.t].mean(axis=1).T
    weights = lattice_bond_weights(model)
    grain = model.polycrystal.grain_of(centroids) if model.polycrystal is not None else np.zeros(len(centroids), int)
    st = model.lattice.stencil
    n = np.stack([st.di, st.dj]).astype(float) / st.length * model.lattice.dx  # (2, K) unit bond directions
    a_elem = weights[grain].T  # (K, nelems)

    def stress_and_tangent(u):
        g = np.asarray(basis.interpolate(u).grad)  # (2, 2, nelems, nqp): du_i / dX_J
        f = g + np.eye(2)[:, :, None, None]
        p_ = np.zeros_like(f)
        c_ = np.zeros((2, 2) + f.shape)
        eye = np.eye(2)
        for k in range(st.size):
            nk = n[:, k]
            fn = np.einsum("iJeq,J->ieq", f, nk)
            length = np.sqrt(fn[0] ** 2 + fn[1] ** 2)
            m = fn / length
            s = length - 1.0
            a = 2.0 * a_elem[k][:, None]
            p_ += a * s * np.einsum("ieq,J->iJeq", m, nk)
            nn = np.outer(nk, nk)
            projector = eye[:, :, None, None] - m[:, None] * m[None, :]  # (I - m m), (2, 2, nelems, nqp)
            c_ += a * (np.einsum("ieq,J,keq,L->iJkLeq", m, nk, m, nk)
                       + (s / length) * np.einsum("ikeq,JL->iJkLeq", projector, nn))
        return p_, c_

    @LinearForm
    def internal(v, w):
        pk = np.asarray(w["P"])
        return sum(pk[i, j] * v.grad[i, j] for i in range(2) for j in range(2))

    @BilinearForm
    def tangent(du, v, w):
        ck = np.asarray(w["C"])
        return sum(ck[i, j, k, m] * du.grad[k, m] * v.grad[i, j]
                   for i in range(2) for j in range(2) for k in range(2) for m in range(2))

    @LinearForm
    def load(v, w):
        return float(traction) * v[1]

    tol = 1e-9 * max(lx, ly)
    top = FacetBasis(mesh, basis.elem, facets=mesh.facets_satisfying(lambda x: x[1] > ly - tol))
    f_ext = load.assemble(top)
    fixed = basis.get_dofs(lambda x: x[1] < tol).all()
    free = np.setdiff1d(np.arange(basis.N), fixed)
    u = np.zeros(basis.N)
    f_norm = float(np.linalg.norm(f_ext[free]))
    residual, it = float("inf"), 0
    for it in range(1, max_iterations + 1):
        p_, c_ = stress_and_tangent(u)
        r = internal.assemble(basis, P=p_) - f_ext
        residual = float(np.linalg.norm(r[free])) / f_norm
        if residual < tolerance:
            it -= 1
            break
        k_t = tangent.assemble(basis, C=c_)
        du = solve(*condense(k_t, -r, D=fixed), solver=solver_direct_scipy(permc_spec="MMD_AT_PLUS_A"))
        u += du
        if linearised:
            residual = None  # not evaluated: the linear solution of the tangent at F = I
            break
    return FemSolution.on_grid(basis, u, lx, ly, nx, ny), it, residual


def other_law_case(case: Case) -> Case:
    """``case`` with the other crystal law (paper <-> fitted), Q12/Q66 left at their defaults."""
    from .case import case_from_dict

    data = case.to_dict()
    data["material"]["crystal"] = "paper" if case.material.crystal == "fitted" else "fitted"
    for key in ("q12", "q66"):
        data["material"].pop(key, None)
    return case_from_dict(data, source=case.source)


def compare_real_ice(case: Case, model, x: np.ndarray, u_pd: np.ndarray, u_fem: np.ndarray, traction: float,
                     mesh_size: float, inner: np.ndarray, *, other_law: bool = True, other_fem: bool = False,
                     quiet: bool = True) -> dict:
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
    from .model import build_model
    from .runner import run

    t0 = time.perf_counter()
    u_real = _solve_fem(case, real_ice_stiffness(model), traction, mesh_size).sample(x)
    report = {"q": list(real_ice_q(case)), "fem_seconds": time.perf_counter() - t0, "laws": {},
              "represented_vs_real": field_errors(u_fem, u_real)}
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


def validate(case: Case, out: str | Path | None, quiet: bool = True, *, fem_mesh_size: float | None = None,
             refinement: bool = True, figures: bool = True, cauchy_born: bool = False,
             real_ice: bool = True, other_fem: bool = False) -> dict:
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
    from .model import build_model
    from .runner import run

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
    report["away_from_edges"] = {"margin_m": margin, "nodes": int(inner.sum()),
                                 **field_errors(u_pd[inner], u_fem[inner])}
    s = result.summary
    report["pd"] = {"converged": s["converged"], "iterations": s["iterations"], "residual": s["residual"],
                    "tolerance": s["tolerance"], "solver_seconds": s["solver_seconds"],
                    "dx": case.dx, "horizon": case.horizon, "grid": [case.grid.nx, case.grid.ny],
                    "c1": model.constants["c1"], "calibration": model.constants["calibration"]}
    fem: dict = {"element": "quad2", "bottom": "clamped", "mesh_size": sol.mesh_size,
                 "n_elements": sol.n_elements, "traction": traction, "seconds": fem_seconds,
                 "q": {k: model.constants[k] for k in ("q11", "q22", "q12")} | {"q66": model.constants["q12"]}}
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
        report["real_ice"] = compare_real_ice(case, model, x, u_pd, u_fem, traction, h, inner, other_fem=other_fem,
                                              quiet=quiet)
    u_cb = None
    if cauchy_born:
        t0 = time.perf_counter()
        linearised = case.solver.kinematics == "linear"
        cb, iterations, residual = solve_cauchy_born(model, traction, h, linearised=linearised)
        u_cb = cb.sample(x)
        report["cauchy_born_fem"] = {"linearised": linearised, "newton_iterations": iterations,
                                     "residual": residual, "seconds": time.perf_counter() - t0,
                                     **field_errors(u_pd, u_cb),
                                     "away_from_edges": field_errors(u_pd[inner], u_cb[inner]),
                                     "vs_linear_fem": field_errors(u_cb, u_fem)}
    if model.polycrystal is not None:
        theta = model.polycrystal.theta
        snapped = model.grain_theta_snapped
        diff = np.abs(np.mod(theta - snapped + np.pi / 2, np.pi) - np.pi / 2)
        report["grains"] = {"count": model.polycrystal.count, **model.crystal_summary(),
                            "theta_deg": np.degrees(theta).tolist(),
                            "theta_snapped_deg": np.degrees(snapped).tolist(),
                            "max_snap_deg": float(np.degrees(diff.max()))}
    report["wall_seconds"] = s["wall_seconds"] + fem_seconds

    if out is not None:
        from .io import atomic_directory, write_json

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


# --------------------------------------------------------------------------- figures


def plot_validation(model, x, gi, u_pd, u_fem, sol, out: Path, report: dict, cb=None) -> list[Path]:
    """Maps (PD | FEM | PD - FEM) of u_x and u_y, and centre-line profiles (with the
    Cauchy-Born FEM solution ``cb`` when given); returns the PNG paths."""
    from .plot import _plt, draw_field, draw_segments

    plt = _plt()
    case = model.case
    p = case.plate
    segments = model.polycrystal.boundary_segments(p.lx, p.ly) if model.polycrystal is not None else None
    kin = case.solver.kinematics
    paths = []
    for a, name in enumerate(("u_x", "u_y")):
        pd, fe = u_pd[:, a] * 1e6, u_fem[:, a] * 1e6
        lo, hi = float(min(pd.min(), fe.min())), float(max(pd.max(), fe.max()))
        d = pd - fe
        dm = float(np.abs(d).max()) or 1.0
        wide = p.lx > 1.5 * p.ly
        fig, axes = plt.subplots(1, 3, figsize=(16, 4.2) if wide else (15, 4.6), constrained_layout=True)
        cmap = "RdBu_r" if a == 0 else "viridis"
        draw_field(axes[0], x, gi, pd, f"PD {name} (µm), {kin}", cmap=cmap, vmin=lo, vmax=hi, label="µm")
        draw_field(axes[1], x, gi, fe, f"FEM {name} (µm)", cmap=cmap, vmin=lo, vmax=hi, label="µm")
        draw_field(axes[2], x, gi, d, f"PD − FEM (µm), rel. L2 {report[name]['rel_l2'] * 100:.2f}%",
                   cmap="RdBu_r", vmin=-dm, vmax=dm, label="µm")
        for ax in axes:
            draw_segments(ax, segments, color="k", lw=0.4)
        fig.suptitle(f"{case.name}: {name}, PD ({case.grid.nx}×{case.grid.ny}, δ = {case.horizon * 1e3:.4g} mm) vs FEM")
        paths.append(out / f"maps_{name}.png")
        fig.savefig(paths[-1], dpi=110)
        plt.close(fig)

    # centre lines: the PD node column / row nearest the plate's centre lines
    xs, ys = np.unique(x[:, 0]), np.unique(x[:, 1])
    xc = xs[np.argmin(np.abs(xs - p.lx / 2))]
    yc = ys[np.argmin(np.abs(ys - p.ly / 2))]
    col, row = np.isclose(x[:, 0], xc), np.isclose(x[:, 1], yc)
    fine_y = np.linspace(0.0, p.ly, 401)
    fine_x = np.linspace(0.0, p.lx, 401)
    fem_col = sol.sample(np.column_stack([np.full_like(fine_y, xc), fine_y]))
    fem_row = sol.sample(np.column_stack([fine_x, np.full_like(fine_x, yc)]))
    if cb is not None:
        cb_col = cb.sample(np.column_stack([np.full_like(fine_y, xc), fine_y]))
        cb_row = cb.sample(np.column_stack([fine_x, np.full_like(fine_x, yc)]))
        cb_label = "FEM, lattice Cauchy-Born" + (" (linearised)" if kin == "linear" else " (nonlinear)")
    else:
        cb_label = None
    fig, axes = plt.subplots(2, 2, figsize=(11, 8), constrained_layout=True)
    step = max(1, int(col.sum()) // 50)
    stepr = max(1, int(row.sum()) // 50)
    for a, name in enumerate(("u_x", "u_y")):
        _profile_panel(axes[a, 0], fine_y, fem_col[:, a], cb_col[:, a] if cb is not None else None, cb_label,
                       x[col, 1], u_pd[col, a], step, kin, name, "y",
                       f"{name} along the vertical centre line x = {xc * 1e3:.4g} mm")
        _profile_panel(axes[a, 1], fine_x, fem_row[:, a], cb_row[:, a] if cb is not None else None, cb_label,
                       x[row, 0], u_pd[row, a], stepr, kin, name, "x",
                       f"{name} along the horizontal centre line y = {yc * 1e3:.4g} mm")
    fig.suptitle(f"{case.name}: PD vs FEM along the centre lines")
    paths.append(out / "profiles.png")
    fig.savefig(paths[-1], dpi=110)
    plt.close(fig)
    return paths


def _profile_panel(ax, fine, fem_vals, cb_vals, cb_label, pd_pos, pd_vals, step, kin, name, axis, title):
    """One centre-line profile: FEM (and Cauchy-Born FEM) as lines, every ``step``-th PD node as markers (µm)."""
    order = np.argsort(pd_pos)
    ax.plot(fine * 1e3, fem_vals * 1e6, "k-", lw=1.2, label="FEM (linear)")
    if cb_vals is not None:
        ax.plot(fine * 1e3, cb_vals * 1e6, "C0--", lw=1.2, label=cb_label)
    ax.plot(pd_pos[order][::step] * 1e3, pd_vals[order][::step] * 1e6, "o", ms=3.5, mfc="none",
            color="C3", label=f"PD ({kin})")
    ax.set_xlabel(f"{axis} (mm)")
    ax.set_ylabel(f"{name} (µm)")
    ax.set_title(title)
    ax.legend()
