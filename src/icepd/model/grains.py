"""Voronoi polycrystals of columnar ice, defined geometrically.

A :class:`Polycrystal` is a set of seed points (m) plus one c-axis orientation
per grain (rad, reduced to ``[0, pi)``).  Grain ``g`` is the Voronoi cell of
seed ``g``: every point belongs to the grain of its nearest seed.  Nothing here
depends on a peridynamic grid; a discretisation asks
:meth:`Polycrystal.grain_of` for the grain of each of its nodes.

Seeds must be finite and distinct.  They may lie outside the plate: such a
grain covers only the part of its cell that falls inside the plate, possibly
none at all (then no node is ever assigned to it).

The double-grain plate of the paper (section 5.2, 2.4 x 1.2 mm, left half at
-45 deg, right half at +45 deg) is::

    polycrystal_from_arrays([[0.6e-3, 0.6e-3], [1.8e-3, 0.6e-3]],
                            [-np.pi / 4 % np.pi, np.pi / 4])

whose grain boundary is the vertical line x = 1.2e-3 m.
"""

from __future__ import annotations

import math
import numbers
import os
import tempfile
from dataclasses import dataclass

import numpy as np

__all__ = [
    "Polycrystal",
    "make_polycrystal",
    "single_grain",
    "polycrystal_from_arrays",
    "load_grains_csv",
    "save_grains_csv",
]

CSV_HEADER = "x,y,theta"


@dataclass(frozen=True, eq=False)
class Polycrystal:
    """Voronoi polycrystal: grain ``g`` is the set of points nearest ``seeds[g]``.

    Attributes
    ----------
    seeds : (G, 2) float64 array
        Seed positions (m); finite and pairwise distinct.
    theta : (G,) float64 array
        c-axis orientation of each grain (rad) from the global x axis, in
        ``[0, pi)``; values given outside that range are reduced modulo pi.

    Both arrays are stored as read-only float64 copies.  Instances compare by
    identity (``eq=False``): compare ``seeds`` and ``theta`` explicitly.
    """

    seeds: np.ndarray
    theta: np.ndarray

    def __post_init__(self) -> None:
        seeds = np.array(self.seeds, dtype=np.float64)  # copy
        if seeds.ndim != 2 or seeds.shape[1] != 2 or seeds.shape[0] < 1:
            raise ValueError(f"seeds must have shape (G, 2) with G >= 1, got {seeds.shape}")
        if not np.all(np.isfinite(seeds)):
            raise ValueError("seeds must be finite (no NaN or inf)")
        if np.unique(seeds, axis=0).shape[0] != seeds.shape[0]:
            raise ValueError("seeds must be pairwise distinct (found a repeated seed)")
        theta = np.array(self.theta, dtype=np.float64)
        if theta.shape != (seeds.shape[0],):
            raise ValueError(f"theta must have shape ({seeds.shape[0]},) (one angle per seed), got {theta.shape}")
        theta = _reduce_angle(theta, "theta")
        seeds.flags.writeable = False
        theta.flags.writeable = False
        object.__setattr__(self, "seeds", seeds)
        object.__setattr__(self, "theta", theta)

    @property
    def count(self) -> int:
        """Number of grains G."""
        return int(self.seeds.shape[0])

    def grain_of(self, points: np.ndarray) -> np.ndarray:
        """Grain id of each point: the index of its nearest seed.

        Parameters
        ----------
        points : (N, 2) array_like
            Positions (m); must be finite.

        Returns
        -------
        (N,) int32 array of grain ids in ``[0, G)``.  A point equidistant from
        several seeds gets whichever the kd-tree (:class:`scipy.spatial.cKDTree`)
        returns; this is reproducible for the same seeds and points.
        """
        pts = np.asarray(points, dtype=np.float64)
        if pts.ndim != 2 or pts.shape[1] != 2:
            raise ValueError(f"points must have shape (N, 2), got {pts.shape}")
        if not np.all(np.isfinite(pts)):
            raise ValueError("points must be finite (no NaN or inf)")
        if pts.shape[0] == 0:
            return np.empty(0, dtype=np.int32)
        from scipy.spatial import cKDTree  # imported where used: scipy.spatial costs every run 0.3 s

        _, idx = cKDTree(self.seeds).query(pts, k=1)
        return np.asarray(idx, dtype=np.int32)

    def boundary_segments(self, lx: float, ly: float) -> np.ndarray:
        """Grain-boundary line segments inside the plate ``[0, lx] x [0, ly]`` (m).

        Returns
        -------
        (S, 2, 2) float64 array; ``segments[s]`` is ``[[x0, y0], [x1, y1]]``.
        Only ridges between two grains are returned, never the plate edges.

        Method: the Voronoi diagram of the seeds plus four far-away sentinel
        points (far enough that no point of the plate is nearer a sentinel than
        a seed, and every ridge between two seeds is a finite segment); each
        seed-seed ridge is clipped to the plate (Liang-Barsky).  Unlike the
        mirrored-seed construction used for Lloyd relaxation, this is exact
        also for seeds outside the plate.
        """
        lx, ly = _check_box(lx, ly)
        g = self.count
        if g < 2:
            return np.empty((0, 2, 2))
        centre = np.array([lx, ly]) / 2.0
        reach = np.hypot(lx, ly) + np.max(np.linalg.norm(self.seeds - centre, axis=1))
        sentinels = centre + 4.0 * reach * np.array([[-1.0, -1.0], [1.0, -1.0], [1.0, 1.0], [-1.0, 1.0]])
        from scipy.spatial import Voronoi

        vor = Voronoi(np.vstack([self.seeds, sentinels]))
        ridges = np.asarray(vor.ridge_vertices, dtype=np.int64).reshape(-1, 2)
        real = np.all(vor.ridge_points < g, axis=1) & np.all(ridges >= 0, axis=1)
        return _clip_segments(vor.vertices[ridges[real]], lx, ly)

    def mean_size(self, lx: float, ly: float) -> float:
        """Mean grain size (m) on the plate ``lx x ly``: ``sqrt(lx * ly / G)``."""
        lx, ly = _check_box(lx, ly)
        return math.sqrt(lx * ly / self.count)


