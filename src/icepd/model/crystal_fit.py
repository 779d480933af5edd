"""The fitted crystal law: one bond constant per lattice direction and grain.

Bond-based PD with linear kinematics and per-bond constants ``c_k`` stores,
per node, the energy density ``W = 1/2 sum_k 1/2 c_k s_k^2 |xi_k| w_k V``
with ``s_k = n_k . eps . n_k`` (the sum over all K offsets, each bond seen
from both ends, as the force kernel and ``tests/test_crystal.py`` count it).
So ``W = 1/2 eps : C : eps`` with the lattice stiffness tensor

    C_abcd = 1/2 sum_k c_k |xi_k| w_k V n_a n_b n_c n_d          (Pa)

which is fully symmetric (the Cauchy relation Q12 = Q66 of bond-based PD).
The offsets fall into D lattice directions modulo pi (8 for delta = 3.015
dx).  With one constant ``c_d`` per direction,

    C = sum_d x_d n_d (x) n_d (x) n_d (x) n_d,     x_d = c_d m_d,
    m_d = 1/2 sum_{k in d} |xi_k| w_k V           (m^4, so x_d is in Pa)

A fully symmetric 2D tensor has 5 independent components
``(C1111, C2222, C1122, C1112, C1222)``; with D = 8 unknowns ``x_d >= 0``
the fit is underdetermined.  :func:`fit_directions` picks the unique
minimiser of ``||C(x) - C_target||_F^2 + lambda ||x||^2`` over ``x >= 0``
(a non-negative least-squares problem, ``scipy.optimize.nnls``), with the
Frobenius norm of the 4th-order tensor and ``lambda`` tiny
(:data:`REGULARISATION`, relative): where an exact non-negative fit exists
this is the minimum-norm exact fit (stiffness spread as evenly over the
directions as the target allows), which is unique and continuous in the
angle; where none exists it is the best non-negative fit, and its residual
is reported.  The grain's exact angle is used (no snapping), reduced
modulo pi first, so theta and theta + pi give the same constants.

The target is the Cauchy tensor nearest (Frobenius norm of the 4th-order
tensor, :func:`nearest_cauchy`) to the given orthotropic Q: its fully
symmetric part, Q11 and Q22 kept, ``Q12 = Q66 = (Q12 + 2 Q66) / 3``.  That
projection commutes with rotations, so the nearest Cauchy tensor of the
rotated Q is the rotated nearest Cauchy tensor, at every angle.

The fit is against the discrete lattice sum itself, so the paper law's
lattice calibration factor (:func:`icepd.model.bonds.calibration_factor`) is not
applied: there is nothing left to calibrate.
"""

from __future__ import annotations

import math

import numpy as np

from icepd.core import material

#: Relative Tikhonov weight of ``||x||^2`` against the squared Frobenius misfit
#: (both scaled by the target's norm).  It selects the minimum-norm exact fit;
#: its own bias on the fitted tensor is of order 1e-10 relative.
REGULARISATION = 1e-10

#: Relative misfit above which a fit counts as inexact (no non-negative exact
#: solution): well above the regularisation's own ~1e-10.
EXACT_FIT = 1e-6

#: Frobenius multiplicities of the 5 independent components of a fully
#: symmetric 2D 4th-order tensor, in the order (1111, 2222, 1122, 1112, 1222).
_MULTIPLICITY = np.array([1.0, 1.0, 6.0, 4.0, 4.0])


def nearest_cauchy(q11: float, q22: float, q12: float, q66: float) -> tuple[float, float, float, float]:
    """Crystal-frame ``(Q11, Q22, q, q)`` (Pa): the Cauchy tensor nearest to the given Q.

    Nearest in the Frobenius norm of the 4th-order tensor (rotation
    invariant): the fully symmetric part, ``q = (Q12 + 2 Q66) / 3``.  For
    Gammon ice q = 2.954 GPa.
    """
    q = (q12 + 2.0 * q66) / 3.0
    return float(q11), float(q22), q, q


def tensor_distance(qa: np.ndarray, qb: np.ndarray) -> float:
    """``||C_a - C_b||_F`` (Pa) of two (3, 3) Voigt stiffnesses as 4th-order tensors."""
    return float(np.linalg.norm(material._voigt_to_tensor(qa) - material._voigt_to_tensor(qb)))


def tensor_norm(q: np.ndarray) -> float:
    """``||C||_F`` (Pa) of a (3, 3) Voigt stiffness as a 4th-order tensor."""
    return float(np.linalg.norm(material._voigt_to_tensor(q)))


