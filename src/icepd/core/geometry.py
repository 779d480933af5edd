"""Plane geometry on node arrays: cut-out shapes and the regions of conditions.

Pure NumPy, vectorised over points and segments; no other icepd module is
imported here (the case, the lattice and the boundary conditions use it).
Lengths are in m.

Two kinds of sets, on purpose:

- **Cut-outs** (:class:`Circle`, :class:`Polygon`; a rectangle is a polygon)
  are *open* sets.  A node strictly inside a cut-out does not exist; a node on
  its boundary does.  A bond is cut when its segment meets the open interior,
  so two nodes on a straight boundary stay bonded along it, and a bond that
  only touches the boundary (a vertex, a tangent point) is kept.
- **Regions** of conditions (:func:`box_mask`, :func:`disc_mask`,
  :func:`arc_mask`) are *closed* sets: a node on the box edge or the circle is
  selected.
- A shaped plate's **outline** removes its :class:`Exterior` (the points
  outside it) as one more cut-out (:func:`plate_shapes`).

"On the boundary" means within ``tol`` (m) of it; callers pass
``tol = TOLERANCE * dx`` so that boundaries placed exactly on node rows or
cell faces are decided the same way whatever the round-off.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

#: boundary tolerance in units of the grid spacing (see module docstring)
TOLERANCE = 1e-9
#: segments per chunk in :meth:`Polygon.crosses` (bounds the (M, E, E) work arrays)
_CHUNK = 8192


def _cross(ax, ay, bx, by):
    return ax * by - ay * bx


def point_segment_distance(x, y, a, b) -> np.ndarray:
    """Distance (m) of points ``(x, y)`` (any shape) to the segment ``a``-``b``."""
    ax, ay = a
    vx, vy = b[0] - ax, b[1] - ay
    ll = vx * vx + vy * vy
    t = np.clip(((x - ax) * vx + (y - ay) * vy) / ll, 0.0, 1.0) if ll > 0 else 0.0
    return np.hypot(x - (ax + t * vx), y - (ay + t * vy))


def _segments_to_point(ax, ay, bx, by, px, py) -> np.ndarray:
    """Distance (m) of the point ``(px, py)`` to each segment ``a``-``b`` (arrays (M,))."""
    vx, vy = bx - ax, by - ay
    ll = vx * vx + vy * vy
    with np.errstate(invalid="ignore", divide="ignore"):
        t = np.where(ll > 0, ((px - ax) * vx + (py - ay) * vy) / ll, 0.0)
    t = np.clip(t, 0.0, 1.0)
    return np.hypot(px - (ax + t * vx), py - (ay + t * vy))


@dataclass(frozen=True)
class Circle:
    """Open disc of ``radius`` (m) around ``center`` (x, y) (m)."""

    center: tuple[float, float]
    radius: float

    @property
    def bounds(self) -> tuple[float, float, float, float]:
        """(xmin, xmax, ymin, ymax) (m)."""
        (cx, cy), r = self.center, self.radius
        return (cx - r, cx + r, cy - r, cy + r)

    def contains(self, x, y, tol: float = 0.0) -> np.ndarray:
        """Points strictly inside (farther than ``tol`` inside the circle); same shape as ``x``."""
        r = self.radius - tol
        if r <= 0:
            return np.zeros(np.shape(x), dtype=bool)
        return (np.asarray(x) - self.center[0]) ** 2 + (np.asarray(y) - self.center[1]) ** 2 < r * r

    def distance_to_boundary(self, x, y) -> np.ndarray:
        """Distance (m) of points to the circle."""
        return np.abs(np.hypot(np.asarray(x) - self.center[0], np.asarray(y) - self.center[1]) - self.radius)

    def crosses(self, ax, ay, bx, by, tol: float = 0.0) -> np.ndarray:
        """(M,) bool: segment a-b (arrays (M,)) meets the open disc (deeper than ``tol``)."""
        return _segments_to_point(ax, ay, bx, by, *self.center) < self.radius - tol

    def hits(self, ax, ay, bx, by) -> np.ndarray:
        """(M, 2) parameters t in (0, 1) where segment a-b meets the circle (NaN: it does not)."""
        dx, dy = bx - ax, by - ay
        fx, fy = ax - self.center[0], ay - self.center[1]
        a = dx * dx + dy * dy
        b = 2.0 * (fx * dx + fy * dy)
        c = fx * fx + fy * fy - self.radius**2
        with np.errstate(invalid="ignore", divide="ignore"):
            root = np.sqrt(b * b - 4.0 * a * c)  # NaN: the line misses the circle
            t = np.stack([(-b - root) / (2.0 * a), (-b + root) / (2.0 * a)], axis=1)
        return np.where((t > 0) & (t < 1), t, np.nan)

    def outline(self, n: int = 181) -> np.ndarray:
        """(n, 2) closed polyline of the boundary (m), for plots."""
        t = np.linspace(0.0, 2.0 * math.pi, n)
        return np.column_stack([self.center[0] + self.radius * np.cos(t), self.center[1] + self.radius * np.sin(t)])


@dataclass(frozen=True)
class Polygon:
    """Open interior of a simple polygon; ``vertices`` ((x, y), ...) (m), either orientation."""

    vertices: tuple[tuple[float, float], ...]

    @property
    def _v(self) -> np.ndarray:
        return np.asarray(self.vertices, dtype=float)

    @property
    def bounds(self) -> tuple[float, float, float, float]:
        v = self._v
        return (float(v[:, 0].min()), float(v[:, 0].max()), float(v[:, 1].min()), float(v[:, 1].max()))

    def _edges(self):
        v = self._v
        w = np.roll(v, -1, axis=0)
        return v[:, 0], v[:, 1], w[:, 0], w[:, 1]

    def distance_to_boundary(self, x, y) -> np.ndarray:
        """Distance (m) of points to the polygon's edges."""
        x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
        out = np.full(x.shape, np.inf)
        for px, py, qx, qy in zip(*self._edges()):
            out = np.minimum(out, point_segment_distance(x, y, (px, py), (qx, qy)))
        return out

    def contains(self, x, y, tol: float = 0.0) -> np.ndarray:
        """Points strictly inside (crossing number, and farther than ``tol`` from every edge)."""
        x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
        out = np.zeros(x.shape, dtype=bool)
        xmin, xmax, ymin, ymax = self.bounds
        cand = (x > xmin) & (x < xmax) & (y > ymin) & (y < ymax)
        if not cand.any():
            return out
        px, py = x[cand], y[cand]
        inside = np.zeros(px.shape, dtype=bool)
        for x0, y0, x1, y1 in zip(*self._edges()):
            if y0 == y1:
                continue  # horizontal edges never change the crossing number
            straddle = (py > y0) != (py > y1)
            xint = x0 + (py - y0) * (x1 - x0) / (y1 - y0)
            inside ^= straddle & (px < xint)
        if tol > 0:
            inside &= self.distance_to_boundary(px, py) > tol
        out[cand] = inside
        return out

    def crosses(self, ax, ay, bx, by, tol: float = 0.0) -> np.ndarray:
        """(M,) bool: segment a-b (arrays (M,)) meets the open interior (deeper than ``tol``).

        The segment is split where it meets the polygon's edges; it meets the
        interior exactly when the midpoint of one of the pieces is inside
        (between two meeting points a piece is wholly inside, outside, or on an
        edge).  Exact for simple polygons, convex or not.  Cost: about
        M E (h + 2) operations for M segments, E edges and h the most edges
        one segment meets (a few).
        """
        ax, ay, bx, by = (np.asarray(a, dtype=float).ravel() for a in (ax, ay, bx, by))
        out = np.zeros(ax.shape, dtype=bool)
        for s in range(0, len(ax), _CHUNK):
            sl = slice(s, s + _CHUNK)
            out[sl] = self._crosses_chunk(ax[sl], ay[sl], bx[sl], by[sl], tol)
        return out

    def _crosses_chunk(self, ax, ay, bx, by, tol):
        lo, hi, piece = _pieces(self, ax, ay, bx, by, tol)
        tm = np.where(piece, 0.5 * (lo + hi), 0.0)
        mx, my = ax[:, None] + tm * (bx - ax)[:, None], ay[:, None] + tm * (by - ay)[:, None]
        return np.any(piece & self.contains(mx, my, tol), axis=1)

    def hits(self, ax, ay, bx, by) -> np.ndarray:
        """(M, E) parameters t in (0, 1) where segment a-b meets each edge (NaN: it does not)."""
        x0, y0, x1, y1 = self._edges()
        dx, dy = (bx - ax)[:, None], (by - ay)[:, None]
        ex, ey = (x1 - x0)[None, :], (y1 - y0)[None, :]
        wx, wy = x0[None, :] - ax[:, None], y0[None, :] - ay[:, None]
        denom = _cross(dx, dy, ex, ey)
        with np.errstate(invalid="ignore", divide="ignore"):
            t = _cross(wx, wy, ex, ey) / denom  # along the segment
            u = _cross(wx, wy, dx, dy) / denom  # along the edge
        eps = 1e-12
        hit = (denom != 0) & (u >= -eps) & (u <= 1 + eps) & (t > 0) & (t < 1)
        return np.where(hit, t, np.nan)

    def outline(self) -> np.ndarray:
        """(V + 1, 2) closed polyline of the boundary (m), for plots."""
        v = self._v
        return np.vstack([v, v[:1]])


