"""Bond classes and constants, pre-crack cuts and no-fail bonds.

Every bond gets a constant ``c`` (N/m^6), a critical stretch ``s0`` and a
kind (:data:`KIND_NAMES`).  The distinct ``(c, s0, kind)`` triples form a
small class table; the per-bond state is then one small integer per bond
(``code``, 0 = no bond or broken), which is all the force kernel reads.

(About 440 lines: the class table, the pre-crack cuts and the no-fail bonds
share the per-offset stencil helpers at the top; apart they would import each
other.)
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from icepd.core import material
from icepd.model.lattice import Lattice, neighbour_view

KIND_NONE, KIND_TYPE1, KIND_TYPE2, KIND_GRAIN_BOUNDARY = 0, 1, 2, 3
#: the most class codes (0 = no bond included) the 16-bit code holds
MAX_CLASSES = 65536
TIP_TOLERANCE = 1e-9
KIND_NAMES = {
    KIND_NONE: "none",
    KIND_TYPE1: "interior type 1",
    KIND_TYPE2: "interior type 2",
    KIND_GRAIN_BOUNDARY: "grain boundary",
}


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
        softening: None for brittle bonds (``pmb``); for a softening law
            (:mod:`icepd.core.softening`) its :class:`~icepd.core.softening.Shape`,
            the same for every class: ``s0_table`` then holds each class's
            strength stretch and a bond breaks at ``softening.ratio * s0``
        stretch_max: (K, NY, NX) float64, each bond's largest stretch so far
            (softening bonds only, else None); solver state like ``code``, kept
            on the half-stencil copies (:func:`~icepd.kernels.bond_force.half_stencil`)
        compress_table: (C,) float64 stretch (< 0) below which a class breaks in
            compression (``material.compressive_strength``); None: bonds fail in
            tension only
        residual_table, plastic: with ``material.crushed_strength``, (C,) the
            stretch of a crushed bond's residual strength and (K, NY, NX) float64
            each bond's plastic stretch (< 0: crushed; the half-stencil copy's is
            the state, the other copy keeps the value at crushing); else None.  A
            crushed bond has its class's twin code (:meth:`crush_instead`)
    """

    code: np.ndarray
    initial_code: np.ndarray
    geometric: np.ndarray
    precrack_cut: np.ndarray
    c_table: np.ndarray
    s0_table: np.ndarray
    kind_table: np.ndarray
    softening: object | None = None  # icepd.core.softening.Shape
    stretch_max: np.ndarray | None = None
    compress_table: np.ndarray | None = None
    residual_table: np.ndarray | None = None
    plastic: np.ndarray | None = None

    def crush_instead(self, residual: float) -> None:
        """Bonds that fail in compression are crushed, not broken: no tension, compression up to
        the stretch ``-residual`` (> 0 given), elastic-perfectly plastic (the kernel's
        ``_crushed``).  Allocates :attr:`plastic` (zeros) and :attr:`residual_table`.

        Every class ``cd`` of the ``n`` gets a twin ``cd + n``, the code of its crushed bonds
        (the force kernel reads a bond's plastic stretch only for twin codes): the class tables
        (``c_table``, ``s0_table``, ``kind_table``, ``compress_table``) double, the twin rows
        copies of their class's, so a table looked up by a crushed bond's code gives its class's
        values; ``code`` becomes uint16 where uint8 no longer holds ``2 n`` codes."""
        n = len(self.c_table)
        if 2 * n > MAX_CLASSES:
            raise ValueError(f"crushed bonds need twice the {n} bond classes in {MAX_CLASSES} codes")
        self.c_table, self.s0_table, self.kind_table = (
            np.tile(t, 2) for t in (self.c_table, self.s0_table, self.kind_table)
        )
        if self.compress_table is not None:
            self.compress_table = np.tile(self.compress_table, 2)
        if 2 * n > np.iinfo(self.code.dtype).max + 1:
            self.code = self.code.astype(np.uint16)
        self.residual_table = np.where(np.isfinite(self.s0_table), float(residual), np.inf)
        self.plastic = np.zeros(self.code.shape)

    @property
    def classes(self) -> int:
        """Number of bond classes (code 0 included), without the crushed twins of :meth:`crush_instead`."""
        return len(self.c_table) // 2 if self.plastic is not None else len(self.c_table)

    def crushed(self) -> np.ndarray:
        """(K, NY, NX) bool: the stored bonds that are crushed (both copies; none without crushing)."""
        if self.plastic is None:
            return np.zeros(self.code.shape, dtype=bool)
        return (self.plastic < 0.0) & (self.code != 0)

    def fail_in_compression(self, stretch: float) -> None:
        """Let every breakable class also break at the compressive stretch ``-stretch`` (> 0 given).

        Sets :attr:`compress_table` (C,): ``-stretch`` where the class has a finite
        tensile limit, ``-inf`` for the no-bond code and unbreakable (no-fail) classes.
        """
        self.compress_table = np.where(np.isfinite(self.s0_table), -float(stretch), -np.inf)

    def soften(self, shape) -> None:
        """Give the bonds the softening envelope ``shape`` (allocates :attr:`stretch_max`, zeros)."""
        self.softening = shape
        self.stretch_max = np.zeros(self.code.shape)

    @property
    def break_table(self) -> np.ndarray:
        """(C,) the stretch at which each class breaks: ``s0`` (brittle) or ``sf`` (softening)."""
        if self.softening is None:
            return self.s0_table
        from icepd.core.softening import kernel_tables

        return kernel_tables(self.s0_table, self.softening)[0]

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
        extra = self.stretch_max.nbytes if self.stretch_max is not None else 0
        return self.code.nbytes + self.initial_code.nbytes + extra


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


