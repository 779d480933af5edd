"""Fracture measures: the failure mode as numbers instead of a picture.

Per history step (:class:`FractureObserver`): broken bonds by class, reaction
force on each loaded edge, and how far damage has spread from each notch tip.
Per run (:func:`fracture_measures`): intergranular fraction next to the share
of grain-boundary bonds, damaged area fraction, crack speed.

Conventions:
- Bonds are counted as pairs.  "Broken during the run" excludes the bonds
  removed by pre-cracks at t = 0.
- The damaged area fraction is the fraction of real nodes with
  damage > :data:`DAMAGE_THRESHOLD`.
- The crack tip of a notch is the damaged node (damage > threshold) farthest
  from the notch tip that is connected to the notch through damaged nodes
  (8-connected on the grid), lies ahead of the tip (beyond the line through
  the tip normal to the notch) and is nearer to this notch tip than to any
  other; its distance from the notch tip is the crack extension.  The notch's
  own damage does not count, and two cracks that meet do not swap tips.  The crack speed is the extension's growth over a window of
  :func:`speed_window` (long enough that one grid spacing is less than 10% of
  the Rayleigh speed), so the grid's discreteness does not read as speed;
  damage runs up to a horizon ahead of the true tip, so this windowed maximum
  can exceed the average by about delta / window.  ``mean_crack_speed`` is the
  least-squares slope of the extension once it exceeds one horizon.
"""

from __future__ import annotations

import math

import numpy as np

from .bonds import KIND_GRAIN_BOUNDARY, damage
from .kernels.bond_state import broken_census, damage as fast_damage
from .model import Model

DAMAGE_THRESHOLD = 0.35


def broken_by_class(model: Model) -> tuple[int, int]:
    """(grain-boundary, interior) bonds broken during the run, as pairs."""
    b = model.bonds
    ny = b.code.shape[1]
    directed, directed_gb = broken_census(b.code, b.initial_code, (b.kind_table == KIND_GRAIN_BOUNDARY).astype(np.int32),
                                          np.zeros(ny, dtype=np.int64), np.zeros(ny, dtype=np.int64))
    return int(directed_gb) // 2, (int(directed) - int(directed_gb)) // 2


def grain_boundary_share(model: Model) -> float:
    """Fraction of the bonds intact at t = 0 that cross a grain boundary."""
    alive = model.bonds.initial_code != 0
    gb = model.bonds.kind_table[model.bonds.initial_code] == KIND_GRAIN_BOUNDARY
    total = np.count_nonzero(alive)
    return float(np.count_nonzero(gb & alive) / total) if total else 0.0


def rayleigh_speed(E: float, density: float, nu: float = 1.0 / 3.0) -> float:
    """Rayleigh wave speed (m/s) of an isotropic plane-stress plate.

    Solves (2 - x^2)^2 = 4 sqrt(1 - x^2 cs^2/cp^2) sqrt(1 - x^2), x = c/cs, with
    cp = sqrt(E / (rho (1 - nu^2))) and cs = sqrt(E / (2 rho (1 + nu))).
    """
    cp = math.sqrt(E / (density * (1.0 - nu * nu)))
    cs = math.sqrt(E / (2.0 * density * (1.0 + nu)))
    r = (cs / cp) ** 2

    def f(x):
        return (2.0 - x * x) ** 2 - 4.0 * math.sqrt(1.0 - x * x * r) * math.sqrt(1.0 - x * x)

    from scipy import optimize  # scipy is imported only where used: it costs a static run 0.3 s

    return cs * optimize.brentq(f, 0.5, 0.9999)


def notch_tips(model: Model) -> list[tuple[float, float]]:
    """The inner end of each pre-crack: the end farther from the plate's boundary."""
    p = model.case.plate

    def inset(pt):
        return min(pt[0], p.lx - pt[0], pt[1], p.ly - pt[1])

    return [tuple(pc.start) if inset(pc.start) > inset(pc.end) else tuple(pc.end) for pc in model.case.precrack]


def speed_window(model: Model) -> float:
    """Time window (s) for crack speeds: 10 grid spacings at the Rayleigh speed."""
    c_r = rayleigh_speed(model.case.material.E, model.density)
    return 10.0 * model.lattice.dx / c_r


