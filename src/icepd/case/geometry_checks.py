"""Points and regions of a case against the plate's nodes: no silent guess.

Called by :func:`icepd.case.case_from_dict` after the single keys are valid,
before any model is built.  The node positions follow from the case alone:
real nodes at ``((i + 1/2) dx, (j + 1/2) dx)``, less those strictly inside
a cut-out (the rule of :attr:`icepd.model.lattice.Lattice.real`), and
``grid.virtual_layers`` layers of virtual nodes outside every edge that a
fixed, velocity or displacement condition acts on (:func:`edge_layers`; not
for one with ``layers = false``, which acts on the edge's outermost real row).

Each real node owns its **cell**, the square of side dx centred on it; the
plate is the union of the real nodes' cells.  What is checked, and why:

- ``bc.I.at`` (pin): the point lies in the cell of a real node (within
  dx/2 of it along x and along y; a point on the plate's edge is in).  The
  pin holds the nearest real node (:func:`icepd.model.bc.condition_mask`).
- ``grains.seeds.I`` and the seeds of ``grains.file``: in the cell of a real
  node, as a pin.  (A Voronoi seed outside the plate is allowed by
  :mod:`icepd.model.grains`, but a seed given by hand outside the plate is
  almost always a slip of units.)
- ``precrack.I.start``, ``precrack.I.end``: within one horizon, or the depth
  of the virtual layers if larger, of the plate's cells.  An edge notch has
  one end on or just beyond the edge; farther out an end is a slip of units.
- ``bc.I.region`` and ``[[no_fail]]`` boxes: select at least one real node
  and **no virtual-layer node**.  Both act on the plate's own nodes; a box
  that reaches past an edge with virtual layers deeper than dx/2 (where the
  first layer's nodes lie) catches them by accident.  A region may touch an
  edge or cross one without layers freely.  To make a layer's bonds
  unbreakable, set ``no_fail = true`` on the edge's condition.
- ``[[indenter]]``: a body that starts overlapping the ice is refused when
  the model is built (:func:`icepd.model.contact.build_contact`, it needs the
  body's exact distance to the nodes); one that starts away from the ice is
  allowed (a floe drifting onto a pier), unless it cannot reach the ice in
  the run: the gap between its bounding box and the plate's (a lower bound
  of the true gap) exceeds what body and ice can close, the approach speed
  (:func:`approach_speed`) times steps x dt, plus the contact distance and
  one horizon.  Not checked when a traction or force condition drives the
  ice (its speed has no bound).  Positions must be finite (the schema).

The seeds of ``grains.file`` are checked when the model is built
(:func:`icepd.model.build.polycrystal_for`), as the file's other errors are.

Messages name the key, the value, the distance in m and in cells, and what is
allowed.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from icepd.case.schema import Case, CaseError
from icepd.core import geometry

#: condition types that act on an edge through its virtual layers
KINEMATIC = ("fixed", "velocity", "displacement")
EDGE_NAMES = ("left", "right", "bottom", "top")
#: the largest half-width (cells) of the window :meth:`PlateNodes.cell_gap` searches
_MAX_WINDOW = 1024


def on_layers(bc) -> bool:
    """True when the condition ``bc`` (a :class:`~icepd.case.schema.BCSpec`) acts on virtual layers:
    a fixed, velocity or displacement condition on an edge, unless it says ``layers = false`` (then
    it acts on the edge's outermost real row, a roller grip)."""
    return bc.type in KINEMATIC and bc.edge is not None and bc.layers is not False


def edge_layers(case: Case) -> dict:
    """Virtual layers per edge: ``grid.virtual_layers`` outside every edge with a
    fixed, velocity or displacement condition on layers (:func:`on_layers`), none elsewhere."""
    layers = dict.fromkeys(EDGE_NAMES, 0)
    for bc in case.bc:
        if on_layers(bc):
            layers[bc.edge] = case.grid.virtual_layers
    return layers


def approach_speed(case: Case) -> float:
    """v_a (m/s): largest indenter speed + the sheet's initial speed (a driven sheet's far-field
    speed) + the largest edge speed (an indenter's speed: its base's, plus a compliant structure's
    initial speed)."""
    v_ind = max(
        (float(np.hypot(*s.velocity)) + abs(s.structure_initial_velocity or 0.0) for s in case.indenter), default=0.0
    )
    iv = case.solver.initial_velocity if case.sheet is None else case.sheet.speed
    v_ice = float(np.hypot(*iv)) if iv is not None else 0.0
    v_edge = max((abs(bc.value) for bc in case.bc if bc.type == "velocity" and bc.value is not None), default=0.0)
    return v_ind + v_ice + v_edge


def ice_speed(case: Case) -> float:
    """v (m/s): the speed of the ice a structure stands in -- the driven sheet's far-field speed,
    else that of ``solver.initial_velocity``, or the largest edge speed if that is larger."""
    iv = case.solver.initial_velocity if case.sheet is None else case.sheet.speed
    v_ice = float(np.hypot(*iv)) if iv is not None else 0.0
    v_edge = max((abs(bc.value) for bc in case.bc if bc.type == "velocity" and bc.value is not None), default=0.0)
    return max(v_ice, v_edge)


def _fmt(point) -> str:
    return "[" + ", ".join(f"{float(a):.6g}" for a in point) + "]"


@dataclass(frozen=True)
class PlateNodes:
    """The real and virtual node positions of a case (m), before any model is built.

    Nothing here allocates the whole grid (the memory check comes later, when
    the model is built): node sets are taken in windows of the grid around the
    point or box in question.
    """

    case: Case

    @property
    def dx(self) -> float:
        return self.case.dx

    @property
    def tol(self) -> float:
        """Boundary tolerance (m), the lattice's (:data:`icepd.core.geometry.TOLERANCE` dx)."""
        return geometry.TOLERANCE * self.dx

    @cached_property
    def shapes(self) -> tuple:
        return geometry.cutout_shapes(self.case)

    def window(self, i0: int, i1: int, j0: int, j1: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """x, y (m) and the real mask of the real-grid nodes with column ``i0..i1`` and row
        ``j0..j1`` (clipped to the grid; each (rows, columns))."""
        g, dx = self.case.grid, self.dx
        i0, i1, j0, j1 = max(i0, 0), min(i1, g.nx - 1), max(j0, 0), min(j1, g.ny - 1)
        x, y = np.meshgrid((np.arange(i0, i1 + 1) + 0.5) * dx, (np.arange(j0, j1 + 1) + 0.5) * dx)
        return x, y, ~geometry.inside_any(self.shapes, x, y, self.tol)

    def box_holds_real(self, box) -> bool:
        """Does the closed box ``[xmin, xmax, ymin, ymax]`` (m) hold an existing real node?"""
        g, dx = self.case.grid, self.dx
        xs, ys = (np.arange(g.nx) + 0.5) * dx, (np.arange(g.ny) + 0.5) * dx  # the grid's columns and rows
        cols = np.nonzero((xs >= box[0]) & (xs <= box[1]))[0]
        rows = np.nonzero((ys >= box[2]) & (ys <= box[3]))[0]
        if len(cols) == 0 or len(rows) == 0:
            return False
        if not self.shapes:
            return True
        return bool(self.window(cols[0], cols[-1], rows[0], rows[-1])[2].any())

    @cached_property
    def virtual(self) -> dict:
        """edge -> ((M,) x, (M,) y) of its existing virtual-layer nodes (m); only edges with layers."""
        g, dx = self.case.grid, self.dx
        out = {}
        for edge, n in edge_layers(self.case).items():
            if n == 0:
                continue
            # the lattice's positions ((index + 1/2) dx, index counted from the first real node)
            below = (np.arange(n) - n + 0.5) * dx
            along = (np.arange(g.ny if edge in ("left", "right") else g.nx) + 0.5) * dx
            if edge == "left":
                x, y = np.meshgrid(below, along)
            elif edge == "right":
                x, y = np.meshgrid((g.nx + np.arange(n) + 0.5) * dx, along)
            elif edge == "bottom":
                x, y = np.meshgrid(along, below)
            else:
                x, y = np.meshgrid(along, (g.ny + np.arange(n) + 0.5) * dx)
            keep = ~geometry.inside_any(self.shapes, x, y, self.tol)
            out[edge] = (x[keep], y[keep])
        return out

    def cell_gap(self, point) -> tuple[float, tuple[float, float] | None]:
        """Distance (m) from ``point`` to the nearest real node's cell (0 inside the plate),
        and that node's position.

        Searched in windows of (2w + 1)^2 cells around the point's projection q
        on the plate's rectangle, w = 1, 4, 16, ...: a cell outside the window
        is at least sqrt(|p - q|^2 + (w dx)^2) away, so the search stops once the
        best gap is below that.  Past :data:`_MAX_WINDOW` cells (a point deep
        inside a large cut-out of a large grid) it returns that lower bound and
        no node.
        """
        g, p, dx = self.case.grid, self.case.plate, self.dx
        px, py = float(point[0]), float(point[1])
        qx, qy = min(max(px, 0.0), p.lx), min(max(py, 0.0), p.ly)
        iq, jq = min(int(qx / dx), g.nx - 1), min(int(qy / dx), g.ny - 1)
        outside2 = (px - qx) ** 2 + (py - qy) ** 2
        w = 1
        while True:
            x, y, real = self.window(iq - w, iq + w, jq - w, jq + w)
            whole = x.shape == (g.ny, g.nx)
            if real.any():
                xs, ys = x[real], y[real]
                gaps = np.hypot(
                    np.maximum(np.abs(px - xs) - 0.5 * dx, 0.0), np.maximum(np.abs(py - ys) - 0.5 * dx, 0.0)
                )
                j = int(np.argmin(gaps))
                if whole or gaps[j] ** 2 <= outside2 + (w * dx) ** 2:
                    gap = float(gaps[j])
                    return (0.0 if gap <= self.tol else gap), (float(xs[j]), float(ys[j]))
            if whole or w >= _MAX_WINDOW:
                return float(np.sqrt(outside2 + (w * dx) ** 2)), None
            w *= 4

    def require_in_plate(self, point, key: str, what: str, allowed: float = 0.0, rule: str = "") -> None:
        """:class:`CaseError` naming ``key`` when ``point`` lies farther than ``allowed`` (m) outside the plate."""
        gap, node = self.cell_gap(point)
        if gap > allowed + self.tol:
            nearest = f"the cell of its nearest real node at {_fmt(node)} m" if node else "every real node's cell"
            raise CaseError(
                f"{key}: {_fmt(point)} (m) lies {'' if node else 'at least '}{gap:.4g} m ({gap / self.dx:.4g} "
                f"cells of dx = {self.dx:.4g} m) outside the plate, from {nearest}; {what} "
                + (rule or "must lie in the cell of a real node (within dx/2 of it along x and y; the edge counts)")
            )

    def caught_virtual(self, mask_of, key: str, what: str, instead: str) -> None:
        """:class:`CaseError` naming ``key`` when ``mask_of(x, y)`` selects a virtual-layer node;
        ``instead`` (formatted with ``edge`` and ``bc``, the index of the edge's condition) says
        how to act on the layers deliberately."""
        for edge, (x, y) in self.virtual.items():
            caught = mask_of(x, y)
            if caught.any():
                p = self.case.plate
                beyond = {"left": -x, "right": x - p.lx, "bottom": -y, "top": y - p.ly}[edge][caught].max()
                raise CaseError(
                    f"{key}: catches {int(caught.sum())} virtual-layer nodes outside the {edge} edge, the "
                    f"deepest {beyond:.4g} m ({beyond / self.dx:.4g} cells) beyond it; {what} acts on the "
                    f"plate's real nodes: end it on the {edge} edge (or less than dx/2 = {0.5 * self.dx:.4g} m "
                    "beyond); " + instead.format(edge=edge, bc=self._layer_owner(edge))
                )

    def _layer_owner(self, edge: str) -> int:
        """Index of the first ``[[bc]]`` that gives ``edge`` its virtual layers."""
        return next(i for i, bc in enumerate(self.case.bc) if bc.edge == edge and on_layers(bc))


def check_geometry(case: Case) -> None:
    """Pins, regions, no-fail boxes, pre-crack ends and grain seeds against the plate (module docstring)."""
    _check_indenter_reach(case)
    if not (case.bc or case.no_fail or case.precrack or (case.grains is not None and case.grains.seeds)):
        return
    nodes = PlateNodes(case)
    for i, bc in enumerate(case.bc):
        if bc.type == "pin" and bc.at is not None:
            nodes.require_in_plate(bc.at, f"bc.{i}.at", "a pin")
        if bc.region is not None:
            nodes.caught_virtual(
                lambda x, y, r=bc.region: geometry.region_mask(r, x, y, nodes.tol),
                f"bc.{i}.region",
                "a region",
                "to act on the layers, give edge = '{edge}' instead of a region",
            )
    _check_no_fail(case, nodes)
    _check_precracks(case, nodes)
    if case.grains is not None and case.grains.seeds is not None:
        check_seeds(nodes, case.grains.seeds, lambda j: f"grains.seeds.{j}")


def _body_box(spec) -> tuple[float, float, float, float]:
    """(xmin, xmax, ymin, ymax) (m) holding an indenter at t = 0 (a flat one: its
    circumscribed circle, whatever its direction)."""
    if spec.shape == "polygon":
        v = np.asarray(spec.vertices, dtype=float)
        return float(v[:, 0].min()), float(v[:, 0].max()), float(v[:, 1].min()), float(v[:, 1].max())
    (cx, cy), r = spec.center, spec.radius
    if spec.shape == "flat":
        r = float(np.hypot(0.5 * spec.width, spec.depth or spec.width))
    return cx - r, cx + r, cy - r, cy + r


def _check_indenter_reach(case: Case) -> None:
    """An indenter that cannot reach the ice in the run (module docstring)."""
    if not case.indenter or any(bc.type in ("traction", "force") for bc in case.bc):
        return
    p, s, dx = case.plate, case.solver, case.dx
    duration = float(s.steps) * float(s.dt)
    closing = approach_speed(case) * duration
    contact = case.contact.distance if case.contact is not None and case.contact.distance is not None else 0.5 * dx
    reach = closing + contact + case.horizon
    for i, spec in enumerate(case.indenter):
        xmin, xmax, ymin, ymax = _body_box(spec)
        gap = float(np.hypot(max(xmin - p.lx, -xmax, 0.0), max(ymin - p.ly, -ymax, 0.0)))
        if gap > reach:
            raise CaseError(
                f"indenter.{i}: never reaches the ice: at t = 0 it is at least {gap:.4g} m ({gap / dx:.4g} cells) "
                f"from the plate [0, {p.lx:g}] x [0, {p.ly:g}] m, and body and ice close at most {closing:.3g} m "
                f"in the run (approach speed {approach_speed(case):.3g} m/s, the indenters', the sheet's and the "
                f"edges' speeds, for solver.steps x solver.dt = {duration:.3g} s); place it within {reach:.3g} m "
                "of the plate (that, plus the contact distance and one horizon)"
            )


def check_seeds(nodes: PlateNodes, seeds, key_of) -> None:
    """Each grain seed (m) in the cell of a real node; ``key_of(j)`` names seed ``j``."""
    for j, s in enumerate(seeds):
        nodes.require_in_plate(s, key_of(j), "a grain seed")


def _check_no_fail(case: Case, nodes: PlateNodes) -> None:
    for i, r in enumerate(case.no_fail):
        if not (r.xmin < r.xmax and r.ymin < r.ymax):
            raise CaseError(f"no_fail.{i}: need xmin < xmax and ymin < ymax")
        box = (r.xmin, r.xmax, r.ymin, r.ymax)
        if not nodes.box_holds_real(box):
            raise CaseError(
                f"no_fail.{i}: the box x in [{r.xmin:g}, {r.xmax:g}], y in [{r.ymin:g}, {r.ymax:g}] (m) "
                f"holds no real node (nodes at ((i + 1/2) dx, (j + 1/2) dx), dx = {nodes.dx:.6g} m)"
            )
        nodes.caught_virtual(
            lambda x, y, b=box: geometry.box_mask(x, y, b),
            f"no_fail.{i}",
            "a no-fail box",
            "to keep the layers' bonds, set bc.{bc}.no_fail = true (the condition on the {edge} edge)",
        )


def _check_precracks(case: Case, nodes: PlateNodes) -> None:
    p = case.plate
    reach = max(case.horizon, case.grid.virtual_layers * case.dx)
    for i, pc in enumerate(case.precrack):
        if pc.start == pc.end:
            raise CaseError(f"precrack.{i}.end: a pre-crack needs two distinct points")
        for end in ("start", "end"):
            nodes.require_in_plate(
                getattr(pc, end),
                f"precrack.{i}.{end}",
                "a pre-crack end",
                allowed=reach,
                rule=f"must lie in the plate or at most {reach:.4g} m (one horizon, or the virtual layers' "
                "depth) beyond its edge, as an edge notch does",
            )
        if not _segment_meets_box(pc.start, pc.end, p.lx, p.ly):
            raise CaseError(
                f"precrack.{i}: the segment {pc.start} -> {pc.end} (m) lies entirely outside the "
                f"plate [0, {p.lx:g}] x [0, {p.ly:g}] m; it would remove no bond"
            )


def _segment_meets_box(a, b, lx: float, ly: float) -> bool:
    """Does the segment a-b meet the closed rectangle [0, lx] x [0, ly]?  (Liang-Barsky clip.)"""
    t0, t1 = 0.0, 1.0
    dx, dy = b[0] - a[0], b[1] - a[1]
    for p, q in ((-dx, a[0]), (dx, lx - a[0]), (-dy, a[1]), (dy, ly - a[1])):
        if p == 0:
            if q < 0:
                return False
        elif p < 0:
            t0 = max(t0, q / p)
        else:
            t1 = min(t1, q / p)
    return t0 <= t1