def make_polycrystal(
    lx: float,
    ly: float,
    *,
    count: int | None = None,
    mean_size: float | None = None,
    seed: int = 0,
    theta: np.ndarray | float | None = None,
    relax: int = 2,
) -> Polycrystal:
    """Random, Lloyd-relaxed Voronoi polycrystal on the plate ``[0, lx] x [0, ly]`` (m).

    Parameters
    ----------
    lx, ly : float
        Plate size (m), > 0.
    count : int, optional
        Number of grains, >= 1.
    mean_size : float, optional
        Target mean grain size (m), ``sqrt`` of the area per grain, > 0; gives
        ``count = max(1, round(lx * ly / mean_size**2))``.  Give exactly one of
        ``count`` and ``mean_size``.
    seed : int
        Seed (>= 0) of :func:`numpy.random.default_rng`.  Seeds are drawn
        uniformly in the plate first, orientations afterwards, so the seed
        positions do not depend on ``theta`` and the drawn orientations do not
        depend on ``relax``.
    theta : None, float or (count,) array_like
        None: uniform in ``[0, pi)`` from the same generator; a float: every
        grain at that angle (rad); an array: one angle per grain (rad).  All are
        reduced modulo pi.
    relax : int
        Number of Lloyd iterations (>= 0, default 2).  Each moves every seed to
        the area centroid of its Voronoi cell clipped to the plate, making the
        grains equiaxed like a columnar-ice thin section.  The clipped cells are
        the exact polygons of the Voronoi diagram of the seeds mirrored across
        the four plate edges; centroids come from the shoelace formula.
    """
    lx, ly = _check_box(lx, ly)
    if (count is None) == (mean_size is None):
        raise ValueError("give exactly one of count (int >= 1) and mean_size (m, > 0)")
    if count is not None:
        if not _is_int(count) or count < 1:
            raise ValueError(f"count must be an integer >= 1, got {count!r}")
        n = int(count)
    else:
        if not _is_real(mean_size) or not math.isfinite(mean_size) or mean_size <= 0:
            raise ValueError(f"mean_size must be a finite number > 0 (m), got {mean_size!r}")
        n = max(1, round(lx * ly / float(mean_size) ** 2))
    if not _is_int(seed) or seed < 0:
        raise ValueError(f"seed must be an integer >= 0, got {seed!r}")
    if not _is_int(relax) or relax < 0:
        raise ValueError(f"relax must be an integer >= 0, got {relax!r}")

    rng = np.random.default_rng(int(seed))
    seeds = rng.uniform(size=(n, 2)) * np.array([lx, ly])
    if theta is None:
        angles = rng.uniform(0.0, np.pi, size=n)
    else:
        angles = _theta_array(theta, n)
    for _ in range(int(relax)):
        seeds = _lloyd_step(seeds, lx, ly)
    return Polycrystal(seeds, angles)


def single_grain(lx: float, ly: float, theta: float) -> Polycrystal:
    """One grain filling the plate: a single seed at its centre ``(lx/2, ly/2)`` (m)."""
    lx, ly = _check_box(lx, ly)
    return Polycrystal(np.array([[lx / 2.0, ly / 2.0]]), _theta_array(theta, 1))


