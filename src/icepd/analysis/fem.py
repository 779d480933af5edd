"""Linear-elastic plane-stress FEM reference solution (scikit-fem).

The problem of the paper's validation cases (Lu et al., Sects 5.1-5.3): a
rectangular plate ``[0, lx] x [0, ly]`` (m) with a uniform traction ``P``
(Pa) in +y on the top edge ``y = ly``, free left/right edges, and the bottom
edge ``y = 0`` either

- ``"clamped"``: ``u_x = u_y = 0`` on the whole bottom edge, or
- ``"roller"``: ``u_y = 0`` on the bottom edge and ``u_x = 0`` only at the
  bottom-left corner node (lateral contraction free, rigid motion removed).

The material is piecewise constant per element: the caller's
``stiffness_at(points)`` is evaluated at the element centroids and returns
global (3, 3) plane-stress Voigt matrices (Pa) in the order
``[eps_xx, eps_yy, gamma_xy]`` with engineering shear (as
:func:`icepd.core.material.rotated_stiffness` does), so grains are represented by
the element whose centroid they contain.

Mesh: structured quadrilaterals (``MeshQuad.init_tensor``) with biquadratic
``ElementQuad2`` (default) or bilinear ``ElementQuad1`` vector elements.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from skfem import (
    Basis,
    BilinearForm,
    ElementQuad1,
    ElementQuad2,
    ElementVector,
    FacetBasis,
    LinearForm,
    MeshQuad,
    condense,
    solve,
    solver_direct_scipy,
)

__all__ = ["FemSolution", "solve_plate", "refinement_change", "DEFAULT_DIVISIONS"]

#: Default mesh: ``h = min(lx, ly) / DEFAULT_DIVISIONS``.  Measured with
#: biquadratic elements on a 1.2 mm square under 600 MPa, halving h changes
#: the displacements by ~5e-5 (one grain, clamped) and <= 1.3e-3 (2-30 random
#: Voronoi grains, clamped or roller), against the 0.5 % target.
DEFAULT_DIVISIONS = 40

_ELEMENTS = {"quad2": ElementQuad2, "quad1": ElementQuad1}
_BOTTOMS = ("clamped", "roller")

StiffnessFn = Callable[[np.ndarray], np.ndarray]


SAMPLE_NUDGE = 1e-9
SAMPLE_CHUNK = 256


@dataclass(frozen=True)
class FemSolution:
    """A solved plate.

    ``mesh_size`` is the largest element edge length h (m), ``n_elements``
    the number of quadrilaterals.  Call :meth:`sample` for displacements.
    """

    mesh_size: float
    n_elements: int
    _basis: Basis = field(repr=False, compare=False)
    _dofs: np.ndarray = field(repr=False, compare=False)
    _extent: tuple[float, float] = field(repr=False, compare=False)

    @classmethod
    def on_grid(cls, basis: Basis, dofs: np.ndarray, lx: float, ly: float, nx: int, ny: int) -> FemSolution:
        """The solution ``dofs`` (the basis's displacement dofs, m) on an ``nx`` x ``ny``
        element grid over the ``lx`` x ``ly`` plate (m)."""
        return cls(
            mesh_size=max(lx / nx, ly / ny),
            n_elements=int(basis.mesh.nelements),
            _basis=basis,
            _dofs=np.asarray(dofs),
            _extent=(float(lx), float(ly)),
        )

    def sample(self, points: np.ndarray) -> np.ndarray:
        """Displacements at ``points``.

        ``points``: (N, 2) positions (m) inside or on the plate boundary.
        Returns (N, 2) displacements ``[u_x, u_y]`` (m), interpolated with
        the finite-element basis.
        """
        pts = np.asarray(points, dtype=float)
        if pts.ndim != 2 or pts.shape[1] != 2:
            raise ValueError(f"points must have shape (N, 2), got {pts.shape}")
        if pts.shape[0] == 0:
            return np.zeros((0, 2))
        if not np.all(np.isfinite(pts)):
            raise ValueError("points must be finite")
        lx, ly = self._extent
        tol = 1e-9 * max(lx, ly)
        if np.any(pts < -tol) or np.any(pts[:, 0] > lx + tol) or np.any(pts[:, 1] > ly + tol):
            raise ValueError(f"points must lie inside the plate [0, {lx}] x [0, {ly}]")
        # Points exactly on element edges or diagonals (PD nodes often are) can
        # defeat skfem's element finder by round-off, which then tests every
        # point against every element (many GiB): nudge them by 1e-9 of an
        # element and probe in chunks.
        pts = np.clip(pts + SAMPLE_NUDGE * self.mesh_size * np.array([1.0, 0.37]), 0.0, [lx, ly])
        return np.vstack([self._probe(pts[i : i + SAMPLE_CHUNK]) for i in range(0, len(pts), SAMPLE_CHUNK)])

    def _probe(self, pts: np.ndarray) -> np.ndarray:
        n = pts.shape[0]
        # probes() of a vector basis stacks components: rows [0, n) are u_x.
        values = self._basis.probes(pts.T) @ self._dofs
        return np.column_stack([values[:n], values[n:]])


def _check_inputs(lx, ly, stiffness_at, traction, bottom, element) -> None:
    if not callable(stiffness_at):
        raise ValueError(f"stiffness_at must be callable, got {type(stiffness_at).__name__}")
    for name, value in (("lx", lx), ("ly", ly), ("traction", traction)):
        if not isinstance(value, (int, float, np.integer, np.floating)) or not math.isfinite(value):
            raise ValueError(f"{name} must be a finite number, got {value!r}")
    for name, value in (("lx", lx), ("ly", ly)):
        if value <= 0.0:
            raise ValueError(f"{name} must be > 0, got {value!r}")
    if bottom not in _BOTTOMS:
        raise ValueError(f"bottom must be one of {_BOTTOMS}, got {bottom!r}")
    if element not in _ELEMENTS:
        raise ValueError(f"element must be one of {tuple(_ELEMENTS)}, got {element!r}")


def _divisions(lx: float, ly: float, mesh_size: float | None) -> tuple[int, int]:
    if mesh_size is None:
        mesh_size = min(lx, ly) / DEFAULT_DIVISIONS
    if not isinstance(mesh_size, (int, float, np.integer, np.floating)) or not (
        math.isfinite(mesh_size) and mesh_size > 0.0
    ):
        raise ValueError(f"mesh_size must be a finite number > 0, got {mesh_size!r}")
    return max(1, math.ceil(lx / mesh_size - 1e-9)), max(1, math.ceil(ly / mesh_size - 1e-9))


def _voigt_strain(grad) -> tuple:
    """(2, 2, ...) displacement gradient -> ``(eps_xx, eps_yy, gamma_xy)``."""
    return grad[0, 0], grad[1, 1], grad[0, 1] + grad[1, 0]


@BilinearForm
def _stiffness_form(u, v, w):
    """``eps(v) . Q eps(u)`` with Q of shape (3, 3, nelems, nqp) (Pa)."""
    q = np.asarray(w["Q"])  # plain view: DiscreteField indexing copies
    eu, ev = _voigt_strain(u.grad), _voigt_strain(v.grad)
    return sum(q[i, j] * ev[i] * eu[j] for i in range(3) for j in range(3))


@LinearForm
def _traction_form(v, w):
    return w["P"] * v[1]


def _solve(lx, ly, stiffness_at, traction, bottom, element, nx, ny) -> FemSolution:
    mesh = MeshQuad.init_tensor(np.linspace(0.0, lx, nx + 1), np.linspace(0.0, ly, ny + 1))
    basis = Basis(mesh, ElementVector(_ELEMENTS[element]()))

    centroids = mesh.p[:, mesh.t].mean(axis=1).T  # (nelems, 2)
    q = np.asarray(stiffness_at(centroids), dtype=float)
    if q.shape != (mesh.nelements, 3, 3):
        raise ValueError(
            f"stiffness_at must return shape ({mesh.nelements}, 3, 3) for {mesh.nelements} points, got {q.shape}"
        )
    if not np.all(np.isfinite(q)):
        raise ValueError("stiffness_at returned non-finite values")
    nqp = basis.X.shape[-1]
    q_field = np.broadcast_to(q.transpose(1, 2, 0)[..., None], (3, 3, mesh.nelements, nqp))
    K = _stiffness_form.assemble(basis, Q=q_field)

    tol = 1e-9 * max(lx, ly)
    top = FacetBasis(mesh, basis.elem, facets=mesh.facets_satisfying(lambda x: x[1] > ly - tol))
    f = _traction_form.assemble(top, P=float(traction))

    bottom_dofs = basis.get_dofs(lambda x: x[1] < tol)
    if bottom == "clamped":
        fixed = bottom_dofs.all()
    else:
        corner = np.flatnonzero((mesh.p[0] < tol) & (mesh.p[1] < tol))
        fixed = np.concatenate([bottom_dofs.all("u^2"), basis.get_dofs(nodes=corner).all("u^1")])
    # Minimum-degree ordering on A^T + A: ~4x faster than SuperLU's default here.
    dofs = solve(*condense(K, f, D=fixed), solver=solver_direct_scipy(permc_spec="MMD_AT_PLUS_A"))
    return FemSolution.on_grid(basis, dofs, lx, ly, nx, ny)


def solve_plate(
    lx: float,
    ly: float,
    stiffness_at: StiffnessFn,
    traction: float,
    *,
    bottom: str = "clamped",
    mesh_size: float | None = None,
    element: str = "quad2",
) -> FemSolution:
    """Solve the loaded plate (see module docstring).

    ``lx``, ``ly``: plate size (m).  ``stiffness_at``: maps (M, 2) points (m)
    to (M, 3, 3) global Voigt stiffnesses (Pa); called once, on the element
    centroids.  ``traction``: top-edge traction in +y (Pa).  ``bottom``:
    ``"clamped"`` or ``"roller"``.  ``mesh_size``: target element edge h (m),
    default ``min(lx, ly) / DEFAULT_DIVISIONS``; each side gets
    ``ceil(side / h)`` elements.  ``element``: ``"quad2"`` or ``"quad1"``.
    """
    _check_inputs(lx, ly, stiffness_at, traction, bottom, element)
    nx, ny = _divisions(lx, ly, mesh_size)
    return _solve(lx, ly, stiffness_at, traction, bottom, element, nx, ny)


def refinement_change(
    lx: float,
    ly: float,
    stiffness_at: StiffnessFn,
    traction: float,
    *,
    bottom: str = "clamped",
    mesh_size: float | None = None,
    element: str = "quad2",
    n_samples: int = 40,
) -> float:
    """Relative L2 change of displacements when the mesh is halved.

    Solves at ``mesh_size`` (same default as :func:`solve_plate`) and with
    twice as many elements per side, samples both on a cell-centred
    ``n_samples x n_samples`` grid of the plate, and returns
    ``||u_fine - u_coarse|| / ||u_fine||`` (dimensionless).
    """
    _check_inputs(lx, ly, stiffness_at, traction, bottom, element)
    nx, ny = _divisions(lx, ly, mesh_size)
    xs = (np.arange(n_samples) + 0.5) * lx / n_samples
    ys = (np.arange(n_samples) + 0.5) * ly / n_samples
    points = np.stack(np.meshgrid(xs, ys, indexing="ij"), axis=-1).reshape(-1, 2)
    coarse = _solve(lx, ly, stiffness_at, traction, bottom, element, nx, ny).sample(points)
    fine = _solve(lx, ly, stiffness_at, traction, bottom, element, 2 * nx, 2 * ny).sample(points)
    norm = np.linalg.norm(fine)
    if norm == 0.0:
        return 0.0 if np.linalg.norm(coarse) == 0.0 else math.inf
    return float(np.linalg.norm(fine - coarse) / norm)
