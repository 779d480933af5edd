"""Tests of the scikit-fem plane-stress reference solution."""

from __future__ import annotations

import math

import numpy as np
import pytest

pytest.importorskip("skfem")

from icepd.analysis.fem import FemSolution, refinement_change, solve_plate  # noqa: E402
from icepd.core.material import ICE_Q11, ICE_Q12, ICE_Q22, ICE_Q66, reduced_stiffness, rotated_stiffness

L = 1.2e-3  # m
P = 600e6  # Pa


def _single_grain(theta: float):
    q = rotated_stiffness(reduced_stiffness(ICE_Q11, ICE_Q22, ICE_Q12, ICE_Q66), theta)

    def stiffness_at(points):
        return np.broadcast_to(q, (len(points), 3, 3))

    return q, stiffness_at


@pytest.mark.parametrize("theta", [0.3, math.pi / 4])
def test_roller_homogeneous_anisotropic_matches_exact_field(theta):
    q, stiffness_at = _single_grain(theta)
    # Uniaxial stress sigma = (0, P, 0) everywhere satisfies equilibrium and
    # all traction BCs; the strain is eps = Q^-1 sigma, with gamma_xy != 0.
    eps_xx, eps_yy, gamma_xy = np.linalg.solve(q, [0.0, P, 0.0])
    assert abs(gamma_xy) > 1e-3 * abs(eps_yy)  # genuinely anisotropic case
    # u_y = 0 on y = 0 forces u_y = eps_yy y and d(u_x)/dy = gamma_xy (the
    # rigid rotation is fixed); the pin u_x(0, 0) = 0 removes translation.
    rng = np.random.default_rng(0)
    points = np.vstack([rng.uniform(0.0, L, (400, 2)), [[0, 0], [L, 0], [0, L], [L, L]]])
    exact = np.column_stack([eps_xx * points[:, 0] + gamma_xy * points[:, 1], eps_yy * points[:, 1]])

    sol = solve_plate(L, L, stiffness_at, P, bottom="roller")
    assert isinstance(sol, FemSolution)
    assert sol.n_elements == 40 * 40
    assert sol.mesh_size == pytest.approx(L / 40)
    u = sol.sample(points)
    assert u.shape == points.shape
    error = np.linalg.norm(u - exact) / np.linalg.norm(exact)
    assert error < 5e-3
    # The exact field is linear, hence in the FE space: only round-off remains.
    assert error < 1e-8


def test_clamped_single_grain_default_mesh_converged():
    _, stiffness_at = _single_grain(math.pi / 4)
    assert refinement_change(L, L, stiffness_at, P, bottom="clamped") < 5e-3


def test_piecewise_material_at_centroids():
    # Soft and stiff halves x < L/2, x > L/2 (boundary on element edges), clamped:
    # the solution is not homogeneous, and stiffness_at sees only centroids.
    q_stiff, _ = _single_grain(0.0)
    seen = []

    def stiffness_at(points):
        seen.append(points.copy())
        return np.where((points[:, 0] < L / 2)[:, None, None], 0.5 * q_stiff, q_stiff)

    sol = solve_plate(L, L, stiffness_at, P, mesh_size=L / 8)
    (centroids,) = seen
    assert centroids.shape == (64, 2)
    assert np.allclose(np.sort(np.unique(centroids[:, 0])), (np.arange(8) + 0.5) * L / 8)
    u = sol.sample(np.array([[L / 4, L], [3 * L / 4, L], [L / 2, 0.0]]))
    assert u[0, 1] > 1.5 * u[1, 1] > 0.0  # soft side stretches more
    assert np.allclose(u[2], 0.0)  # clamped bottom


@pytest.mark.parametrize(
    ("kwargs", "name"),
    [
        ({"lx": 0.0}, "lx"),
        ({"lx": math.nan}, "lx"),
        ({"ly": -1e-3}, "ly"),
        ({"ly": math.inf}, "ly"),
        ({"traction": math.nan}, "traction"),
        ({"bottom": "free"}, "bottom"),
        ({"element": "tri1"}, "element"),
        ({"mesh_size": 0.0}, "mesh_size"),
        ({"stiffness_at": np.eye(3)}, "stiffness_at"),
    ],
)
def test_bad_input_raises_naming_argument(kwargs, name):
    _, stiffness_at = _single_grain(0.3)
    args = {"lx": L, "ly": L, "stiffness_at": stiffness_at, "traction": P, **kwargs}
    with pytest.raises(ValueError, match=name):
        solve_plate(**args)
    with pytest.raises(ValueError, match=name):
        refinement_change(**args)


def test_bad_stiffness_and_points_raise():
    with pytest.raises(ValueError, match="stiffness_at"):
        solve_plate(L, L, lambda p: np.zeros((len(p), 2, 2)), P, mesh_size=L / 2)
    _, stiffness_at = _single_grain(0.3)
    sol = solve_plate(L, L, stiffness_at, P, mesh_size=L / 2)
    with pytest.raises(ValueError, match="points"):
        sol.sample(np.array([[2 * L, 0.0]]))
    with pytest.raises(ValueError, match="points"):
        sol.sample(np.zeros((3, 3)))