def polycrystal_from_arrays(seeds: np.ndarray, theta: np.ndarray | float) -> Polycrystal:
    """Polycrystal from explicit seeds ``(G, 2)`` (m) and orientations ``(G,)`` (rad).

    ``theta`` may also be a single float applied to every grain.  Seeds must be
    finite and distinct but may lie outside any plate (see the module notes).
    """
    seeds = np.asarray(seeds, dtype=np.float64)
    if seeds.ndim != 2 or seeds.shape[1] != 2 or seeds.shape[0] < 1:
        raise ValueError(f"seeds must have shape (G, 2) with G >= 1, got {seeds.shape}")
    return Polycrystal(seeds, _theta_array(theta, seeds.shape[0]))


def save_grains_csv(poly: Polycrystal, path: str | os.PathLike) -> None:
    """Write ``poly`` as CSV (header ``x,y,theta``; x, y in m, theta in rad).

    Floats are written with ``repr`` so :func:`load_grains_csv` reads them back
    bit for bit.  The file is written to a temporary file in the same directory
    and moved into place with :func:`os.replace`, so readers never see a
    partial file.
    """
    if not isinstance(poly, Polycrystal):
        raise ValueError(f"poly must be a Polycrystal, got {type(poly).__name__}")
    path = os.fspath(path)
    lines = [CSV_HEADER]
    lines += [f"{x!r},{y!r},{t!r}" for (x, y), t in zip(poly.seeds.tolist(), poly.theta.tolist())]
    directory = os.path.dirname(os.path.abspath(path))
    fd, tmp = tempfile.mkstemp(prefix=".grains-", suffix=".csv.tmp", dir=directory)
    try:
        with os.fdopen(fd, "w", encoding="ascii", newline="\n") as f:
            f.write("\n".join(lines) + "\n")
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def load_grains_csv(path: str | os.PathLike) -> Polycrystal:
    """Read a polycrystal written by :func:`save_grains_csv`.

    The first non-blank line must be the header ``x,y,theta``; every following
    non-blank line holds three numbers: x (m), y (m), theta (rad).
    """
    path = os.fspath(path)
    with open(path, encoding="ascii") as f:
        rows = [(k, line.strip()) for k, line in enumerate(f, start=1) if line.strip()]
    if not rows or rows[0][1].replace(" ", "") != CSV_HEADER:
        raise ValueError(f"path {path!r}: first line must be the header {CSV_HEADER!r}")
    values = []
    for k, line in rows[1:]:
        fields = line.split(",")
        try:
            if len(fields) != 3:
                raise ValueError
            values.append([float(v) for v in fields])
        except ValueError:
            raise ValueError(f"path {path!r}, line {k}: expected three numbers x,y,theta, got {line!r}") from None
    if not values:
        raise ValueError(f"path {path!r}: no grains (need at least one data row)")
    data = np.array(values, dtype=np.float64)
    return Polycrystal(data[:, :2], data[:, 2])


# ---------------------------------------------------------------- helpers


def _is_int(v) -> bool:
    return isinstance(v, numbers.Integral) and not isinstance(v, bool)


def _is_real(v) -> bool:
    return isinstance(v, numbers.Real) and not isinstance(v, bool)


def _check_box(lx, ly) -> tuple[float, float]:
    for name, v in (("lx", lx), ("ly", ly)):
        if not _is_real(v) or not math.isfinite(v) or v <= 0:
            raise ValueError(f"{name} must be a finite number > 0 (m), got {v!r}")
    return float(lx), float(ly)


def _reduce_angle(theta: np.ndarray, name: str) -> np.ndarray:
    """Finite angles (rad) reduced to ``[0, pi)``."""
    if not np.all(np.isfinite(theta)):
        raise ValueError(f"{name} must be finite (no NaN or inf)")
    out = np.mod(theta, np.pi)
    out[out >= np.pi] = 0.0  # np.mod(-tiny, pi) rounds to pi
    return out


def _theta_array(theta, n: int) -> np.ndarray:
    """A float -> ``n`` copies; an array -> checked to have length ``n``."""
    arr = np.asarray(theta, dtype=np.float64)
    if arr.ndim == 0:
        arr = np.full(n, float(arr))
    elif arr.shape != (n,):
        raise ValueError(f"theta must be a float or have length {n} (one angle per grain), got shape {arr.shape}")
    return _reduce_angle(arr, "theta")


