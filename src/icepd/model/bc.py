"""Boundary conditions as data: masks and values on the (NY, NX) grid.

The solvers apply them; the kernels never see them.  Every condition acts on
a node set: an ``edge`` (a shorthand, as in the paper) or a ``region`` of the
case, ``{box = [xmin, xmax, ymin, ymax]}`` or ``{disc = [x, y, r]}`` (m), which
selects the existing real nodes inside (a closed set, :mod:`icepd.core.geometry`).

- ``fixed`` holds the chosen displacement components at zero: on an edge the
  virtual layers outside it, on a region its nodes.
- ``layers = false`` on a fixed, velocity or displacement condition on an
  edge: it acts on the edge's outermost real row instead, and the edge gets
  no virtual layers.  Held in the load component only, that row is a roller
  grip: it contracts freely across the load, where the layers' bonds (held
  rows of material) restrain the Poisson contraction of the rows next to
  them and concentrate the stress at the grip's corners (docs/softening.md).
- ``velocity`` moves a component with a prescribed velocity from t = 0, or
  speeds it up linearly from rest over ``ramp`` seconds (virtual layers of
  an edge, or a region's nodes).
- ``displacement`` prescribes the final displacement (m) of a component
  (virtual layers of an edge, or a region's nodes); the solver decides how it
  gets there (load steps of a quasi-static solve).  Not for dynamic runs.
- ``traction`` P (Pa) on an edge becomes a body force density b = P / dx
  (N/m^3) on the existing nodes of the outermost real row, so the total force
  is P x (existing) edge length x thickness (Madenci & Oterkus convention).
- ``force`` F (N) in total, spread equally over the condition's nodes as the
  body force density F / (n V) (N/m^3): the outermost real row of an edge (as
  traction) or a region's nodes.
- ``pin`` holds components of the single real node nearest to a point (never
  a virtual-layer node; of nodes equally near, the one with the smallest y,
  then the smallest x); the case checks refuse a point outside the plate.

Bonds touching the nodes of a velocity or displacement condition never break
unless it says ``no_fail = false`` (a loading nose or a driven layer would
otherwise crush); those of other conditions break unless ``no_fail = true``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from icepd.case import Case, CaseError
from icepd.case.geometry_checks import KINEMATIC, edge_layers, on_layers  # KINEMATIC: prescribe a component
from icepd.core import geometry
from icepd.model.lattice import Lattice

AXIS = {"x": 0, "y": 1}
#: condition types whose bonds are no-fail unless ``no_fail = false``
NO_FAIL_BY_DEFAULT = ("velocity", "displacement")


@dataclass(frozen=True)
class ConditionNodes:
    """The nodes one ``[[bc]]`` acts on, for reports such as reaction forces.

    Attributes:
        name: the condition's ``name`` (default ``"bc.I"``)
        type: its ``type`` (fixed, velocity, displacement, traction, force, pin)
        mask: (NY, NX) bool, the nodes it acts on: the virtual layers of an
            edge (fixed, velocity, displacement), the outermost real row of an
            edge (traction, force, and the kinematic ones with ``layers = false``),
            a region's nodes, or the pinned node
        components: the components it prescribes or loads, e.g. ``("y",)``
        value: velocity (m/s), displacement (m), traction (Pa) or total force
            (N); None for fixed and pin
        edge: the edge, or None for a region or a pin
    """

    name: str
    type: str
    mask: np.ndarray
    components: tuple[str, ...]
    value: float | None = None
    edge: str | None = None

    def reaction(self, force: np.ndarray, volume: float) -> np.ndarray:
        """(2,) force (N) the condition exerts on the plate: ``-sum f_int V`` over ``mask``.

        ``force`` is the internal force density (2, NY, NX) (N/m^3) of a
        solver, ``volume`` the node volume (m^3).  At equilibrium this is the
        support reaction of a held or driven set, and the applied load of a
        force condition (there f_int = -b).
        """
        return -np.array([float(force[0][self.mask].sum()), float(force[1][self.mask].sum())]) * volume


@dataclass(frozen=True)
class Loads:
    """Boundary conditions on a lattice; arrays (2, NY, NX) are per component.

    Attributes:
        held: displacement component held at zero (fixed layers and regions,
            pins, and non-existent nodes)
        driven: component moved at a prescribed velocity
        velocity: the prescribed velocity (m/s) where ``driven`` (reached after the ramp)
        ramp: the time (s) over which ``velocity`` is reached from rest, 0: from t = 0
        body_force: body force density (N/m^3)
        no_fail: (NY, NX) nodes whose bonds never break
        reaction_edges: edges with fixed, velocity or displacement layers, for reaction forces
        displaced: component with a prescribed displacement
        displacement: the final prescribed displacement (m) where ``displaced``, 0 elsewhere
        conditions: one :class:`ConditionNodes` per ``[[bc]]``, in case order
    """

    held: np.ndarray
    driven: np.ndarray
    velocity: np.ndarray
    ramp: np.ndarray
    body_force: np.ndarray
    no_fail: np.ndarray
    reaction_edges: tuple[str, ...]
    displaced: np.ndarray | None = None
    displacement: np.ndarray | None = None
    conditions: tuple[ConditionNodes, ...] = ()

    def __post_init__(self):
        if self.displaced is None:  # built by hand (tests, benchmarks): no displacement conditions
            object.__setattr__(self, "displaced", np.zeros_like(self.held))
            object.__setattr__(self, "displacement", np.zeros(self.held.shape))

    def velocity_at(self, t: float, index: np.ndarray) -> np.ndarray:
        """Prescribed velocity (m/s) at time ``t`` (s) of the flat components ``index``."""
        v0 = self.velocity.ravel()[index]
        ramp = self.ramp.ravel()[index]
        with np.errstate(divide="ignore", invalid="ignore"):
            return v0 * np.where(ramp > 0, np.minimum(1.0, t / ramp), 1.0)

    @property
    def free(self) -> np.ndarray:
        """(2, NY, NX) bool: components integrated by the solver (not held, driven or displaced)."""
        return ~(self.held | self.driven | self.displaced)

    def condition(self, name: str) -> ConditionNodes:
        """The condition called ``name``."""
        for c in self.conditions:
            if c.name == name:
                return c
        raise KeyError(f"no boundary condition named {name!r}; have {[c.name for c in self.conditions]}")


def required_layers(case: Case) -> dict:
    """Virtual layers per edge: ``grid.virtual_layers`` outside every edge with a
    fixed, velocity or displacement condition, none elsewhere (the rule the case
    checks use too, :func:`icepd.case.geometry_checks.edge_layers`)."""
    return edge_layers(case)


def region_nodes(lattice: Lattice, region: dict) -> np.ndarray:
    """(NY, NX) bool: the existing real nodes in a condition's ``region`` (closed set)."""
    x, y = lattice.coordinates
    return geometry.region_mask(region, x, y, lattice.tolerance) & lattice.real