def symmetric_components(q: np.ndarray) -> np.ndarray:
    """(5,) ``(C1111, C2222, C1122, C1112, C1222)`` of a (3, 3) Voigt stiffness (Pa).

    For a Cauchy (fully symmetric) tensor these are ``(Q11, Q22, Q12, Q16, Q26)``;
    for a general one C1122 is the fully symmetric part ``(Q12 + 2 Q66) / 3``.
    """
    return np.array([q[0, 0], q[1, 1], (q[0, 1] + 2.0 * q[2, 2]) / 3.0, q[0, 2], q[1, 2]])


def direction_basis(angles: np.ndarray) -> np.ndarray:
    """(5, D): the components of ``n_d (x) n_d (x) n_d (x) n_d`` for directions at ``angles`` (rad)."""
    nx, ny = np.cos(angles), np.sin(angles)
    return np.stack([nx**4, ny**4, nx**2 * ny**2, nx**3 * ny, nx * ny**3])


def voigt_from_components(comp: np.ndarray) -> np.ndarray:
    """(3, 3) Voigt matrix of the fully symmetric tensor with components ``comp`` (5,)."""
    c11, c22, c12, c16, c26 = comp
    return np.array([[c11, c12, c16], [c12, c22, c26], [c16, c26, c12]])


def direction_moments(lattice) -> np.ndarray:
    """(D,) ``m_d = 1/2 sum_{k in d} |xi_k| w_k V`` (m^4, so that ``c_d m_d`` is in Pa).

    The same partial-volume weights as the force sum; ``d`` indexes
    :func:`icepd.model.bonds.lattice_directions`.
    """
    from icepd.model.bonds import direction_index, lattice_directions

    st = lattice.stencil
    dirs = direction_index(lattice)
    per_offset = 0.5 * st.length * st.weight * lattice.volume
    return np.bincount(dirs, weights=per_offset, minlength=len(lattice_directions(lattice)))


def fit_directions(angles: np.ndarray, target: np.ndarray, regularisation: float = REGULARISATION):
    """Non-negative stiffness per direction ``x_d`` (Pa) so that ``sum_d x_d n_d^4`` fits ``target``.

    ``angles`` (D,) lattice directions (rad), ``target`` (3, 3) global Voigt
    stiffness (Pa; its fully symmetric part is fitted).  Returns ``(x, rel)``:
    ``x`` (D,) >= 0 and the relative Frobenius residual
    ``||C(x) - sym(target)||_F / ||sym(target)||_F``.
    """
    from scipy.optimize import nnls

    weight = np.sqrt(_MULTIPLICITY)[:, None]
    a = weight * direction_basis(angles)
    b = weight[:, 0] * symmetric_components(target)
    scale = float(np.linalg.norm(b))
    d = a.shape[1]
    lhs = np.vstack([a, math.sqrt(regularisation) * np.eye(d)])
    rhs = np.concatenate([b / scale, np.zeros(d)])
    y, _ = nnls(lhs, rhs, maxiter=50 * d)
    x = y * scale
    rel = float(np.linalg.norm(a @ x - b) / scale)
    return x, rel


def fit_grain_constants(lattice, q_crystal: np.ndarray, theta: np.ndarray):
    """Bond constants per grain and lattice direction for the crystal-frame Voigt ``q_crystal`` (3, 3).

    ``theta`` (G,) exact c-axis angles (rad).  Returns ``(c, residual)``:
    ``c`` (G, D) N/m^6, non-negative, ``d`` indexing
    :func:`icepd.model.bonds.lattice_directions`; ``residual`` (G,) relative
    Frobenius misfit of the lattice stiffness to the rotated target.
    """
    from icepd.model.bonds import lattice_directions

    angles = lattice_directions(lattice)
    moments = direction_moments(lattice)
    theta = np.mod(np.asarray(theta, dtype=float), math.pi)
    c = np.empty((len(theta), len(angles)))
    residual = np.empty(len(theta))
    for g, t in enumerate(theta):
        x, residual[g] = fit_directions(angles, material.rotated_stiffness(q_crystal, float(t)))
        c[g] = x / moments
    return c, residual


def lattice_stiffness(lattice, c_by_offset: np.ndarray) -> np.ndarray:
    """(3, 3) Voigt small-strain stiffness (Pa) of an interior node with per-offset constants (K,) N/m^6.

    ``C_abcd = 1/2 sum_k c_k |xi_k| w_k V n_a n_b n_c n_d``.
    """
    st = lattice.stencil
    angle = np.arctan2(st.dj, st.di).astype(float)
    x = 0.5 * np.asarray(c_by_offset, dtype=float) * st.length * st.weight * lattice.volume
    return voigt_from_components(direction_basis(angle) @ x)