def _pieces(shape, ax, ay, bx, by, tol):
    """Split segments a-b (arrays (M,)) where they meet ``shape``'s boundary.

    Returns ``lo, hi`` (M, P) parameters of the pieces and ``piece`` (M, P),
    True for the real pieces (longer than ``tol``); each piece lies wholly
    inside, wholly outside or on the boundary of the shape.
    """
    ax, ay, bx, by = (np.asarray(v, dtype=float) for v in (ax, ay, bx, by))
    n = len(ax)
    breaks = np.concatenate([np.zeros((n, 1)), shape.hits(ax, ay, bx, by), np.ones((n, 1))], axis=1)
    breaks.sort(axis=1)  # NaN last
    breaks = breaks[:, : int(np.isfinite(breaks).sum(axis=1).max(initial=2))]  # a segment meets few edges
    lo, hi = breaks[:, :-1], breaks[:, 1:]
    length = np.hypot(bx - ax, by - ay)[:, None]
    return lo, hi, np.isfinite(hi) & ((hi - lo) * length > tol)


def clip_outside(segments, shapes, tol: float = 0.0) -> np.ndarray:
    """The parts of line segments (S, 2, 2) (m) outside every shape, as (S', 2, 2).

    For drawing, e.g. grain boundaries on a plate with holes.
    """
    seg = np.asarray(segments, dtype=float).reshape(-1, 2, 2)
    for shape in shapes:
        if not len(seg):
            break
        ax, ay, bx, by = seg[:, 0, 0], seg[:, 0, 1], seg[:, 1, 0], seg[:, 1, 1]
        lo, hi, piece = _pieces(shape, ax, ay, bx, by, tol)
        tm = 0.5 * (lo + hi)
        dx, dy = (bx - ax)[:, None], (by - ay)[:, None]
        keep = piece & ~shape.contains(ax[:, None] + tm * dx, ay[:, None] + tm * dy, tol)
        row, col = np.nonzero(keep)
        t0, t1 = lo[row, col], hi[row, col]
        start = np.stack([ax[row] + t0 * dx[row, 0], ay[row] + t0 * dy[row, 0]], axis=1)
        end = np.stack([ax[row] + t1 * dx[row, 0], ay[row] + t1 * dy[row, 0]], axis=1)
        seg = np.stack([start, end], axis=1)
    return seg