def neighbour_value(lattice: Lattice, node_values: np.ndarray, k: int, fill=0) -> np.ndarray:
    """(NY, NX): the value of ``node_values`` (NY, NX) at the far end of each node's
    bond along stencil offset ``k`` (``fill`` where the far end is off the grid)."""
    st = lattice.stencil
    out = np.full(lattice.shape, fill, dtype=node_values.dtype)
    src, nb = neighbour_view(node_values, int(st.di[k]), int(st.dj[k]))
    out[src] = nb
    return out


def neighbour_values(lattice: Lattice, node_values: np.ndarray, fill=0) -> np.ndarray:
    """(K, NY, NX): the value of ``node_values`` (NY, NX) at each bond's far end
    (all offsets at once; the model build works offset by offset instead)."""
    return np.stack([neighbour_value(lattice, node_values, k, fill) for k in range(lattice.stencil.size)])


def primary_offsets(stencil) -> list[int]:
    """The offsets ``k`` whose opposite has a higher index: the copy of a bond that
    :meth:`~icepd.model.lattice.Stencil.mirror` keeps (the other copy takes its value)."""
    return [k for k in range(stencil.size) if int(stencil.opposite[k]) > k]


def mirror_offset(stencil, per_bond: np.ndarray, k: int) -> None:
    """Copy offset ``k``'s values of the (K, NY, NX) array ``per_bond`` to the other copy
    of each bond (offset ``opposite[k]`` at the far node), in place; what
    :meth:`~icepd.model.lattice.Stencil.mirror` does for one offset."""
    src, twin = neighbour_view(per_bond[int(stencil.opposite[k])], int(stencil.di[k]), int(stencil.dj[k]))
    twin[...] = per_bond[k][src]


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
    Each bond is decided once (offsets :func:`primary_offsets`) and mirrored,
    so both copies agree.  Only nodes within a horizon of the crack's
    bounding box are tested (a bond is at most a horizon long), one offset
    at a time, so no per-bond temporaries are made.
    """
    st = lattice.stencil
    x, y = lattice.coordinates
    ny, nx = lattice.shape
    cut = np.zeros((st.size,) + lattice.shape, dtype=bool)
    reach = st.horizon + 2.0 * lattice.dx
    boxes = []
    for p, q in segments:
        if q[1] > p[1] or (q[1] == p[1] and q[0] < p[0]):
            p, q = q, p  # orient p->q downwards (or along +x): its left side is then +x (or +y)
        cols = np.flatnonzero((x[0] >= min(p[0], q[0]) - reach) & (x[0] <= max(p[0], q[0]) + reach))
        rows = np.flatnonzero((y[:, 0] >= min(p[1], q[1]) - reach) & (y[:, 0] <= max(p[1], q[1]) + reach))
        if len(cols) and len(rows):
            boxes.append((p, q, (slice(rows[0], rows[-1] + 1), slice(cols[0], cols[-1] + 1))))
    for k in primary_offsets(st):
        if not boxes:
            break
        # far-end coordinates taken from the grid itself (not x + di dx), so a node
        # lying exactly on the crack line is on it whichever end of a bond it is
        xb_all, yb_all = neighbour_value(lattice, x, k, np.nan), neighbour_value(lattice, y, k, np.nan)
        bx, by = st.di[k] * lattice.dx, st.dj[k] * lattice.dx  # bond vector b - a
        for (px, py), q, box in boxes:
            tx, ty = q[0] - px, q[1] - py
            denom = tx * by - ty * bx
            if denom == 0.0:
                continue  # bond parallel to the crack never crosses it
            xa, ya, xb, yb = x[box], y[box], xb_all[box], yb_all[box]
            da = tx * (ya - py) - ty * (xa - px)
            with np.errstate(invalid="ignore"):
                db = tx * (yb - py) - ty * (xb - px)
                crosses = (da >= 0) != (db >= 0)
                t = ((xa - px) * by - (ya - py) * bx) / denom
                cut[k][box] |= crosses & (t >= -TIP_TOLERANCE) & (t <= 1.0 + TIP_TOLERANCE) & np.isfinite(db)
    for k in primary_offsets(st):
        mirror_offset(st, cut, k)
    cut &= lattice.bond_exists
    return cut


def region_bond(lattice: Lattice, node_mask: np.ndarray, k: int) -> np.ndarray:
    """(NY, NX) bool: the bonds along offset ``k`` with at least one end in ``node_mask``."""
    return node_mask | neighbour_value(lattice, node_mask, k, fill=False)


def region_bonds(lattice: Lattice, node_mask: np.ndarray) -> np.ndarray:
    """(K, NY, NX) bool: bonds with at least one end in ``node_mask``."""
    return np.stack([region_bond(lattice, node_mask, k) for k in range(lattice.stencil.size)])


@dataclass(frozen=True)
class BondLaw:
    """Everything needed to give each bond its constant and critical stretch.

    ``grain`` is the (NY, NX) grain id of each node (None: isotropic plate);
    ``grain_direction`` the (G,) snapped lattice-direction index of each grain
    (paper law).  ``c_by_grain_direction`` (G, D) N/m^6, when given, selects
    the fitted law (:mod:`icepd.model.crystal_fit`): grain g's constant for bonds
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


