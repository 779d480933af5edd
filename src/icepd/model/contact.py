"""Ice against rigid indenters: the contact set-up (penalty, distance, friction) and its checks.

The per-step force is :class:`icepd.solvers.contact.ContactForce`, the load
measures :mod:`icepd.analysis.contact`.  Contact is a second force
contribution of the explicit solver: after the
bond forces of a step, :meth:`~icepd.solvers.contact.ContactForce.apply` adds the penalty force
densities of every indenter (:func:`icepd.kernels.contact.contact_forces`) to
the real nodes.  Only real nodes touch a body (virtual layers never do).

Defaults and the formulas behind them (docs/ice_loads.md):

- contact distance ``d_c = dx / 2``: a node stands for its cell, whose face
  lies dx/2 from it, so a body touches the ice when it touches the cells;
- penalty ``k = max(K, rho (4 v_a / d_c)^2)`` (N/m^4: force density per metre
  of overlap), with ``K = max_i sum_j V_j c_ij / |xi_ij|`` the nodes' bond
  stiffness (the sum of the Silling-Askari bound; about 18 E / delta^2 for the
  isotropic PMB law) and ``v_a`` the approach speed (the largest indenter
  speed plus the sheet's initial speed plus the largest edge speed).  With
  ``k >= K`` an ice node held by its bonds overlaps about (stress / E) dx / 2,
  far below d_c; with ``k >= rho (4 v_a / d_c)^2`` even an unbonded node
  arriving at ``v_a`` stops within d_c / 4 (``v sqrt(rho / k)``): no node can
  pass through a body;
- time step: the contact adds k to every node's stiffness, so the bound is
  ``sqrt(2 rho / (K + k))`` (1/sqrt(2) of the bonds' bound with the default
  k = K); a body must move less than d_c / 2 per step.

Energy: the work of the indenters on the ice, ``sum_n (F_{n-1} + F_n) / 2 .
(s_n - s_{n-1})`` (F the contact force on the ice, s the body's
displacement), joins the external work; the contact (penalty) energy
``sum k V g^2 / 2`` and the friction loss are their own history entries.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from icepd.case import Case, CaseError
from icepd.case.geometry_checks import approach_speed, ice_speed  # the case checks use it too (an indenter's reach)
from icepd.model.rigid import Indenter, indenters_of

#: default contact distance in grid spacings
DISTANCE_FACTOR = 0.5
#: the default penalty stops an unbonded node arriving at the approach speed within d_c / SPEED_MARGIN
SPEED_MARGIN = 4.0
#: ice-ice contact: default radius in grid spacings (Peridigm's short-range force uses 0.9 dx) ...
SELF_DISTANCE_FACTOR = 0.9
#: ... and the penalty per pair, k / SELF_PAIRS: SELF_PAIRS close partners together add k
SELF_PAIRS = 8
#: the nodes taking part in ice-ice contact (those with a broken bond) are found every SELF_REFRESH steps
SELF_REFRESH = 10


@dataclass(frozen=True)
class ContactSetup:
    """The contact of a model: indenters, penalty, distance, the nodes that take part.

    Attributes:
        indenters: the rigid bodies
        stiffness: penalty k (N/m^4); ``stiffness_given``: from the case, not the default
        distance: contact distance d_c (m)
        mu: Coulomb friction coefficient
        bond_stiffness: K = max_i sum_j V_j c_ij / |xi_ij| (N/m^4)
        approach_speed: v_a (m/s), see module docstring
        ice_speed: the ice's own speed v (m/s; :func:`icepd.case.geometry_checks.ice_speed`), what a
            compliant structure's response is measured against
        active: (NY, NX) uint8, 1 on the real nodes
        x_first, y_first, dx: coordinates of grid column/row 0 and the spacing (m)
        volume: node volume (m^3); thickness: plate thickness h (m); density: rho (kg/m^3)
    """

    indenters: tuple[Indenter, ...]
    stiffness: float
    stiffness_given: bool
    distance: float
    mu: float
    bond_stiffness: float
    approach_speed: float
    active: np.ndarray
    x_first: float
    y_first: float
    dx: float
    volume: float
    thickness: float
    density: float
    ice_speed: float = 0.0
    self_contact: bool = False
    self_distance: float = 0.0
    lattice: object = None  # for ice-ice contact: the lattice and the (live) bond set
    bonds: object = None

    @property
    def penalties(self) -> int:
        """How many times k adds to a node's stiffness: once for the indenters, once (as
        SELF_PAIRS pairs of k / SELF_PAIRS) for ice-ice contact."""
        return int(bool(self.indenters)) + int(self.self_contact)

    def stable_time_step(self, density: float) -> float:
        """sqrt(2 rho / (K + p k)) (s): the Silling-Askari bound with the penalties added (p = :attr:`penalties`)."""
        return math.sqrt(2.0 * density / (self.bond_stiffness + self.penalties * self.stiffness))

    def structure_contact_stiffness(self, ind: Indenter) -> float:
        """N_c k V (N/m): the most the touching nodes add to a compliant body's stiffness, with
        N_c = ceil(perimeter / dx) nodes around its whole outline in contact at once (one layer)."""
        return math.ceil(ind.perimeter / self.dx) * self.stiffness * self.volume

    def time_step_error(self, dt: float, density: float) -> str | None:
        """Why ``dt`` is too large with this contact (a message naming the key), or None."""
        bound = self.stable_time_step(density)
        bond_bound = math.sqrt(2.0 * density / self.bond_stiffness)
        if bound < dt <= bond_bound:
            p = self.penalties
            k_max = (2.0 * density / dt**2 - self.bond_stiffness) / p
            form = "k" if p == 1 else f"{p} k"
            return (
                f"contact.stiffness: {self.stiffness:.4g} N/m^4 makes solver.dt = {dt:.4g} s unstable: with "
                f"contact the bound is sqrt(2 rho / (K + {form})) = {bound:.4g} s (K = {self.bond_stiffness:.4g} N/m^4, "
                f"the bonds' node stiffness); choose contact.stiffness <= {k_max:.3g} or solver.dt <= {bound:.3g}"
            )
        for ind in self.indenters:
            if ind.structure is not None:
                error = ind.structure.time_step_error(dt, self.structure_contact_stiffness(ind), ind.label)
                if error:
                    return error
            step = float(np.hypot(*ind.velocity)) * dt
            if step > 0.5 * self.distance:
                return (
                    f"solver.dt: {ind.label} moves {step:.3g} m per step, more than half the contact distance "
                    f"({0.5 * self.distance:.3g} m); choose solver.dt <= {0.5 * self.distance / (step / dt):.3g}"
                )
        return None


def build_contact(case: Case, lattice, bond_time_step: float, density: float, bonds=None) -> ContactSetup | None:
    """The contact of ``case`` on ``lattice`` (None without indenters and ice-ice contact);
    ``bonds`` (the model's bond set) is needed for ice-ice contact.

    Raises :class:`CaseError` when a body lies within the contact distance of
    a node at t = 0, or when a given penalty is too soft for the approach speed.
    """
    spec = case.contact
    self_contact = spec is not None and spec.self_contact
    if not case.indenter and not self_contact:
        return None
    dx = lattice.dx
    distance = float(spec.distance) if spec is not None and spec.distance is not None else DISTANCE_FACTOR * dx
    bond_k = 2.0 * density / bond_time_step**2
    v_a = approach_speed(case)
    speed_k = density * (SPEED_MARGIN * v_a / distance) ** 2
    given = spec is not None and spec.stiffness is not None
    if given:
        k = float(spec.stiffness)
        k_min = density * (2.0 * v_a / distance) ** 2
        if k < k_min:
            raise CaseError(
                f"contact.stiffness: {k:.4g} N/m^4 is too soft for the approach speed {v_a:.3g} m/s: an "
                f"unbonded node would go deeper than half the contact distance (v sqrt(rho / k) > d_c / 2); "
                f"use contact.stiffness >= {k_min:.3g}"
            )
    else:
        k = max(bond_k, speed_k)
    indenters = indenters_of(case)
    x, y = lattice.coordinates
    real = lattice.real
    for ind in indenters:
        q0 = ind.structure.q0 if ind.structure is not None else 0.0  # a structure's initial displacement
        d, _, _ = ind.signed_distance(x[real] - q0 * ind.direction[0], y[real] - q0 * ind.direction[1], 0.0)
        j = int(np.argmin(d))
        if d[j] < distance * (1.0 - 1e-6):
            raise CaseError(
                f"{ind.label}{'.structure_initial_displacement' if q0 else ''}: overlaps the ice at t = 0: the node at ({x[real][j]:.4g}, {y[real][j]:.4g}) m is "
                f"{d[j]:.3g} m from the body's surface (< 0: inside), closer than the contact distance "
                f"{distance:.3g} m; place the body at least that far from every node (a face on the plate's edge "
                "is dx/2 from the first nodes)"
            )
    p = case.plate
    return ContactSetup(
        indenters=indenters,
        stiffness=k,
        stiffness_given=given,
        distance=distance,
        mu=float(spec.mu) if spec is not None else 0.0,
        bond_stiffness=bond_k,
        approach_speed=v_a,
        ice_speed=ice_speed(case),
        active=np.ascontiguousarray(real, dtype=np.uint8),
        x_first=float(x[0, 0]),
        y_first=float(y[0, 0]),
        dx=dx,
        volume=lattice.volume,
        thickness=p.thickness,
        density=density,
        self_contact=self_contact,
        self_distance=(
            float(spec.self_distance) if self_contact and spec.self_distance is not None else SELF_DISTANCE_FACTOR * dx
        ),
        lattice=lattice if self_contact else None,
        bonds=bonds if self_contact else None,
    )


def contact_info(setup: ContactSetup) -> dict:
    """For ``icepd info``: penalty, distance, friction, the indenters' widths, the compliant structures."""
    structures = {
        ind.label: {
            "mass": ind.structure.mass,
            "stiffness": ind.structure.stiffness,
            "frequency": ind.structure.frequency,
            "damping": ind.structure.damping,
        }
        for ind in setup.indenters
        if ind.structure is not None
    }
    return {
        **({"structures": structures} if structures else {}),
        "contact_stiffness": setup.stiffness,
        "contact_stiffness_default": not setup.stiffness_given,
        "contact_bond_stiffness": setup.bond_stiffness,
        "contact_distance": setup.distance,
        "contact_mu": setup.mu,
        "approach_speed": setup.approach_speed,
        "indenter_widths": [ind.width for ind in setup.indenters],
    }
