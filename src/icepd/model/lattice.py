"""The uniform cell-centred grid, its virtual boundary layers and the bond stencil.

The real plate ``[0, lx] x [0, ly]`` holds ``nx x ny`` nodes at
``((i + 1/2) dx, (j + 1/2) dx)``.  Virtual layers are extra rows/columns of
nodes outside the edges that a boundary condition acts on.  All nodes live in
one ``(NY, NX)`` array (row ``iy``, column ``ix``); where layers meet at a
corner the corner block does not exist (``exists`` is False there).

Because the grid is regular, a bond is a pair (node, stencil offset): the
``K`` offsets ``(di, dj)`` with ``0 < |(di, dj)| dx <= delta``.  Per-bond
arrays have shape ``(K, NY, NX)``; ``code[k, iy, ix]`` describes the bond from
node ``(iy, ix)`` to node ``(iy + dj, ix + di)``.  Every bond is stored twice,
once from each end, so each node gathers its own force without write
conflicts; :func:`Stencil.mirror` keeps the two copies identical.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from icepd.core import geometry

REGION_REAL = 0
REGION_VIRTUAL = {"left": 1, "right": 2, "bottom": 3, "top": 4}
REGION_NONE = -1


@dataclass(frozen=True)
class Stencil:
    """Bond offsets of one node: all lattice vectors within the horizon.

    Attributes (K = number of offsets, 28 for delta = 3.015 dx):
        di, dj: (K,) int64 offsets along x and y (grid units)
        length: (K,) float64 bond length |xi| (m)
        weight: (K,) float64 volume fraction of the neighbour cell inside the
            horizon (1, or (delta + dx/2 - |xi|)/dx near the rim when
            ``partial_volume``); multiplies the neighbour volume in all sums
        opposite: (K,) int64 index of the offset (-di, -dj)
    """

    dx: float
    horizon: float
    partial_volume: bool = True
    di: np.ndarray = field(init=False, repr=False)
    dj: np.ndarray = field(init=False, repr=False)
    length: np.ndarray = field(init=False, repr=False)
    weight: np.ndarray = field(init=False, repr=False)
    opposite: np.ndarray = field(init=False, repr=False)

    def __post_init__(self):
        m = self.horizon / self.dx
        r = int(np.floor(m + 1e-9))
        pairs = [(i, j) for j in range(-r, r + 1) for i in range(-r, r + 1) if 0 < i * i + j * j <= m * m * (1 + 1e-12)]
        # Sort by angle then length so that offsets along one direction are adjacent.
        pairs.sort(key=lambda p: (np.arctan2(p[1], p[0]), p[0] ** 2 + p[1] ** 2))
        di = np.array([p[0] for p in pairs], dtype=np.int64)
        dj = np.array([p[1] for p in pairs], dtype=np.int64)
        length = np.hypot(di, dj) * self.dx
        weight = np.ones(len(pairs))
        if self.partial_volume:
            rim = length > self.horizon - 0.5 * self.dx
            weight[rim] = (self.horizon + 0.5 * self.dx - length[rim]) / self.dx
        index = {p: k for k, p in enumerate(pairs)}
        opposite = np.array([index[(-i, -j)] for i, j in pairs], dtype=np.int64)
        for name, value in dict(di=di, dj=dj, length=length, weight=weight, opposite=opposite).items():
            value.setflags(write=False)
            object.__setattr__(self, name, value)

    @property
    def size(self) -> int:
        """K, the number of offsets (bonds of an interior node)."""
        return len(self.di)

    @property
    def angle(self) -> np.ndarray:
        """(K,) direction of each offset modulo pi (rad, in [0, pi))."""
        return np.mod(np.arctan2(self.dj, self.di), np.pi)

    def mirror(self, per_bond: np.ndarray) -> np.ndarray:
        """Make a (K, NY, NX) array symmetric: the copy of each bond seen from
        its other end takes the value of the copy with the lower offset index.

        Bonds leaving the grid are left as they are.
        """
        out = per_bond.copy()
        for k in range(self.size):
            kk = self.opposite[k]
            if kk <= k:
                continue
            src, twin = neighbour_view(out[kk], int(self.di[k]), int(self.dj[k]))
            twin[...] = out[k][src]
        return out


def neighbour_view(node_array: np.ndarray, di: int, dj: int) -> tuple[tuple[slice, slice], np.ndarray]:
    """For offset (di, dj): the (rows, cols) slices of source nodes whose
    neighbour lies inside the grid, and the matching view of the neighbours."""
    ny, nx = node_array.shape[-2:]
    ys, yd = slice(max(0, -dj), min(ny, ny - dj)), slice(max(0, dj), min(ny, ny + dj))
    xs, xd = slice(max(0, -di), min(nx, nx - di)), slice(max(0, di), min(nx, nx + di))
    return (ys, xs), node_array[..., yd, xd]


@dataclass(frozen=True)
class Lattice:
    """Grid geometry: real nodes, virtual layers, node positions and regions.

    ``layers`` maps each edge name to its number of virtual layers (0 = none).
    ``cutouts`` are shapes (:mod:`icepd.core.geometry`) removed from the plate:
    a node (real or virtual) strictly inside one does not exist (its region
    is :data:`REGION_NONE`), and a bond whose segment meets a cut-out's
    interior is not a bond (:attr:`bond_exists`), so it is never counted as
    damage.  The grid itself stays the full rectangle; a shaped plate
    (``[plate] shape``) comes as one more cut-out, its outline's
    :class:`~icepd.core.geometry.Exterior`.
    """

    nx: int
    ny: int
    dx: float
    thickness: float
    stencil: Stencil
    layers: dict
    cutouts: tuple = ()

    @property
    def offset_x(self) -> int:
        """Column index of the first real node."""
        return self.layers["left"]

    @property
    def offset_y(self) -> int:
        return self.layers["bottom"]

    @property
    def shape(self) -> tuple[int, int]:
        """(NY, NX): the full grid including virtual layers."""
        return (
            self.ny + self.layers["bottom"] + self.layers["top"],
            self.nx + self.layers["left"] + self.layers["right"],
        )

    @property
    def volume(self) -> float:
        """Node volume dx^2 b (m^3)."""
        return self.dx * self.dx * self.thickness

    @cached_property
    def coordinates(self) -> tuple[np.ndarray, np.ndarray]:
        """Reference positions x, y, each (NY, NX) (m); the plate spans [0, lx] x [0, ly]."""
        ny, nx = self.shape
        xs = (np.arange(nx) - self.offset_x + 0.5) * self.dx
        ys = (np.arange(ny) - self.offset_y + 0.5) * self.dx
        return np.meshgrid(xs, ys)

    @cached_property
    def region(self) -> np.ndarray:
        """(NY, NX) int8: 0 real, 1-4 virtual layer of left/right/bottom/top, -1 no node."""
        ny, nx = self.shape
        reg = np.full((ny, nx), REGION_NONE, dtype=np.int8)
        x0, y0 = self.offset_x, self.offset_y
        reg[y0 : y0 + self.ny, x0 : x0 + self.nx] = REGION_REAL
        reg[y0 : y0 + self.ny, :x0] = REGION_VIRTUAL["left"]
        reg[y0 : y0 + self.ny, x0 + self.nx :] = REGION_VIRTUAL["right"]
        reg[:y0, x0 : x0 + self.nx] = REGION_VIRTUAL["bottom"]
        reg[y0 + self.ny :, x0 : x0 + self.nx] = REGION_VIRTUAL["top"]
        if self.cutouts:
            x, y = self.coordinates
            reg[geometry.inside_any(self.cutouts, x, y, self.tolerance)] = REGION_NONE
        return reg

    @property
    def tolerance(self) -> float:
        """Length (m) within which a point counts as on a shape's boundary (:mod:`icepd.core.geometry`)."""
        return geometry.TOLERANCE * self.dx

    @cached_property
    def exists(self) -> np.ndarray:
        """(NY, NX) bool: a node is there (not in an empty corner block between layers,
        not inside a cut-out)."""
        return self.region != REGION_NONE

    @property
    def real(self) -> np.ndarray:
        """(NY, NX) bool: node belongs to the real plate."""
        return self.region == REGION_REAL

    def edge_row(self, edge: str) -> np.ndarray:
        """(NY, NX) bool: the existing nodes of the outermost row/column of real
        nodes at ``edge`` (a cut-out through that row leaves a gap in it)."""
        mask = np.zeros(self.shape, dtype=bool)
        x0, y0 = self.offset_x, self.offset_y
        xs, ys = slice(x0, x0 + self.nx), slice(y0, y0 + self.ny)
        if edge == "left":
            mask[ys, x0] = True
        elif edge == "right":
            mask[ys, x0 + self.nx - 1] = True
        elif edge == "bottom":
            mask[y0, xs] = True
        elif edge == "top":
            mask[y0 + self.ny - 1, xs] = True
        else:
            raise ValueError(f"unknown edge {edge!r}")
        return mask & self.exists

    def layer_mask(self, edge: str) -> np.ndarray:
        """(NY, NX) bool: the virtual layers outside ``edge``."""
        return self.region == REGION_VIRTUAL[edge]

    def nearest_node(self, point, among: np.ndarray | None = None) -> tuple[int, int]:
        """(iy, ix) of the node nearest to ``point`` (m) among the nodes ``among``
        ((NY, NX) bool, default the existing ones); of nodes equally near, the
        first in row-major order (the smallest y, then the smallest x)."""
        x, y = self.coordinates
        d = np.where(self.exists if among is None else among, (x - point[0]) ** 2 + (y - point[1]) ** 2, np.inf)
        iy, ix = np.unravel_index(np.argmin(d), d.shape)
        return int(iy), int(ix)

    @cached_property
    def bond_exists(self) -> np.ndarray:
        """(K, NY, NX) bool: both ends of the bond exist and its segment meets no cut-out."""
        out = np.zeros((self.stencil.size,) + self.shape, dtype=bool)
        for k in range(self.stencil.size):
            src, nb = neighbour_view(self.exists, int(self.stencil.di[k]), int(self.stencil.dj[k]))
            out[k][src] = self.exists[src] & nb
        if self.cutouts:
            out &= ~self.cutout_bonds(out)
        return out

    def cutout_bonds(self, candidates: np.ndarray) -> np.ndarray:
        """(K, NY, NX) bool: bonds among ``candidates`` whose segment meets a cut-out's interior.

        Both ends of such a bond lie outside the cut-out, so both lie within
        one bond length (<= delta) of its boundary: only those nodes are tested.
        Each bond is decided once and mirrored, so both copies agree.
        """
        st, tol = self.stencil, self.tolerance
        x, y = self.coordinates
        cut = np.zeros_like(candidates)
        for shape in self.cutouts:
            near = self.exists & (shape.distance_to_boundary(x, y) <= st.horizon + tol)
            near_far = [neighbour_view(near, int(st.di[k]), int(st.dj[k])) for k in range(st.size)]
            for k in range(st.size):
                if st.opposite[k] < k:
                    continue  # decided from the other end, then mirrored
                src, nb = near_far[k]
                test = np.zeros(self.shape, dtype=bool)
                test[src] = near[src] & nb
                test &= candidates[k]
                iy, ix = np.nonzero(test)
                if len(iy) == 0:
                    continue
                ax, ay = x[iy, ix], y[iy, ix]
                bx, by = ax + st.di[k] * self.dx, ay + st.dj[k] * self.dx
                cut[k, iy, ix] |= shape.crosses(ax, ay, bx, by, tol)
        return st.mirror(cut)

    def cell_mesh(self, real_only: bool = True) -> tuple[np.ndarray, np.ndarray]:
        """The cells of the existing nodes as a quadrilateral mesh.

        Each node owns the square cell of side dx centred on it (its volume
        dx^2 b), so this mesh has exactly the PD plate's shape, cut-outs
        included (a curved hole as the staircase of the cells the PD nodes
        fill).  ``real_only``: the real plate's cells, without virtual layers.

        Returns ``points`` (2, P) (m) and ``cells`` (4, Q) int64 corner
        indices, counter-clockwise from the lower left: the ``p`` and ``t``
        of ``skfem.MeshQuad(points, cells)``.  Cell ``q`` belongs to the
        ``q``-th selected node in row-major grid order, so an element
        centroid is a PD node.
        """
        nodes = self.real if real_only else self.exists
        ny, nx = self.shape
        iy, ix = np.nonzero(nodes)
        corner = np.zeros((ny + 1, nx + 1), dtype=bool)  # corner (j, i) at the lower left of node (j, i)
        for oy in (0, 1):
            for ox in (0, 1):
                corner[iy + oy, ix + ox] = True
        index = np.full(corner.shape, -1, dtype=np.int64)
        index[corner] = np.arange(np.count_nonzero(corner))
        cy, cx = np.nonzero(corner)
        points = np.vstack([(cx - self.offset_x) * self.dx, (cy - self.offset_y) * self.dx]).astype(float)
        cells = np.vstack([index[iy, ix], index[iy, ix + 1], index[iy + 1, ix + 1], index[iy + 1, ix]])
        return points, cells


def make_lattice(
    lx: float,
    ly: float,
    nx: int,
    ny: int,
    horizon: float,
    thickness: float,
    layers: dict,
    partial_volume: bool = True,
    cutouts=(),
) -> Lattice:
    """Build the grid of a ``lx x ly`` plate (m) with ``nx x ny`` real nodes,
    less the ``cutouts`` (shapes of :mod:`icepd.core.geometry`)."""
    dx = lx / nx
    full = {e: int(layers.get(e, 0)) for e in ("left", "right", "bottom", "top")}
    return Lattice(
        nx=nx,
        ny=ny,
        dx=dx,
        thickness=thickness,
        stencil=Stencil(dx, horizon, partial_volume),
        layers=full,
        cutouts=tuple(cutouts),
    )