class FractureObserver:
    """History entries at each history step (see module docstring)."""

    def __init__(self, model: Model):
        lat = model.lattice
        self.tips = notch_tips(model)
        x, y = lat.coordinates
        self.x, self.y = x, y
        self.real = lat.real
        self.notch_nodes, self.ahead = [], []
        tip_dist = [np.hypot(x - tx, y - ty) for tx, ty in self.tips]
        for i, (pc, tip) in enumerate(zip(model.case.precrack, self.tips)):
            d = _distance_to_segment(x, y, pc.start, pc.end)
            self.notch_nodes.append(self.real & (d <= lat.stencil.horizon))
            mouth = pc.end if tuple(pc.start) == tip else pc.start
            ux, uy = tip[0] - mouth[0], tip[1] - mouth[1]
            ahead = (x - tip[0]) * ux + (y - tip[1]) * uy > 0
            own = np.all([tip_dist[i] <= other for other in tip_dist], axis=0)
            self.ahead.append(ahead & own)
        self.layer_masks = {edge: lat.layer_mask(edge) for edge in model.loads.reaction_edges}
        self.volume = lat.volume

    def __call__(self, model: Model, state) -> dict:
        out = {}
        out["broken_grain_boundary"], out["broken_interior"] = broken_by_class(model)
        for edge, mask in self.layer_masks.items():
            # force the plate exerts on the layer (N); its negative acts on the plate
            out[f"reaction_{edge}_x"] = float(state.force[0][mask].sum()) * self.volume
            out[f"reaction_{edge}_y"] = float(state.force[1][mask].sum()) * self.volume
        if self.tips:
            damaged = (fast_damage(model.lattice, model.bonds) > DAMAGE_THRESHOLD) & self.real
            from scipy import ndimage

            labels, _ = ndimage.label(damaged, structure=np.ones((3, 3), dtype=int))
            for i, (tip, near, ahead) in enumerate(zip(self.tips, self.notch_nodes, self.ahead)):
                ids = np.unique(labels[near & damaged])
                ids = ids[ids > 0]
                sel = np.isin(labels, ids) & ahead
                if len(ids) == 0 or not sel.any():
                    out[f"crack_extension_{i}"] = 0.0
                    out[f"crack_tip_{i}_x"], out[f"crack_tip_{i}_y"] = tip
                    continue
                dist = np.hypot(self.x[sel] - tip[0], self.y[sel] - tip[1])
                far = np.argmax(dist)
                out[f"crack_extension_{i}"] = float(dist[far])
                out[f"crack_tip_{i}_x"] = float(self.x[sel][far])
                out[f"crack_tip_{i}_y"] = float(self.y[sel][far])
        return out


def _distance_to_segment(x, y, a, b):
    ax, ay = a
    bx, by = b
    vx, vy = bx - ax, by - ay
    t = np.clip(((x - ax) * vx + (y - ay) * vy) / (vx * vx + vy * vy), 0.0, 1.0)
    return np.hypot(x - (ax + t * vx), y - (ay + t * vy))


def crack_speeds(time: np.ndarray, extension: np.ndarray, window: float) -> np.ndarray:
    """Speed (m/s) of a crack extension series: growth over the trailing ``window`` (s).

    Entries earlier than one window are NaN.
    """
    time = np.asarray(time, dtype=float)
    extension = np.asarray(extension, dtype=float)
    earlier = np.interp(time - window, time, extension, left=np.nan)
    return (extension - earlier) / window


def fracture_measures(model: Model, history: dict) -> dict:
    """Per-run fracture measures for ``summary.json`` (also adds speed series to ``history``)."""
    n_gb, n_int = broken_by_class(model)
    total = n_gb + n_int
    phi = damage(model.lattice, model.bonds)[model.lattice.real]
    out = {
        "broken_bonds": total,
        "broken_grain_boundary": n_gb,
        "broken_interior": n_int,
        "intergranular_fraction": (n_gb / total) if total else None,
        "gb_bond_share": grain_boundary_share(model),
        "damaged_area_fraction": float(np.mean(phi > DAMAGE_THRESHOLD)),
        "rayleigh_speed": rayleigh_speed(model.case.material.E, model.density),
    }
    out["intergranular_ratio"] = (out["intergranular_fraction"] / out["gb_bond_share"]
                                  if out["intergranular_fraction"] is not None and out["gb_bond_share"] > 0 else None)
    speeds, means = [], []
    window = speed_window(model)
    horizon = model.lattice.stencil.horizon
    for i in range(len(model.case.precrack)):
        key = f"crack_extension_{i}"
        if key in history:
            v = crack_speeds(history["time"], history[key], window)
            history[f"crack_speed_{i}"] = v
            if np.any(np.isfinite(v)):
                speeds.append(float(np.nanmax(v)))
            out[f"crack_extension_{i}"] = float(history[key][-1])
            growing = np.asarray(history[key]) > horizon
            if np.count_nonzero(growing) >= 3:
                means.append(float(np.polyfit(history["time"][growing], history[key][growing], 1)[0]))
    out["max_crack_speed"] = max(speeds) if speeds else None
    # average speed: least-squares slope of the extension once it exceeds one horizon
    out["mean_crack_speed"] = float(np.mean(means)) if means else None
    out["crack_speed_window"] = window
    return out