def rectangle(xmin: float, xmax: float, ymin: float, ymax: float) -> Polygon:
    """The open axis-aligned rectangle as a polygon (m)."""
    return Polygon(((xmin, ymin), (xmax, ymin), (xmax, ymax), (xmin, ymax)))


@dataclass(frozen=True)
class Exterior:
    """What a plate ``outline`` leaves out of the grid: the points outside its closed interior.

    The set removed from a shaped plate (``[plate] shape``), used by the lattice
    exactly as a cut-out is: a node in it does not exist, a bond whose segment
    meets it is cut.  A point is in it when its *clamp* into the grid's
    rectangle ``[0, lx] x [0, ly]`` (m) lies farther than ``tol`` outside
    ``inner`` (a :class:`Circle` or :class:`Polygon`); so the virtual layers
    outside an edge continue the plate's outline straight out (a dog-bone
    whose grip ends lie on the edges keeps its layers there; a disc has none).
    The part of a bond outside the rectangle is not tested.
    """

    inner: Circle | Polygon
    lx: float
    ly: float

    @property
    def bounds(self) -> tuple[float, float, float, float]:
        """The grid's rectangle (xmin, xmax, ymin, ymax) (m)."""
        return (0.0, self.lx, 0.0, self.ly)

    def _clamp(self, x, y):
        return np.clip(np.asarray(x, dtype=float), 0.0, self.lx), np.clip(np.asarray(y, dtype=float), 0.0, self.ly)

    def _closed_inner(self, x, y, tol: float) -> np.ndarray:
        return self.inner.contains(x, y) | (self.inner.distance_to_boundary(x, y) <= tol)

    def contains(self, x, y, tol: float = 0.0) -> np.ndarray:
        """Points whose clamp into the rectangle lies farther than ``tol`` outside ``inner``."""
        return ~self._closed_inner(*self._clamp(x, y), tol)

    def distance_to_boundary(self, x, y) -> np.ndarray:
        """Distance (m) of the clamped points to ``inner``'s boundary.

        A bound the lattice relies on: a bond from an existing node to a
        removed point of the rectangle is at least this long (clamping onto a
        convex set shortens distances).
        """
        return self.inner.distance_to_boundary(*self._clamp(x, y))

    def crosses(self, ax, ay, bx, by, tol: float = 0.0) -> np.ndarray:
        """(M,) bool: the part of segment a-b inside the rectangle meets the removed set
        (deeper than ``tol``): it is split where it meets ``inner``'s boundary and a
        piece whose midpoint lies outside is cut."""
        ax, ay, bx, by = (np.asarray(a, dtype=float).ravel() for a in (ax, ay, bx, by))
        t0, t1 = _clip_to_box(ax, ay, bx, by, (0.0, self.lx, 0.0, self.ly))
        keep = t0 < t1
        out = np.zeros(ax.shape, dtype=bool)
        if not keep.any():
            return out
        dx, dy = bx - ax, by - ay
        cx, cy = ax + t0 * dx, ay + t0 * dy
        ex, ey = ax + t1 * dx, ay + t1 * dy
        cx, cy, ex, ey = cx[keep], cy[keep], ex[keep], ey[keep]
        lo, hi, piece = _pieces(self.inner, cx, cy, ex, ey, tol)
        tm = np.where(piece, 0.5 * (lo + hi), 0.0)
        mx, my = cx[:, None] + tm * (ex - cx)[:, None], cy[:, None] + tm * (ey - cy)[:, None]
        out[keep] = np.any(piece & ~self._closed_inner(mx, my, tol), axis=1)
        return out

    def hits(self, ax, ay, bx, by) -> np.ndarray:
        """Parameters where segments meet ``inner``'s boundary (as :meth:`Polygon.hits`)."""
        return self.inner.hits(ax, ay, bx, by)

    def outline(self) -> np.ndarray:
        """The plate's outline (``inner``'s boundary) as a closed polyline (m), for plots."""
        return self.inner.outline()


