"""The PD lattice's own local continuum (Cauchy-Born rule): its energy weights and a nonlinear FEM of it.

The energy density of a homogeneous deformation F of the lattice is
``W(F) = sum_k 1/4 c_k (|F n_k| - 1)^2 |xi_k| w_k V`` (the PD bond energy);
:func:`solve_cauchy_born` solves the validation plate with it by FEM
(scikit-fem), geometrically nonlinear unless linearised.  A reference for
:func:`icepd.studies.validate.validate` that has the geometric nonlinearity
of nonlinear PD, which linear FEM misses (docs/validation.md).
"""

from __future__ import annotations

import numpy as np


def lattice_bond_weights(model) -> np.ndarray:
    """(G, K) ``A_gk = 1/4 c_k |xi_k| w_k V`` of an interior node of each grain (J/m^3 per stretch^2).

    The local (Cauchy-Born) energy density of the PD lattice is
    ``W(F) = sum_k A_k (|F n_k| - 1)^2`` with the model's own bond constants:
    c1 for every offset plus c2 along the grain's snapped c-axis (Eq 9), or
    the fitted law's constants.  An isotropic model has one row.
    """
    from icepd.model.bonds import direction_index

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


def solve_cauchy_born(
    model,
    traction: float,
    mesh_size: float,
    *,
    linearised: bool = False,
    tolerance: float = 1e-10,
    max_iterations: int = 30,
):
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
    from skfem import (
        Basis,
        BilinearForm,
        ElementQuad2,
        ElementVector,
        FacetBasis,
        LinearForm,
        MeshQuad,
        condense,
        solve,
        solver_direct_scipy,
    )

    from icepd.analysis.fem import FemSolution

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
            c_ += a * (
                np.einsum("ieq,J,keq,L->iJkLeq", m, nk, m, nk)
                + (s / length) * np.einsum("ikeq,JL->iJkLeq", projector, nn)
            )
        return p_, c_

    @LinearForm
    def internal(v, w):
        pk = np.asarray(w["P"])
        return sum(pk[i, j] * v.grad[i, j] for i in range(2) for j in range(2))

    @BilinearForm
    def tangent(du, v, w):
        ck = np.asarray(w["C"])
        return sum(
            ck[i, j, k, m] * du.grad[k, m] * v.grad[i, j]
            for i in range(2)
            for j in range(2)
            for k in range(2)
            for m in range(2)
        )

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
