"""Material laws as small pure functions (paper Eqs 6-18).

Units are SI throughout: stiffnesses in Pa, lengths in m, bond constants in
N/m^6 (force density per unit volume squared per unit stretch), critical
stretch dimensionless.

Reduced (plane-stress) stiffness matrices use Voigt order
``[eps_xx, eps_yy, gamma_xy]`` with the engineering shear strain
``gamma_xy = 2 eps_xy``, so ``sigma = Q @ eps`` and the energy density is
``0.5 * eps @ Q @ eps``.

Crystal axes: axis 1 is the c-axis direction, at angle ``theta`` from the
global x axis.  ``Q11`` is the stiffness along it; the type-2 bonds of Eq 9
lie along it and carry the extra stiffness ``Q11 - Q22`` (Eq 11).
"""

from __future__ import annotations

import math

import numpy as np

#: Elvin (1996) polycrystal-scale ice stiffnesses used by the paper (Pa).
ICE_Q11 = 12.624e9
ICE_Q22 = 10.328e9
#: Q12 is not given by the paper.  The two-family bond model can represent
#: only Q66 = Q12 and Q22 = 3 Q12 (Cauchy relations of bond-based PD), so
#: Q12 = Q66 = Q22 / 3 is the one choice for which c1 (Eq 10) and c2 (Eq 11)
#: reproduce both Q11 and Q22 exactly.  (Real plane-stress ice from the same
#: single-crystal constants of Gammon et al. 1983 has Q12 = 2.84 GPa and
#: Q66 = 3.01 GPa; the constraint moves u_x by about 15%, docs/validation.md.)
ICE_Q12 = ICE_Q22 / 3.0
ICE_Q66 = ICE_Q12

#: Single-crystal elastic constants of ice at -16 C (Gammon et al. 1983), Pa,
#: hexagonal, axis 3 = c-axis.
GAMMON_C11, GAMMON_C12, GAMMON_C13, GAMMON_C33, GAMMON_C44 = 13.929e9, 7.082e9, 5.765e9, 15.010e9, 3.014e9


def gammon_q() -> tuple[float, float, float, float]:
    """Plane-stress ``(Q11, Q22, Q12, Q66)`` (Pa) of single-crystal ice with the c-axis in the plane.

    Plane axis 1 = c-axis (crystal axis 3), plane axis 2 = a basal direction
    (crystal axis 1), sigma = 0 along the plate normal (crystal axis 2):
    Q11 = C33 - C13^2/C11 = 12.624 GPa, Q22 = C11 - C12^2/C11 = 10.328 GPa (the
    paper's values), Q12 = C13 (1 - C12/C11) = 2.834 GPa, Q66 = C44 = 3.014 GPa.
    """
    c11, c12, c13, c33, c44 = GAMMON_C11, GAMMON_C12, GAMMON_C13, GAMMON_C33, GAMMON_C44
    return c33 - c13 * c13 / c11, c11 - c12 * c12 / c11, c13 * (1.0 - c12 / c11), c44


#: Poisson's ratio of 2D bond-based peridynamics (plane stress).
BOND_BASED_NU = 1.0 / 3.0


def isotropic_q(E: float, nu: float = BOND_BASED_NU) -> tuple[float, float, float, float]:
    """Plane-stress reduced stiffnesses ``(Q11, Q22, Q12, Q66)`` of an isotropic solid (Pa)."""
    q11 = E / (1.0 - nu * nu)
    return q11, q11, nu * q11, 0.5 * E / (1.0 + nu)


def reduced_stiffness(q11: float, q22: float, q12: float, q66: float) -> np.ndarray:
    """Eq 18: the (3, 3) reduced stiffness matrix in the crystal frame (Pa)."""
    return np.array([[q11, q12, 0.0], [q12, q22, 0.0], [0.0, 0.0, q66]], dtype=float)


def _voigt_to_tensor(q: np.ndarray) -> np.ndarray:
    """(3, 3) Voigt matrix (engineering shear) -> (2, 2, 2, 2) stiffness tensor."""
    index = {(0, 0): 0, (1, 1): 1, (0, 1): 2, (1, 0): 2}
    c = np.empty((2, 2, 2, 2))
    for (i, j), a in index.items():
        for (k, m), b in index.items():
            c[i, j, k, m] = q[a, b]
    return c


def _tensor_to_voigt(c: np.ndarray) -> np.ndarray:
    pairs = [(0, 0), (1, 1), (0, 1)]
    return np.array([[c[i, j, k, m] for (k, m) in pairs] for (i, j) in pairs])