def _clip_to_box(ax, ay, bx, by, box) -> tuple[np.ndarray, np.ndarray]:
    """Liang-Barsky: parameters (t0, t1) of the part of segments a-b (arrays (M,)) in the closed
    ``box`` (xmin, xmax, ymin, ymax); t0 > t1 where a segment misses it."""
    xmin, xmax, ymin, ymax = box
    t0, t1 = np.zeros(ax.shape), np.ones(ax.shape)
    dx, dy = bx - ax, by - ay
    for p, q in ((-dx, ax - xmin), (dx, xmax - ax), (-dy, ay - ymin), (dy, ymax - ay)):
        with np.errstate(divide="ignore", invalid="ignore"):
            r = q / p
        parallel = p == 0
        t1 = np.where(parallel & (q < 0), -1.0, t1)  # parallel and outside
        t0 = np.where(~parallel & (p < 0), np.maximum(t0, r), t0)
        t1 = np.where(~parallel & (p > 0), np.minimum(t1, r), t1)
    return t0, t1


Shape = Circle | Polygon | Exterior


def plate_shapes(plate) -> tuple[Shape, ...]:
    """What a ``[plate]`` table's ``shape`` removes from its grid rectangle (m), as cut-out shapes.

    ``rectangle``: nothing; ``disc``: the :class:`Exterior` of the circle of
    ``diameter`` around ``center``; ``ring``: that and the open inner disc of
    ``inner_diameter``; ``polygon``: the exterior of the ``outline``.  ``plate``
    is a resolved :class:`icepd.case.schema.PlateSpec` (or a table with its keys).
    """
    get = plate.get if isinstance(plate, dict) else lambda k, d=None: getattr(plate, k, d)
    kind = get("shape", "rectangle") or "rectangle"
    lx, ly = float(get("lx")), float(get("ly"))
    if kind == "rectangle":
        return ()
    if kind == "polygon":
        return (Exterior(Polygon(tuple((float(p[0]), float(p[1])) for p in get("outline"))), lx, ly),)
    centre = tuple(float(c) for c in (get("center") or (0.5 * lx, 0.5 * ly)))
    shapes: tuple[Shape, ...] = (Exterior(Circle(centre, 0.5 * float(get("diameter"))), lx, ly),)
    if kind == "ring":
        shapes += (Circle(centre, 0.5 * float(get("inner_diameter"))),)
    return shapes


