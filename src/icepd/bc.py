"""Boundary conditions as data: masks and values on the (NY, NX) grid.

The solvers apply them; the kernels never see them.

- ``fixed`` virtual layers hold the chosen displacement components at zero.
- ``velocity`` virtual layers move with a prescribed velocity component from
  t = 0, or speed up linearly from rest over ``ramp`` seconds; their bonds
  are no-fail unless the case says otherwise.
- ``traction`` P (Pa) on an edge becomes a body force density b = P / dx
  (N/m^3) on the outermost row of real nodes, so the total force is
  P x edge length x thickness (Madenci & Oterkus convention).
- ``pin`` holds components of the single node nearest to a point.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .case import Case
from .lattice import Lattice

AXIS = {"x": 0, "y": 1}


@dataclass(frozen=True)
class Loads:
    """Boundary conditions on a lattice; arrays (2, NY, NX) are per component.

    Attributes:
        held: displacement component held at zero (fixed layers, pins, and
            non-existent corner nodes)
        driven: component moved at a prescribed velocity
        velocity: the prescribed velocity (m/s) where ``driven`` (reached after the ramp)
        ramp: the time (s) over which ``velocity`` is reached from rest, 0: from t = 0
        body_force: body force density (N/m^3)
        no_fail: (NY, NX) nodes whose bonds never break
        reaction_edges: edges with fixed or velocity layers, for reaction forces
    """

    held: np.ndarray
    driven: np.ndarray
    velocity: np.ndarray
    ramp: np.ndarray
    body_force: np.ndarray
    no_fail: np.ndarray
    reaction_edges: tuple[str, ...]

    def velocity_at(self, t: float, index: np.ndarray) -> np.ndarray:
        """Prescribed velocity (m/s) at time ``t`` (s) of the flat components ``index``."""
        v0 = self.velocity.ravel()[index]
        ramp = self.ramp.ravel()[index]
        with np.errstate(divide="ignore", invalid="ignore"):
            return v0 * np.where(ramp > 0, np.minimum(1.0, t / ramp), 1.0)

    @property
    def free(self) -> np.ndarray:
        """(2, NY, NX) bool: components integrated by the equation of motion."""
        return ~(self.held | self.driven)


def required_layers(case: Case) -> dict:
    """Virtual layers per edge: ``grid.virtual_layers`` outside every edge with a
    fixed or velocity condition, none elsewhere."""
    layers = {e: 0 for e in ("left", "right", "bottom", "top")}
    for bc in case.bc:
        if bc.type in ("fixed", "velocity"):
            layers[bc.edge] = case.grid.virtual_layers
    return layers


def build_loads(case: Case, lattice: Lattice) -> Loads:
    shape = (2,) + lattice.shape
    held = np.zeros(shape, dtype=bool)
    driven = np.zeros(shape, dtype=bool)
    velocity = np.zeros(shape)
    ramp = np.zeros(shape)
    body = np.zeros(shape)
    no_fail = np.zeros(lattice.shape, dtype=bool)
    edges = []
    for bc in case.bc:
        if bc.type == "fixed":
            layer = lattice.layer_mask(bc.edge)
            for comp in bc.components:
                held[AXIS[comp]] |= layer
            edges.append(bc.edge)
        elif bc.type == "velocity":
            layer = lattice.layer_mask(bc.edge)
            a = AXIS[bc.component]
            driven[a] |= layer
            velocity[a][layer] = bc.value
            ramp[a][layer] = bc.ramp or 0.0
            if bc.no_fail is not False:
                no_fail |= layer
            edges.append(bc.edge)
        elif bc.type == "traction":
            body[AXIS[bc.component]][lattice.edge_row(bc.edge)] += bc.value / lattice.dx
        elif bc.type == "pin":
            iy, ix = lattice.nearest_node(bc.at)
            for comp in bc.components:
                held[AXIS[comp], iy, ix] = True
    x, y = lattice.coordinates
    for r in case.no_fail:
        no_fail |= (x >= r.xmin) & (x <= r.xmax) & (y >= r.ymin) & (y <= r.ymax)
    held |= ~lattice.exists[None]
    return Loads(held=held, driven=driven & ~held, velocity=velocity, ramp=ramp, body_force=body,
                 no_fail=no_fail & lattice.exists, reaction_edges=tuple(dict.fromkeys(edges)))