def condition_mask(lattice: Lattice, bc) -> np.ndarray:
    """(NY, NX) bool: the nodes a :class:`~icepd.case.schema.BCSpec` acts on (see :class:`ConditionNodes`)."""
    if bc.type == "pin":
        mask = np.zeros(lattice.shape, dtype=bool)
        mask[lattice.nearest_node(bc.at, lattice.real)] = True
        return mask
    if bc.region is not None:
        return region_nodes(lattice, bc.region)
    if on_layers(bc):
        return lattice.layer_mask(bc.edge)
    return lattice.edge_row(bc.edge)


def build_loads(case: Case, lattice: Lattice) -> Loads:
    """The case's ``[[bc]]`` entries on ``lattice``.

    Raises :class:`CaseError` when a condition selects no node, or when two
    conditions prescribe the same component of a node differently (a
    fixed condition and a pin may overlap: both hold it at zero).
    """
    shape = (2,) + lattice.shape
    held = np.zeros(shape, dtype=bool)
    driven = np.zeros(shape, dtype=bool)
    displaced = np.zeros(shape, dtype=bool)
    velocity = np.zeros(shape)
    displacement = np.zeros(shape)
    ramp = np.zeros(shape)
    body = np.zeros(shape)
    owner = np.full(shape, -1, dtype=np.int64)  # index of the kinematic condition prescribing each component
    no_fail = np.zeros(lattice.shape, dtype=bool)
    edges, conditions = [], []
    for i, bc in enumerate(case.bc):
        where = f"bc.{i}"
        mask = condition_mask(lattice, bc)
        if not mask.any():
            key = "region" if bc.region is not None else "edge"
            raise CaseError(f"{where}.{key}: selects no node of the plate")
        comps = tuple(bc.components) if bc.type in ("fixed", "pin") else (bc.component,)
        if bc.type in KINEMATIC:
            for comp in comps:
                _claim(owner[AXIS[comp]], mask, i, case.bc, comp, where)
        a = AXIS[comps[0]]
        if bc.type in ("fixed", "pin"):
            for comp in comps:
                held[AXIS[comp]] |= mask
        elif bc.type == "velocity":
            driven[a] |= mask
            velocity[a][mask] = bc.value
            ramp[a][mask] = bc.ramp or 0.0
        elif bc.type == "displacement":
            displaced[a] |= mask
            displacement[a][mask] = bc.value
        elif bc.type == "traction":
            body[a][mask] += bc.value / lattice.dx
        elif bc.type == "force":
            body[a][mask] += bc.value / (np.count_nonzero(mask) * lattice.volume)
        if bc.type != "pin" and (bc.no_fail if bc.no_fail is not None else bc.type in NO_FAIL_BY_DEFAULT):
            no_fail |= mask
        if on_layers(bc):
            edges.append(bc.edge)
        conditions.append(
            ConditionNodes(
                name=bc.name or where, type=bc.type, mask=mask, components=comps, value=bc.value, edge=bc.edge
            )
        )
    x, y = lattice.coordinates
    for r in case.no_fail:  # each holds real nodes and no virtual one (icepd.case.geometry_checks)
        no_fail |= geometry.box_mask(x, y, (r.xmin, r.xmax, r.ymin, r.ymax)) & lattice.real
    held |= ~lattice.exists[None]
    displaced &= ~held
    prescribed = held | driven | displaced
    for i, (bc, cond) in enumerate(zip(case.bc, conditions)):
        if bc.type in ("traction", "force") and np.any(prescribed[AXIS[bc.component]][cond.mask]):
            raise CaseError(
                f"bc.{i}: loads nodes whose u_{bc.component} another condition prescribes "
                "(the force there would be lost); keep force and prescribed nodes apart"
            )
    return Loads(
        held=held,
        driven=driven & ~held & ~displaced,
        velocity=velocity,
        ramp=ramp,
        body_force=body,
        no_fail=no_fail & lattice.exists,
        reaction_edges=tuple(dict.fromkeys(edges)),
        displaced=displaced,
        displacement=np.where(displaced, displacement, 0.0),
        conditions=tuple(conditions),
    )


def _claim(owner: np.ndarray, mask: np.ndarray, i: int, bcs, comp: str, where: str) -> None:
    """Record condition ``i`` as prescribing ``comp`` on ``mask``; two different
    prescriptions of one component of one node are an error."""
    taken = owner[mask]
    for j in np.unique(taken[taken >= 0]):
        other = bcs[int(j)]
        if (other.type, other.value if other.type != "fixed" else None) != (
            bcs[i].type,
            bcs[i].value if bcs[i].type != "fixed" else None,
        ):
            raise CaseError(f"{where}: prescribes u_{comp} of nodes that bc.{int(j)} ({other.type}) also prescribes")
    owner[mask] = i
