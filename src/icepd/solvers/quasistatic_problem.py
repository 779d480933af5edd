"""The fixed part of a quasi-static solve: conditions, prescribed components, bonds, solver and options.

Apart from :mod:`.quasistatic` (which re-exports the public names: ``AXIS``, ``LOCAL_RADIUS``,
``Condition``, ``conditions``, ``control_condition``, ``prescribed_components``) so that the solver
module holds the algorithm of its docstring only: :func:`set_up` builds the :class:`Problem` once,
and nothing changes it afterwards (but ``model.bonds.code``, which the solver updates as bonds break).

Degrees of freedom are ``dof = 2 (iy NX + ix) + a`` (:mod:`.stiffness`), ``2 N`` of them; ``nb`` is the
number of bonds of the bond list (each pair once).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from icepd.model import Model
from icepd.model.bonds import KIND_GRAIN_BOUNDARY
from icepd.solvers.stiffness import BondList, LocalRelaxation, StiffnessSolver, bond_list

AXIS = {"x": 0, "y": 1}
#: cascade rounds re-equilibrate the nodes within this many stencil reaches of the broken bonds
LOCAL_RADIUS = 3


@dataclass(frozen=True)
class Condition:
    """A node set with a condition: name, type, (NY, NX) mask, components (axis indices)."""

    name: str
    type: str
    mask: np.ndarray
    components: tuple[int, ...]


def conditions(model: Model) -> list[Condition]:
    """The model's conditions (``loads.conditions``), for reactions and the control condition."""
    out = []
    for c in getattr(model.loads, "conditions", ()) or ():
        comps = tuple(AXIS[a] if isinstance(a, str) else int(a) for a in c.components)
        out.append(Condition(name=c.name, type=c.type, mask=np.asarray(c.mask, dtype=bool), components=comps))
    return out


def control_condition(model: Model, conds: list[Condition]) -> tuple[Condition, int, float]:
    """(condition, axis, final displacement in m) of the first displacement condition with a non-zero value."""
    disp = model.loads.displacement
    for c in conds:
        if c.type != "displacement":
            continue
        for a in c.components:
            values = disp[a][c.mask]
            if values.size and np.any(values != 0.0):
                return c, a, float(values[np.argmax(np.abs(values))])
    raise ValueError(
        "quasi-static runs are displacement-controlled: add a [[bc]] type = 'displacement' with a non-zero value"
    )


def prescribed_components(model: Model) -> tuple[np.ndarray, np.ndarray]:
    """(2, NY, NX) bool of the prescribed components and their final values (m).

    Held components (fixed layers, pins, absent nodes) are prescribed at 0,
    displaced ones at their final value; velocity conditions are refused by
    the case checks and would be held here.
    """
    loads = model.loads
    displaced = loads.displaced
    fixed = loads.held | displaced | loads.driven
    values = np.where(displaced & ~loads.held, loads.displacement, 0.0)
    return fixed, values


@dataclass(frozen=True)
class Problem:
    """What stays fixed during a quasi-static solve: the model's linear system and the run's options.

    Attributes:
        model: the model; its ``bonds.code`` is updated as bonds break
        bonds: the bond list: elongation matrix ``B`` (nb, 2 N), stiffnesses ``k`` (nb,) N/m
        solver: the sparse solver of ``K_ff u_f = b``
        local: the window relaxation of ``cascade = "local"``; None for ``"global"``
        prescribed: (2 N,) prescribed displacements at load factor 1 (m; 0 on the free components)
        body_force: (2 N,) external node forces at load factor 1 (N; 0 on the prescribed components)
        grain_boundary: (nb,) bool, the bonds across a grain boundary
        inverse_length: (nb,) ``1 / |xi|`` (1/m)
        inverse_critical_stretch: (nb,) ``1 / s0``; 0 where a bond cannot break (no-fail, breaking off)
        control_name: the control condition; ``control_axis`` its component (0 x, 1 y) and
            ``final_displacement`` its prescribed value at load factor 1 (m)
        control_dofs: the dofs of the control condition's nodes in that component
        reaction_dofs: ``reaction_<name>_<x|y>`` -> the dofs of each condition's nodes in that component
        load_steps, break_band, max_solves, stop_force_fraction, snapshot_every, cascade: the options
            of :func:`~.quasistatic.solve_quasistatic`
        saw_tau, saw_g: softening bonds: the saw-tooth (:func:`icepd.core.softening.saw_tooth`), each
            (T,): tooth n fails at ``saw_tau[n] s0`` with ``saw_g[n]`` of the bond's stiffness; None for
            brittle bonds (or without breaking)
    """

    model: Model
    bonds: BondList
    solver: StiffnessSolver
    local: LocalRelaxation | None
    prescribed: np.ndarray
    body_force: np.ndarray
    grain_boundary: np.ndarray
    inverse_length: np.ndarray
    inverse_critical_stretch: np.ndarray
    control_name: str
    control_axis: int
    final_displacement: float
    control_dofs: np.ndarray
    reaction_dofs: dict[str, np.ndarray]
    load_steps: int
    break_band: float
    max_solves: int
    stop_force_fraction: float
    snapshot_every: int
    cascade: str
    saw_tau: np.ndarray | None = None
    saw_g: np.ndarray | None = None


