"""Bond classes and constants, pre-crack cuts and no-fail bonds.

Every bond gets a constant ``c`` (N/m^6), a critical stretch ``s0`` and a
kind (:data:`KIND_NAMES`).  The distinct ``(c, s0, kind)`` triples form a
small class table; the per-bond state is then one small integer per bond
(``code``, 0 = no bond or broken), which is all the force kernel reads.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from . import material
from .lattice import Lattice, neighbour_view

KIND_NONE, KIND_TYPE1, KIND_TYPE2, KIND_GRAIN_BOUNDARY = 0, 1, 2, 3
TIP_TOLERANCE = 1e-9
KIND_NAMES = {KIND_NONE: "none", KIND_TYPE1: "interior type 1", KIND_TYPE2: "interior type 2", KIND_GRAIN_BOUNDARY: "grain boundary"}


@dataclass
class BondSet:
    """All bonds of a model.

    Attributes:
        code: (K, NY, NX) current class code per bond (0 = none or broken); the
            solver's state, updated in place by the kernel
        initial_code: (K, NY, NX) class codes at t = 0 after pre-cracks
        geometric: (K, NY, NX) bool, bond exists before pre-cracks (damage reference)
        precrack_cut: (K, NY, NX) bool, removed by a pre-crack at t = 0
        c_table, s0_table: (C,) float64, bond constant (N/m^6) and critical stretch
        kind_table: (C,) int8, one of the KIND_* codes
    """

    code: np.ndarray
    initial_code: np.ndarray
    geometric: np.ndarray
    precrack_cut: np.ndarray
    c_table: np.ndarray
    s0_table: np.ndarray
    kind_table: np.ndarray

    @property
    def count(self) -> int:
        """Number of bonds (pairs) intact at t = 0."""
        return int(np.count_nonzero(self.initial_code)) // 2

    @property
    def directed_count(self) -> int:
        """Bond updates per force evaluation: every bond seen from both ends."""
        return int(np.count_nonzero(self.initial_code))

    def kind(self, codes: np.ndarray) -> np.ndarray:
        return self.kind_table[codes]

    def nbytes(self) -> int:
        return self.code.nbytes + self.initial_code.nbytes


def calibration_factor(lattice: Lattice) -> float:
    """Ratio of the continuum integral to the lattice sum for the bond energy.

    Eqs 6 and 10 integrate over a full disc; the grid sums over ``K`` discrete
    neighbours.  Matching the isotropic (orientation-averaged) energy,
    ``int_H |xi| dA = 2 pi delta^3 / 3`` against ``sum_k w_k |xi_k| dx^2``,
    gives the factor by which c1 is scaled (DESIGN.md: "the lattice is not
    the continuum").  With delta = 3.015 dx and partial volumes it is 1.160.
    """
    st = lattice.stencil
    lattice_sum = float(np.sum(st.weight * st.length)) * lattice.dx**2
    return (2.0 * math.pi * st.horizon**3 / 3.0) / lattice_sum


def lattice_directions(lattice: Lattice) -> np.ndarray:
    """Distinct bond directions modulo pi (rad), sorted: the angles a c-axis can snap to."""
    return np.unique(np.round(lattice.stencil.angle, 12))


def snap_angles(theta: np.ndarray, directions: np.ndarray) -> np.ndarray:
    """Index into ``directions`` of the direction nearest to each angle (mod pi)."""
    diff = np.abs(np.mod(np.asarray(theta)[:, None] - directions[None, :] + np.pi / 2, np.pi) - np.pi / 2)
    return np.argmin(diff, axis=1)


def direction_index(lattice: Lattice) -> np.ndarray:
    """(K,) index into :func:`lattice_directions` of each stencil offset."""
    return snap_angles(lattice.stencil.angle, lattice_directions(lattice))


def type2_constants(lattice: Lattice, q11: float, q22: float) -> np.ndarray:
    """c2 (N/m^6) for a c-axis along each lattice direction (Eq 11).

    beta = 1/2 sum_q |xi_q| V_q over the bonds along that direction, with the
    same partial-volume weights the force sum uses, so the type-2 bonds add
    exactly Q11 - Q22 to the stiffness along the c-axis.
    """
    st = lattice.stencil
    dirs = direction_index(lattice)
    out = np.empty(len(lattice_directions(lattice)))
    for d in range(len(out)):
        on = dirs == d
        beta = material.beta_sum(st.length[on], st.weight[on] * lattice.volume)
        out[d] = material.c2_constant(q11, q22, beta)
    return out


def neighbour_values(lattice: Lattice, node_values: np.ndarray, fill=0) -> np.ndarray:
    """(K, NY, NX): the value of ``node_values`` (NY, NX) at each bond's far end."""
    st = lattice.stencil
    out = np.full((st.size,) + lattice.shape, fill, dtype=node_values.dtype)
    for k in range(st.size):
        src, nb = neighbour_view(node_values, int(st.di[k]), int(st.dj[k]))
        out[k][src] = nb
    return out


def precrack_cuts(lattice: Lattice, segments) -> np.ndarray:
    """(K, NY, NX) bool: bonds whose segment crosses any pre-crack segment.

    A bond a->b crosses the crack p->q when a and b lie on different sides of
    the line through p, q and the intersection lies on the crack (0 <= t <= 1).
    A node exactly on the crack line counts as lying on its +x side (its +y
    side for a horizontal crack), whichever way the segment is given: a crack
    through a node column cuts the bonds from that column to the -x side only,
    as if the crack ran an infinitesimal distance to the left of the column.
    The crack is a closed segment: a bond passing through its end point (to
    within ``TIP_TOLERANCE`` of its length, against round-off) is cut.
    Each bond is decided once and mirrored, so both copies agree.
    """
    st = lattice.stencil
    x, y = lattice.coordinates
    # far-end coordinates taken from the grid itself (not x + di dx), so a node
    # lying exactly on the crack line is on it whichever end of a bond it is
    xb_all, yb_all = neighbour_values(lattice, x, np.nan), neighbour_values(lattice, y, np.nan)
    cut = np.zeros((st.size,) + lattice.shape, dtype=bool)
    for p, q in segments:
        if q[1] > p[1] or (q[1] == p[1] and q[0] < p[0]):
            p, q = q, p  # orient p->q downwards (or along +x): its left side is then +x (or +y)
        px, py = p
        tx, ty = q[0] - px, q[1] - py
        da = tx * (y - py) - ty * (x - px)
        for k in range(st.size):
            bx, by = st.di[k] * lattice.dx, st.dj[k] * lattice.dx  # bond vector b - a
            denom = tx * by - ty * bx
            if denom == 0.0:
                continue  # bond parallel to the crack never crosses it
            with np.errstate(invalid="ignore"):
                db = tx * (yb_all[k] - py) - ty * (xb_all[k] - px)
                crosses = (da >= 0) != (db >= 0)
                t = ((x - px) * by - (y - py) * bx) / denom
                cut[k] |= crosses & (t >= -TIP_TOLERANCE) & (t <= 1.0 + TIP_TOLERANCE) & np.isfinite(db)
    return lattice.stencil.mirror(cut) & lattice.bond_exists


def region_bonds(lattice: Lattice, node_mask: np.ndarray) -> np.ndarray:
    """(K, NY, NX) bool: bonds with at least one end in ``node_mask``."""
    return node_mask[None, :, :] | neighbour_values(lattice, node_mask, fill=False)


@dataclass(frozen=True)
class BondLaw:
    """Everything needed to give each bond its constant and critical stretch.

    ``grain`` is the (NY, NX) grain id of each node (None: isotropic plate);
    ``grain_direction`` the (G,) snapped lattice-direction index of each grain
    (paper law).  ``c_by_grain_direction`` (G, D) N/m^6, when given, selects
    the fitted law (:mod:`icepd.crystal_fit`): grain g's constant for bonds
    along lattice direction d; ``c1``, ``c2_by_direction`` and
    ``grain_direction`` are then not used for the constants.
    """

    c1: float
    s0_interior: float
    s0_grain_boundary: float
    c2_by_direction: np.ndarray | None = None
    grain: np.ndarray | None = None
    grain_direction: np.ndarray | None = None
    c_by_grain_direction: np.ndarray | None = None


def fitted_offset_bonds(c_by_grain_direction: np.ndarray, d: int, g_i: np.ndarray, g_j: np.ndarray,
                        s0_interior: float, s0_grain_boundary: float):
    """(c, s0, kind) of the bonds of one stencil offset under the fitted law.

    ``d``: the offset's lattice-direction index; ``g_i``/``g_j``: grain ids of
    the near and far ends, any shape (``g_j = -1``: no far node; such bonds
    are removed later).  A bond inside a grain gets that grain's constant for
    direction ``d`` (kind :data:`KIND_TYPE1`, "interior"); a bond between
    grains i and j gets the springs-in-series combination of the two grains'
    constants, :func:`icepd.material.harmonic_bond_constant` (Eq 13 with
    equal halves, l1 = l2, as the paper), with s0_GB (Eq 8).
    """
    c_i = c_by_grain_direction[g_i, d]
    c_j = c_by_grain_direction[np.maximum(g_j, 0), d]
    interior = g_i == g_j
    c = np.where(interior, c_i, material.harmonic_bond_constant(c_i, c_j))
    s0 = np.where(interior, s0_interior, s0_grain_boundary)
    kind = np.where(interior, KIND_TYPE1, KIND_GRAIN_BOUNDARY).astype(np.int8)
    return c, s0, kind


def assign_bonds(lattice: Lattice, law: BondLaw, cut: np.ndarray, no_fail: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per-bond (c, s0, kind), each (K, NY, NX), from the bond law (Eqs 9, 13-17, 8;
    or the fitted law, :func:`fitted_offset_bonds`).

    Bonds that do not exist or are cut get kind 0 and c = 0.
    """
    shape = (lattice.stencil.size,) + lattice.shape
    c = np.full(shape, law.c1)
    s0 = np.full(shape, law.s0_interior)
    kind = np.full(shape, KIND_TYPE1, dtype=np.int8)
    if law.grain is not None and law.c_by_grain_direction is not None:
        dirs = direction_index(lattice)
        g_j = neighbour_values(lattice, law.grain, fill=-1)
        for k in range(lattice.stencil.size):
            c[k], s0[k], kind[k] = fitted_offset_bonds(law.c_by_grain_direction, int(dirs[k]), law.grain, g_j[k],
                                                       law.s0_interior, law.s0_grain_boundary)
        c, s0, kind = (lattice.stencil.mirror(a) for a in (c, s0, kind))
    elif law.grain is not None:
        dirs = direction_index(lattice)[:, None, None]
        g_i = np.broadcast_to(law.grain, shape)
        g_j = neighbour_values(lattice, law.grain, fill=-1)
        c2 = law.c2_by_direction[dirs]
        match_i = law.grain_direction[g_i] == dirs
        match_j = (law.grain_direction[np.maximum(g_j, 0)] == dirs) & (g_j >= 0)
        interior = g_i == g_j
        c = np.where(interior, law.c1 + np.where(match_i, c2, 0.0), law.c1 + material.grain_boundary_c2eq(law.c1, c2, c2, match_i, match_j))
        kind = np.where(interior, np.where(match_i, KIND_TYPE2, KIND_TYPE1), KIND_GRAIN_BOUNDARY).astype(np.int8)
        s0 = np.where(interior, law.s0_interior, law.s0_grain_boundary)
        c, s0, kind = (lattice.stencil.mirror(a) for a in (c, s0, kind))
    s0 = np.where(no_fail, np.inf, s0)
    alive = lattice.bond_exists & ~cut
    return np.where(alive, c, 0.0), np.where(alive, s0, np.inf), np.where(alive, kind, KIND_NONE).astype(np.int8)


def compress(c: np.ndarray, s0: np.ndarray, kind: np.ndarray, geometric: np.ndarray, cut: np.ndarray) -> BondSet:
    """Turn per-bond (c, s0, kind) into class codes and tables (code 0 = no bond).

    Classes are numbered 1, 2, ... in lexicographic order of (c, s0, kind).
    """
    from .kernels.bond_state import first_seen_classes

    alive = kind != KIND_NONE
    seen = np.empty(c.size, dtype=np.int64)
    c_vals, s_vals, k_vals = first_seen_classes(np.ascontiguousarray(c, dtype=np.float64).ravel(),
                                                np.ascontiguousarray(s0, dtype=np.float64).ravel(),
                                                np.ascontiguousarray(kind, dtype=np.int8).ravel(),
                                                np.ascontiguousarray(alive).ravel(), seen)
    order = np.lexsort((k_vals, s_vals, c_vals))
    table = np.column_stack([c_vals[order], s_vals[order], k_vals[order].astype(float)])
    rank = np.empty(len(order) + 1, dtype=np.int64)
    rank[order] = np.arange(1, len(order) + 1)
    rank[-1] = 0  # seen == -1: no bond
    n_classes = len(table) + 1
    dtype = np.uint8 if n_classes <= 256 else np.uint16
    if n_classes > 65536:
        raise ValueError(f"too many distinct bond classes ({n_classes})")
    code = rank.astype(dtype)[seen].reshape(c.shape)
    c_table = np.concatenate([[0.0], table[:, 0]])
    s0_table = np.concatenate([[np.inf], table[:, 1]])
    kind_table = np.concatenate([[KIND_NONE], table[:, 2]]).astype(np.int8)
    return BondSet(code=code, initial_code=code.copy(), geometric=geometric, precrack_cut=cut,
                   c_table=c_table, s0_table=s0_table, kind_table=kind_table)


def build_bonds(lattice: Lattice, law: BondLaw, precracks=(), no_fail_nodes: np.ndarray | None = None) -> BondSet:
    """Bonds of a lattice: constants from ``law``, pre-crack segments removed,
    bonds touching ``no_fail_nodes`` (NY, NX) made unbreakable."""
    cut = precrack_cuts(lattice, precracks) if precracks else np.zeros((lattice.stencil.size,) + lattice.shape, dtype=bool)
    no_fail = region_bonds(lattice, no_fail_nodes) if no_fail_nodes is not None else np.zeros_like(cut)
    c, s0, kind = assign_bonds(lattice, law, cut, no_fail)
    return compress(c, s0, kind, geometric=lattice.bond_exists, cut=cut)


def damage(lattice: Lattice, bonds: BondSet, code: np.ndarray | None = None) -> np.ndarray:
    """(NY, NX) damage phi = 1 - (intact bond volume) / (geometric bond volume).

    Pre-crack bonds count as broken, so notches show as damaged from t = 0.
    Nodes without bonds get 0.
    """
    code = bonds.code if code is None else code
    w = lattice.stencil.weight[:, None, None]
    total = np.sum(w * bonds.geometric, axis=0)
    intact = np.sum(w * (code != 0), axis=0)
    with np.errstate(invalid="ignore", divide="ignore"):
        phi = np.where(total > 0, 1.0 - intact / total, 0.0)
    return phi


def stable_time_step(lattice: Lattice, bonds: BondSet, density: float) -> float:
    """Silling-Askari bound ``dt < sqrt(2 rho / sum_j V_j c_ij / |xi_ij|)`` (s), worst node."""
    st = lattice.stencil
    c = bonds.c_table[bonds.initial_code]
    stiffness = np.sum(c * (st.weight * lattice.volume / st.length)[:, None, None], axis=0)
    worst = float(stiffness.max())
    return math.sqrt(2.0 * density / worst) if worst > 0 else math.inf