def fitted_offset_bonds(
    c_by_grain_direction: np.ndarray,
    d: int,
    g_i: np.ndarray,
    g_j: np.ndarray,
    s0_interior: float,
    s0_grain_boundary: float,
):
    """(c, s0, kind) of the bonds of one stencil offset under the fitted law.

    ``d``: the offset's lattice-direction index; ``g_i``/``g_j``: grain ids of
    the near and far ends, any shape (``g_j = -1``: no far node; such bonds
    are removed later).  A bond inside a grain gets that grain's constant for
    direction ``d`` (kind :data:`KIND_TYPE1`, "interior"); a bond between
    grains i and j gets the springs-in-series combination of the two grains'
    constants, :func:`icepd.core.material.harmonic_bond_constant` (Eq 13 with
    equal halves, l1 = l2, as the paper), with s0_GB (Eq 8).
    """
    c_i = c_by_grain_direction[g_i, d]
    c_j = c_by_grain_direction[np.maximum(g_j, 0), d]
    interior = g_i == g_j
    c = np.where(interior, c_i, material.harmonic_bond_constant(c_i, c_j))
    s0 = np.where(interior, s0_interior, s0_grain_boundary)
    kind = np.where(interior, KIND_TYPE1, KIND_GRAIN_BOUNDARY).astype(np.int8)
    return c, s0, kind