def shape_of(spec) -> Shape:
    """The shape of a ``[[cutout]]`` entry (:class:`icepd.case.schema.CutoutSpec`)."""
    if spec.shape == "circle":
        return Circle(center=(float(spec.center[0]), float(spec.center[1])), radius=float(spec.radius))
    if spec.shape == "polygon":
        return Polygon(tuple((float(p[0]), float(p[1])) for p in spec.vertices))
    if spec.shape == "rectangle":
        return rectangle(spec.xmin, spec.xmax, spec.ymin, spec.ymax)
    raise ValueError(f"unknown cut-out shape {spec.shape!r}")


def cutout_shapes(case) -> tuple[Shape, ...]:
    """What is removed from a case's grid rectangle: the plate's shape (:func:`plate_shapes`),
    then the ``[[cutout]]`` entries, in order."""
    return plate_shapes(case.plate) + tuple(shape_of(c) for c in case.cutout)


def cutout_shapes_from_tables(tables, plate: dict | None = None) -> tuple[Shape, ...]:
    """The shapes of ``[[cutout]]`` tables as read from TOML (e.g. a run's resolved case),
    after those of its ``[plate]`` table when given."""
    from types import SimpleNamespace

    keys = ("center", "radius", "vertices", "xmin", "xmax", "ymin", "ymax")
    removed = plate_shapes(plate) if plate is not None else ()
    return removed + tuple(shape_of(SimpleNamespace(**{**dict.fromkeys(keys), **t})) for t in tables)


def inside_any(shapes, x, y, tol: float = 0.0) -> np.ndarray:
    """Points strictly inside at least one of ``shapes``; same shape as ``x``."""
    out = np.zeros(np.shape(x), dtype=bool)
    for shape in shapes:
        out |= shape.contains(x, y, tol)
    return out


# --------------------------------------------------------------------------- polygons as input


def polygon_area(vertices) -> float:
    """Signed area (m^2) by the shoelace formula (> 0 counter-clockwise)."""
    v = np.asarray(vertices, dtype=float)
    w = np.roll(v, -1, axis=0)
    return 0.5 * float(np.sum(v[:, 0] * w[:, 1] - w[:, 0] * v[:, 1]))