def set_up(
    model: Model,
    *,
    load_steps: int,
    break_band: float,
    max_solves: int,
    stop_force_fraction: float,
    breaking: bool,
    snapshot_every: int,
    cascade: str,
    teeth: int = 16,
) -> Problem:
    """The fixed linear system of ``model`` with the run's options (those of ``solve_quasistatic``).

    Raises ValueError for an unknown ``cascade`` or a model without a displacement condition.
    """
    if cascade not in ("global", "local"):
        raise ValueError(f"cascade must be 'global' or 'local', got {cascade!r}")
    lat, loads = model.lattice, model.loads
    conds = conditions(model)
    control, axis, final = control_condition(model, conds)
    fixed, values = prescribed_components(model)
    bonds = bond_list(model)
    fixed_dof = dof_vector(fixed)
    body_force = np.where(fixed_dof, 0.0, dof_vector(loads.body_force) * lat.volume)
    width = int(max(np.abs(lat.stencil.di).max(), np.abs(lat.stencil.dj).max()))  # stencil reach (nodes)
    solver = StiffnessSolver(bonds, ~fixed_dof, lat.shape[1], width)
    local = (
        None
        if cascade == "global"
        else LocalRelaxation(bonds, ~fixed_dof, body_force, lat.shape, radius=LOCAL_RADIUS * width, width=width)
    )
    breakable = np.isfinite(bonds.s0) & breaking
    saw_tau = saw_g = None
    if model.bonds.softening is not None and breaking:
        from icepd.core.softening import saw_tooth

        saw_tau, saw_g = saw_tooth(model.bonds.softening, teeth)
    return Problem(
        model=model,
        bonds=bonds,
        solver=solver,
        local=local,
        prescribed=dof_vector(values),
        body_force=body_force,
        grain_boundary=bonds.kind == KIND_GRAIN_BOUNDARY,
        inverse_length=1.0 / bonds.length,
        inverse_critical_stretch=np.where(breakable, 1.0 / np.where(breakable, bonds.s0, 1.0), 0.0),
        control_name=control.name,
        control_axis=axis,
        final_displacement=final,
        control_dofs=2 * np.flatnonzero(control.mask.ravel()) + axis,
        reaction_dofs=reaction_dofs(conds),
        load_steps=load_steps,
        break_band=break_band,
        max_solves=max_solves,
        stop_force_fraction=stop_force_fraction,
        snapshot_every=snapshot_every,
        cascade=cascade,
        saw_tau=saw_tau,
        saw_g=saw_g,
    )


def dof_vector(node_field: np.ndarray) -> np.ndarray:
    """(2 N,) from a (2, NY, NX) node field, ``dof = 2 (iy NX + ix) + a``."""
    return np.stack([node_field[0].ravel(), node_field[1].ravel()], axis=1).ravel()


def reaction_dofs(conds: list[Condition]) -> dict[str, np.ndarray]:
    """``reaction_<name>_<x|y>`` -> the dofs of each condition's nodes in that component."""
    out = {}
    for c in conds:
        nodes = np.flatnonzero(c.mask.ravel())
        for a, name in ((0, "x"), (1, "y")):
            out[f"reaction_{c.name}_{name}"] = 2 * nodes + a
    return out