def rotated_stiffness(q: np.ndarray, theta: float) -> np.ndarray:
    """Rotate a crystal-frame (3, 3) reduced stiffness to the global frame.

    ``theta`` (rad) is the angle of crystal axis 1 (the c-axis) from global x.
    Returns the (3, 3) global Voigt matrix (Pa), in general fully populated.
    """
    cos, sin = math.cos(theta), math.sin(theta)
    r = np.array([[cos, -sin], [sin, cos]])  # columns: crystal axes in global frame
    c = np.einsum("ai,bj,ck,dl,ijkl->abcd", r, r, r, r, _voigt_to_tensor(q))
    return _tensor_to_voigt(c)


def harmonic_bond_constant(k_i, k_j):
    """Springs in series (Eq 13 with l1 = l2): ``2 k_i k_j / (k_i + k_j)``, elementwise (N/m^6).

    ``k_i``/``k_j`` are the constants grain i/j give a bond in this direction;
    0 where both are 0.  For the paper law (k = c1, or c1 + c2 along a grain's
    c-axis) this is ``c1 + grain_boundary_c2eq(...)`` of Eqs 14-17.
    """
    k_i, k_j = np.asarray(k_i, dtype=float), np.asarray(k_j, dtype=float)
    total = k_i + k_j
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(total > 0.0, 2.0 * k_i * k_j / np.where(total > 0.0, total, 1.0), 0.0)


def critical_stretch(Gc: float, E: float, delta: float) -> float:
    """Eq 7: critical stretch of the 2D plane-stress PMB model (dimensionless).

    ``Gc`` in J/m^2, ``E`` in Pa, ``delta`` (horizon) in m.
    """
    return math.sqrt(4.0 * math.pi * Gc / (9.0 * E * delta))


def isotropic_bond_constant(E: float, delta: float, thickness: float) -> float:
    """Eq 6 with nu = 1/3: ``c = 6E / (pi delta^3 b (1 - nu))`` (N/m^6)."""
    return 6.0 * E / (math.pi * delta**3 * thickness * (1.0 - BOND_BASED_NU))


def c1_constant(q12: float, delta: float, thickness: float) -> float:
    """Eq 10: type-1 bond constant ``c1 = 24 Q12 / (pi b delta^3)`` (N/m^6).

    For an isotropic solid (Q12 = 3E/8) this equals Eq 6.
    """
    return 24.0 * q12 / (math.pi * thickness * delta**3)


def beta_sum(lengths: np.ndarray, volumes: np.ndarray) -> float:
    """Eq 11: ``beta = 1/2 sum_q xi_q V_q`` over the type-2 bonds of one node (m^4)."""
    return 0.5 * float(np.sum(np.asarray(lengths) * np.asarray(volumes)))


def c2_constant(q11: float, q22: float, beta: float) -> float:
    """Eq 11: type-2 bond constant ``c2 = (Q11 - Q22) / beta`` (N/m^6)."""
    if beta <= 0.0:
        raise ValueError("beta must be positive: no type-2 bonds along the crystal orientation")
    return (q11 - q22) / beta


def grain_boundary_c2eq(c1, c2_i, c2_j, match_i, match_j):
    """Eqs 13-17: extra constant ``c2eq`` of a bond between grains i and j.

    ``c2_i``/``c2_j`` are the type-2 constants that grain i/j would give a bond
    in this direction, ``match_i``/``match_j`` whether the bond lies along that
    grain's (snapped) c-axis.  Works elementwise on arrays.

    - only i matches (Eq 14): k1 = c1, k2 = c1 + c2_i
    - only j matches (Eq 15): k1 = c1 + c2_j, k2 = c1
    - both match (Eq 16): k1 = c1 + c2_j, k2 = c1 + c2_i
    - neither (Eq 17): c2eq = 0
    and ``c2eq = 2 k1 k2 / (k1 + k2) - c1`` (Eq 13, harmonic mean with l1 = l2).
    """
    k2 = c1 + np.where(match_i, c2_i, 0.0)
    k1 = c1 + np.where(match_j, c2_j, 0.0)
    c2eq = 2.0 * k1 * k2 / (k1 + k2) - c1
    # Eq 17c: exactly zero when neither grain's axis lies along the bond.
    return np.where(np.logical_or(match_i, match_j), c2eq, 0.0)


def grain_boundary_critical_stretch(s0_interior: float, gbc: float) -> float:
    """Eq 8: ``s0_GB = GBC * s0_GI``."""
    if gbc <= 0.0:
        raise ValueError(f"gbc must be > 0, got {gbc}")
    return gbc * s0_interior