def polygon_self_intersection(vertices) -> tuple[int, int] | None:
    """Indices (i, j) of two non-adjacent edges that touch or cross, or None for a simple polygon.

    Edge ``i`` runs from vertex ``i`` to vertex ``i + 1`` (cyclically).
    """
    v = np.asarray(vertices, dtype=float)
    n = len(v)

    def orient(p, q, r):
        return np.sign(_cross(q[0] - p[0], q[1] - p[1], r[0] - p[0], r[1] - p[1]))

    def on_segment(p, q, r):  # r collinear with p-q: within its box
        return min(p[0], q[0]) <= r[0] <= max(p[0], q[0]) and min(p[1], q[1]) <= r[1] <= max(p[1], q[1])

    for i in range(n):
        p1, p2 = v[i], v[(i + 1) % n]
        for j in range(i + 1, n):
            if j == i or (j + 1) % n == i or (i + 1) % n == j:
                continue  # adjacent edges share a vertex
            q1, q2 = v[j], v[(j + 1) % n]
            o1, o2, o3, o4 = orient(p1, p2, q1), orient(p1, p2, q2), orient(q1, q2, p1), orient(q1, q2, p2)
            if o1 != o2 and o3 != o4:
                return i, j
            if (
                (o1 == 0 and on_segment(p1, p2, q1))
                or (o2 == 0 and on_segment(p1, p2, q2))
                or (o3 == 0 and on_segment(q1, q2, p1))
                or (o4 == 0 and on_segment(q1, q2, p2))
            ):
                return i, j
    return None


# --------------------------------------------------------------------------- regions of conditions (closed sets)


def box_mask(x, y, box, tol: float = 0.0) -> np.ndarray:
    """Points in the closed box ``[xmin, xmax, ymin, ymax]`` (m), widened by ``tol``."""
    xmin, xmax, ymin, ymax = box
    return (x >= xmin - tol) & (x <= xmax + tol) & (y >= ymin - tol) & (y <= ymax + tol)


def disc_mask(x, y, disc, tol: float = 0.0) -> np.ndarray:
    """Points in the closed disc ``[x, y, r]`` (m), widened by ``tol``."""
    cx, cy, r = disc
    return (x - cx) ** 2 + (y - cy) ** 2 <= (r + tol) ** 2


def _arc_values(arc: dict) -> tuple[float, float, float, float, float, float]:
    (cx, cy), r, depth = arc["center"], arc["radius"], arc["depth"]
    return float(cx), float(cy), float(r), float(depth), math.radians(arc["angle"]), math.radians(arc["half_angle"])


def arc_mask(x, y, arc: dict, tol: float = 0.0) -> np.ndarray:
    """Points of the closed annular sector ``arc``: within ``depth`` (m) inside the circle of
    ``radius`` (m) around ``center`` [x, y] (m), ``radius - depth <= r <= radius``, and within
    ``half_angle`` (degrees) of the direction ``angle`` (degrees, anticlockwise from +x) seen from
    the centre; widened by ``tol``.  A platen's contact on a disc: ``angle = 90`` the top, ``-90``
    the bottom."""
    cx, cy, r, depth, angle, half = _arc_values(arc)
    rho = np.hypot(x - cx, y - cy)
    off = np.abs(np.angle(np.exp(1j * (np.arctan2(y - cy, x - cx) - angle))))
    return (rho >= r - depth - tol) & (rho <= r + tol) & (off <= half + 1e-12)


def _arc_outline(arc: dict, n: int = 41) -> np.ndarray:
    cx, cy, r, depth, angle, half = _arc_values(arc)
    t = np.linspace(angle - half, angle + half, n)
    rim = np.column_stack([np.cos(t), np.sin(t)])
    xy = np.vstack([r * rim, (r - depth) * rim[::-1], r * rim[:1]])
    return xy + np.array([cx, cy])


REGION_KINDS = {"box": box_mask, "disc": disc_mask}


def region_mask(region: dict, x, y, tol: float = 0.0) -> np.ndarray:
    """Points of a condition's ``region`` table, ``{box = [...]}``, ``{disc = [...]}`` or ``{arc = {...}}``."""
    ((kind, values),) = region.items()
    if kind == "arc":
        return arc_mask(x, y, values, tol)
    return REGION_KINDS[kind](x, y, [float(a) for a in values], tol)


def region_outline(region: dict) -> np.ndarray:
    """(M, 2) closed polyline of a condition's region (m), for plots."""
    ((kind, values),) = region.items()
    if kind == "arc":
        return _arc_outline(values)
    if kind == "box":
        return rectangle(*[float(a) for a in values]).outline()
    cx, cy, r = (float(a) for a in values)
    return Circle((cx, cy), r).outline()