def offset_bonds(lattice: Lattice, law: BondLaw, k: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(c, s0, kind), each (NY, NX), of the bonds along stencil offset ``k`` from the bond
    law (Eqs 9, 13-17, 8; or the fitted law, :func:`fitted_offset_bonds`), before
    existence, pre-cracks and no-fail zones are applied.

    For a polycrystal this is the copy of each bond seen from its near end;
    the build keeps the copies of :func:`primary_offsets` and mirrors them.
    """
    shape = lattice.shape
    if law.grain is None:
        return np.full(shape, law.c1), np.full(shape, law.s0_interior), np.full(shape, KIND_TYPE1, dtype=np.int8)
    d = int(direction_index(lattice)[k])
    g_i = law.grain
    g_j = neighbour_value(lattice, law.grain, k, fill=-1)
    if law.c_by_grain_direction is not None:
        return fitted_offset_bonds(law.c_by_grain_direction, d, g_i, g_j, law.s0_interior, law.s0_grain_boundary)
    c2 = law.c2_by_direction[d]
    match_i = law.grain_direction[g_i] == d
    match_j = (law.grain_direction[np.maximum(g_j, 0)] == d) & (g_j >= 0)
    interior = g_i == g_j
    c = np.where(
        interior,
        law.c1 + np.where(match_i, c2, 0.0),
        law.c1 + material.grain_boundary_c2eq(law.c1, c2, c2, match_i, match_j),
    )
    kind = np.where(interior, np.where(match_i, KIND_TYPE2, KIND_TYPE1), KIND_GRAIN_BOUNDARY).astype(np.int8)
    s0 = np.where(interior, law.s0_interior, law.s0_grain_boundary)
    return c, s0, kind


def assign_bonds(
    lattice: Lattice, law: BondLaw, cut: np.ndarray, no_fail: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per-bond (c, s0, kind), each (K, NY, NX), from the bond law (:func:`offset_bonds`,
    mirrored); ``no_fail`` (K, NY, NX) bonds get s0 = inf.  Bonds that do not exist or
    are cut get kind 0 and c = 0.

    All bonds at once, as float64 arrays (16 bytes a bond and temporaries):
    for analysis and tests; :func:`build_bonds` goes offset by offset instead.
    """
    st = lattice.stencil
    parts = [offset_bonds(lattice, law, k) for k in range(st.size)]
    c, s0, kind = (np.stack([p[i] for p in parts]) for i in range(3))
    if law.grain is not None:
        c, s0, kind = (st.mirror(a) for a in (c, s0, kind))
    s0 = np.where(no_fail, np.inf, s0)
    alive = lattice.bond_exists & ~cut
    return np.where(alive, c, 0.0), np.where(alive, s0, np.inf), np.where(alive, kind, KIND_NONE).astype(np.int8)


class ClassTable:
    """The distinct (c, s0, kind) bond classes met so far, numbered 1, 2, ... in the
    order first seen (0: no bond); :meth:`tables` renumbers them in lexicographic
    order of (c, s0, kind), the numbering of the codes."""

    def __init__(self):
        self.index: dict = {}

    def add(self, c: np.ndarray, s0: np.ndarray, kind: np.ndarray, alive: np.ndarray, seen: np.ndarray) -> np.ndarray:
        """Provisional class numbers (any shape, as ``c``) of the ``alive`` bonds, 0 elsewhere.

        ``seen``: int64 scratch with ``c.size`` entries."""
        from icepd.kernels.bond_state import first_seen_classes

        flat = seen[: c.size]
        c_vals, s_vals, k_vals = first_seen_classes(
            np.ascontiguousarray(c, dtype=np.float64).ravel(),
            np.ascontiguousarray(s0, dtype=np.float64).ravel(),
            np.ascontiguousarray(kind, dtype=np.int8).ravel(),
            np.ascontiguousarray(alive).ravel(),
            flat,
        )
        local = np.zeros(len(c_vals) + 1, dtype=np.int64)  # flat == -1 (not alive) reads the last entry: 0
        for i, key in enumerate(zip(c_vals.tolist(), s_vals.tolist(), k_vals.tolist())):
            local[i] = self.index.setdefault(key, len(self.index) + 1)
        if len(self.index) >= MAX_CLASSES:
            raise ValueError(f"too many distinct bond classes ({len(self.index) + 1})")
        return local[flat].reshape(c.shape)

    def tables(self):
        """(rank, c_table, s0_table, kind_table, code dtype): ``rank[provisional]`` is the code."""
        keys = list(self.index)
        c_vals = np.array([k[0] for k in keys], dtype=np.float64)
        s_vals = np.array([k[1] for k in keys], dtype=np.float64)
        k_vals = np.array([k[2] for k in keys], dtype=np.int64)
        order = np.lexsort((k_vals, s_vals, c_vals))
        n_classes = len(keys) + 1
        dtype = np.uint8 if n_classes <= 256 else np.uint16
        rank = np.zeros(n_classes, dtype=dtype)
        rank[1 + order] = np.arange(1, n_classes)
        c_table = np.concatenate([[0.0], c_vals[order]])
        s0_table = np.concatenate([[np.inf], s_vals[order]])
        kind_table = np.concatenate([[KIND_NONE], k_vals[order]]).astype(np.int8)
        return rank, c_table, s0_table, kind_table, dtype


def compress(c: np.ndarray, s0: np.ndarray, kind: np.ndarray, geometric: np.ndarray, cut: np.ndarray) -> BondSet:
    """Turn per-bond (c, s0, kind) into class codes and tables (code 0 = no bond).

    Classes are numbered 1, 2, ... in lexicographic order of (c, s0, kind).
    """
    classes = ClassTable()
    provisional = classes.add(c, s0, kind, kind != KIND_NONE, np.empty(c.size, dtype=np.int64))
    rank, c_table, s0_table, kind_table, _ = classes.tables()
    code = rank[provisional]
    return BondSet(
        code=code,
        initial_code=code.copy(),
        geometric=geometric,
        precrack_cut=cut,
        c_table=c_table,
        s0_table=s0_table,
        kind_table=kind_table,
    )


def build_bonds(
    lattice: Lattice,
    law: BondLaw,
    precracks=(),
    no_fail_nodes: np.ndarray | None = None,
    extra_cuts: np.ndarray | None = None,
    scale=None,
) -> BondSet:
    """Bonds of a lattice: constants from ``law``, pre-crack segments removed (and the (K, NY, NX)
    ``extra_cuts``, which count as pre-crack cuts), bonds touching ``no_fail_nodes`` (NY, NX) made
    unbreakable.  ``scale``: None, or an object whose ``bond_factor(k)`` gives the (NY, NX) factor
    on the constants of offset ``k``'s bonds, the same from both ends (the surface correction,
    :mod:`icepd.model.surface`); the classes are then those of the scaled constants.

    Built one offset at a time (the copies of :func:`primary_offsets`, then
    mirrored), so the per-bond arrays made are the final ones: the codes
    (1 byte a bond, 2 with more than 255 classes), the initial codes, the
    geometric bonds and the pre-crack cuts (1 byte each), plus a 2-byte
    provisional class number per bond pair while the classes are collected.
    The codes are those of :func:`compress` on :func:`assign_bonds`'s arrays.
    """
    st = lattice.stencil
    shape = (st.size,) + lattice.shape
    geometric = lattice.bond_exists
    cut = precrack_cuts(lattice, precracks) if precracks else np.zeros(shape, dtype=bool)
    if extra_cuts is not None:  # more bonds removed at t = 0, e.g. flawed grain-boundary facets
        cut |= extra_cuts
    primary = primary_offsets(st)
    classes = ClassTable()
    seen = np.empty(lattice.shape[0] * lattice.shape[1], dtype=np.int64)
    provisional = np.empty((len(primary),) + lattice.shape, dtype=np.uint16)
    for p, k in enumerate(primary):
        c, s0, kind = offset_bonds(lattice, law, k)
        if scale is not None:
            c = c * scale.bond_factor(k)
        if no_fail_nodes is not None:
            s0 = np.where(region_bond(lattice, no_fail_nodes, k), np.inf, s0)
        provisional[p] = classes.add(c, s0, kind, geometric[k] & ~cut[k], seen)
    del seen
    rank, c_table, s0_table, kind_table, dtype = classes.tables()
    code = np.zeros(shape, dtype=dtype)
    for p, k in enumerate(primary):
        np.take(rank, provisional[p], out=code[k])
        mirror_offset(st, code, k)
    del provisional
    return BondSet(
        code=code,
        initial_code=code.copy(),
        geometric=geometric,
        precrack_cut=cut,
        c_table=c_table,
        s0_table=s0_table,
        kind_table=kind_table,
    )


def damage(lattice: Lattice, bonds: BondSet, code: np.ndarray | None = None) -> np.ndarray:
    """(NY, NX) damage phi = 1 - (intact bond volume) / (geometric bond volume).

    Pre-crack bonds count as broken, so notches show as damaged from t = 0;
    so do crushed bonds.  Nodes without bonds get 0.
    """
    if code is None:
        code = np.where(bonds.crushed(), 0, bonds.code)
    w = lattice.stencil.weight
    total = np.zeros(lattice.shape)
    intact = np.zeros(lattice.shape)
    for k in range(lattice.stencil.size):  # offset by offset: no (K, NY, NX) float64 temporaries
        total += w[k] * bonds.geometric[k]
        intact += w[k] * (code[k] != 0)
    with np.errstate(invalid="ignore", divide="ignore"):
        phi = np.where(total > 0, 1.0 - intact / total, 0.0)
    return phi


def stable_time_step(lattice: Lattice, bonds: BondSet, density: float) -> float:
    """Silling-Askari bound ``dt < sqrt(2 rho / sum_j V_j c_ij / |xi_ij|)`` (s), worst node."""
    st = lattice.stencil
    factor = st.weight * lattice.volume / st.length
    stiffness = np.zeros(lattice.shape)
    for k in range(st.size):  # offset by offset: no (K, NY, NX) float64 temporaries
        stiffness += bonds.c_table[bonds.initial_code[k]] * factor[k]
    worst = float(stiffness.max())
    return math.sqrt(2.0 * density / worst) if worst > 0 else math.inf