def _lloyd_step(seeds: np.ndarray, lx: float, ly: float) -> np.ndarray:
    """Move each seed (inside the plate) to the centroid of its plate-clipped cell.

    With the seeds mirrored across the four plate edges, the Voronoi cell of
    each original seed is exactly its cell clipped to the plate.
    """
    x, y = seeds[:, 0], seeds[:, 1]
    mirrored = np.vstack(
        [
            seeds,
            np.column_stack([-x, y]),
            np.column_stack([2 * lx - x, y]),
            np.column_stack([x, -y]),
            np.column_stack([x, 2 * ly - y]),
        ]
    )
    from scipy.spatial import Voronoi

    vor = Voronoi(mirrored)
    out = seeds.copy()
    for g in range(seeds.shape[0]):
        region = vor.regions[vor.point_region[g]]
        if len(region) >= 3 and -1 not in region:
            centroid = _polygon_centroid(vor.vertices[region])
            if centroid is not None:
                out[g] = centroid
    return np.clip(out, 0.0, [lx, ly])


def _polygon_centroid(vertices: np.ndarray) -> np.ndarray | None:
    """Area centroid of a convex polygon given its vertices in any order (None if degenerate)."""
    c = vertices.mean(axis=0)
    p = vertices - c
    p = p[np.argsort(np.arctan2(p[:, 1], p[:, 0]))]
    q = np.roll(p, -1, axis=0)
    cross = p[:, 0] * q[:, 1] - q[:, 0] * p[:, 1]
    area = 0.5 * cross.sum()
    if not area > 0.0:
        return None
    return c + ((p + q) * cross[:, None]).sum(axis=0) / (6.0 * area)


def _clip_segments(seg: np.ndarray, lx: float, ly: float) -> np.ndarray:
    """Clip (S, 2, 2) segments to ``[0, lx] x [0, ly]`` (Liang-Barsky); drop the ones outside."""
    a, d = seg[:, 0], seg[:, 1] - seg[:, 0]
    t0 = np.zeros(len(seg))
    t1 = np.ones(len(seg))
    keep = np.ones(len(seg), dtype=bool)
    for p, q in ((-d[:, 0], a[:, 0]), (d[:, 0], lx - a[:, 0]), (-d[:, 1], a[:, 1]), (d[:, 1], ly - a[:, 1])):
        keep &= ~((p == 0) & (q < 0))
        with np.errstate(divide="ignore", invalid="ignore"):
            r = q / p
        t0 = np.where(p < 0, np.maximum(t0, r), t0)
        t1 = np.where(p > 0, np.minimum(t1, r), t1)
    keep &= t0 < t1
    a, d, t0, t1 = a[keep], d[keep], t0[keep], t1[keep]
    out = np.stack([a + t0[:, None] * d, a + t1[:, None] * d], axis=1)
    return np.clip(out, 0.0, [lx, ly])


def flawed_facet_cuts(lattice, grain: np.ndarray, fraction: float, seed: int, count: int = 0) -> np.ndarray | None:
    """(K, NY, NX) bool: the bonds across the flawed grain-boundary facets, or None without flaws.

    A facet is the boundary between two neighbouring grains (a pair of grain
    ids that some bond joins).  ``count > 0``: the ``count`` longest facets, by
    the number of bonds across them (ties: the lower grain pair); else
    ``round(fraction * facets)`` of them chosen with
    ``numpy.random.default_rng(seed)``.  Every bond joining the two grains of a
    flawed facet is marked (both copies: the pair is unordered).  ``grain``
    (NY, NX) grain id per node.
    """
    if fraction <= 0.0 and count <= 0:
        return None
    from icepd.model.bonds import neighbour_value

    n_grains = int(grain.max()) + 1
    keys = []
    for k in range(lattice.stencil.size):
        far = neighbour_value(lattice, grain, k, fill=-1)
        across = (far >= 0) & (far != grain)
        keys.append(np.minimum(grain, far)[across].astype(np.int64) * n_grains + np.maximum(grain, far)[across])
    all_keys = np.concatenate(keys) if keys else np.zeros(0, dtype=np.int64)
    facets, bonds_across = np.unique(all_keys, return_counts=True)
    if count > 0:
        chosen = facets[np.argsort(-bonds_across, kind="stable")[: min(count, len(facets))]]
    else:
        chosen = np.random.default_rng(seed).choice(facets, size=int(round(fraction * len(facets))), replace=False)
    cuts = np.zeros((lattice.stencil.size,) + lattice.shape, dtype=bool)
    for k in range(lattice.stencil.size):
        far = neighbour_value(lattice, grain, k, fill=-1)
        key = np.minimum(grain, far).astype(np.int64) * n_grains + np.maximum(grain, far)
        cuts[k] = (far >= 0) & (far != grain) & np.isin(key, chosen)
    return cuts
