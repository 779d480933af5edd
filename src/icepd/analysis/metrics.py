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
  own damage does not count, and two cracks that meet do not swap tips.  The
  raw tip history (``crack_extension_<i>``, ``crack_tip_<i>_x/y``) is kept.
- Crack speeds (:func:`crack_speed_measures`).  Damage runs up to a horizon
  ahead of the true tip and jitters there, so the extension's growth between
  two history steps is no speed.  The speed is the least-squares slope of the
  extension over a centred window of :data:`SPEED_WINDOW_HORIZONS` horizons
  of advance at the Rayleigh speed (:func:`speed_window`; 0.75 us at N = 200),
  with the slope's standard error as its uncertainty: a tip error of up to
  one horizon then moves the speed by at most 1/6 of c_R, and the fit averages
  it down.  ``max_crack_speed`` is the largest windowed slope,
  ``mean_crack_speed`` the slope over the whole growth once the crack is one
  horizon long.
- Coalescence.  Growth within one history interval by more than the Rayleigh
  speed allows plus two horizons is no running crack but damage ahead of the
  tip linking up with it (weak grain boundaries, coarse grids, the notch line
  failing at once): such jumps are reported as events (time, length), not as
  speed; windows never span one, and the mean speed leaves their length out.
"""

from __future__ import annotations

import math

import numpy as np

from icepd.kernels.bond_state import broken_census
from icepd.kernels.bond_state import damage as fast_damage
from icepd.model import Model
from icepd.model.bonds import KIND_GRAIN_BOUNDARY, damage

DAMAGE_THRESHOLD = 0.35


def broken_by_class(model: Model) -> tuple[int, int]:
    """(grain-boundary, interior) bonds broken during the run, as pairs."""
    b = model.bonds
    ny = b.code.shape[1]
    directed, directed_gb = broken_census(
        b.code,
        b.initial_code,
        (b.kind_table == KIND_GRAIN_BOUNDARY).astype(np.int32),
        np.zeros(ny, dtype=np.int64),
        np.zeros(ny, dtype=np.int64),
    )
    return int(directed_gb) // 2, (int(directed) - int(directed_gb)) // 2


def grain_boundary_share(model: Model) -> float:
    """Fraction of the bonds intact at t = 0 that cross a grain boundary."""
    alive = model.bonds.initial_code != 0
    gb = model.bonds.kind_table[model.bonds.initial_code] == KIND_GRAIN_BOUNDARY
    total = np.count_nonzero(alive)
    return float(np.count_nonzero(gb & alive) / total) if total else 0.0


def rayleigh_speed(E: float, density: float, nu: float = 1.0 / 3.0) -> float:
    """Rayleigh wave speed (m/s) of an isotropic plane-stress plate.

    The root x = c/cs in (0, 1) of (2 - x^2)^2 = 4 sqrt(1 - x^2 r) sqrt(1 - x^2), with
    r = cs^2/cp^2, cp = sqrt(E / (rho (1 - nu^2))) and cs = sqrt(E / (2 rho (1 + nu))).
    Squared, it is the cubic in xi = x^2: xi^3 - 8 xi^2 + (24 - 16 r) xi - 16 (1 - r) = 0,
    whose one root in (0, 1) is the Rayleigh wave (for nu = 1/3, r = 1/3:
    xi = 2 - 2/sqrt(3), c/cs = 0.9194).  (numpy's polynomial roots, not scipy.optimize:
    importing that cost every dynamic run 0.1 s.)
    """
    cp = math.sqrt(E / (density * (1.0 - nu * nu)))
    cs = math.sqrt(E / (2.0 * density * (1.0 + nu)))
    r = (cs / cp) ** 2
    roots = np.roots([1.0, -8.0, 24.0 - 16.0 * r, -16.0 * (1.0 - r)])
    xi = [z.real for z in roots if abs(z.imag) < 1e-12 and 0.0 < z.real < 1.0]
    if len(xi) != 1:
        raise ValueError(f"rayleigh_speed: no single Rayleigh root for nu = {nu!r} (roots {roots})")
    return cs * math.sqrt(xi[0])


def notch_tips(model: Model) -> list[tuple[float, float]]:
    """The inner end of each pre-crack: the end farther from the plate's boundary."""
    p = model.case.plate

    def inset(pt):
        return min(pt[0], p.lx - pt[0], pt[1], p.ly - pt[1])

    return [tuple(pc.start) if inset(pc.start) > inset(pc.end) else tuple(pc.end) for pc in model.case.precrack]


SPEED_WINDOW_HORIZONS = 6.0  # crack-speed fit window: horizons of advance at the Rayleigh speed
COALESCENCE_HORIZONS = 2.0  # growth in one history interval beyond c_R dt + this many horizons: a jump


def speed_window(model: Model) -> float:
    """Time window (s) of the crack-speed fits: :data:`SPEED_WINDOW_HORIZONS`
    horizons at the Rayleigh speed."""
    c_r = rayleigh_speed(model.case.material.E, model.density)
    return SPEED_WINDOW_HORIZONS * model.lattice.stencil.horizon / c_r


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
        # held or driven regions too, by the condition's name (edges keep their edge name)
        self.layer_masks.update(
            {
                c.name: c.mask
                for c in model.loads.conditions
                if c.edge is None and c.type in ("fixed", "velocity", "displacement")
            }
        )
        for c in model.loads.conditions:  # an edge's outermost real row (layers = false): by the edge's name
            if (
                c.edge is not None
                and c.type in ("fixed", "velocity", "displacement")
                and c.edge not in model.loads.reaction_edges
            ):
                self.layer_masks[c.edge] = self.layer_masks.get(c.edge, False) | c.mask
        self.volume = lat.volume
        self._bonds_key, self._bonds_part = None, {}  # the bond measures and the broken count they are for

    def __call__(self, model: Model, state) -> dict:
        # the bond states change only when bonds break: with the same count broken so far
        # (breaking is for good), the census and the crack tips are those of the last call
        # (no bond broke in 46 of the fracture case's 100 history intervals)
        if self._bonds_key != state.broken_bonds:
            self._bonds_part = self._bond_measures(model)
            self._bonds_key = state.broken_bonds
        bonds = self._bonds_part
        out = {"broken_grain_boundary": bonds["broken_grain_boundary"], "broken_interior": bonds["broken_interior"]}
        for edge, mask in self.layer_masks.items():
            # force the plate exerts on the layer (N); its negative acts on the plate
            out[f"reaction_{edge}_x"] = float(state.force[0][mask].sum()) * self.volume
            out[f"reaction_{edge}_y"] = float(state.force[1][mask].sum()) * self.volume
        out.update(bonds)
        return out

    def _bond_measures(self, model: Model) -> dict:
        """Broken bonds by class and, per notch, the crack extension and tip."""
        out = {}
        out["broken_grain_boundary"], out["broken_interior"] = broken_by_class(model)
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


def coalescence_jumps(time, extension, horizon: float, c_r: float) -> np.ndarray:
    """Indices ``j`` where the extension grew from sample j to j + 1 by more than
    ``c_r (t_j+1 - t_j) + COALESCENCE_HORIZONS horizon``: damage linking up, no running tip."""
    time, extension = np.asarray(time, dtype=float), np.asarray(extension, dtype=float)
    limit = c_r * np.diff(time) + COALESCENCE_HORIZONS * horizon
    return np.nonzero(np.diff(extension) > limit)[0]


def _slope(t: np.ndarray, e: np.ndarray) -> tuple[float, float]:
    """Least-squares slope of e(t) and its standard error (NaN with < 3 points)."""
    tc = t - t.mean()
    sxx = float(np.dot(tc, tc))
    if len(t) < 2 or sxx == 0.0:
        return float("nan"), float("nan")
    slope = float(np.dot(tc, e - e.mean()) / sxx)
    if len(t) < 3:
        return slope, float("nan")
    resid = e - e.mean() - slope * tc
    return slope, math.sqrt(float(np.dot(resid, resid)) / (len(t) - 2) / sxx)


def crack_speed_measures(time, extension, window: float, horizon: float, c_r: float) -> dict:
    """Crack speeds (m/s) of one extension series (m) sampled at ``time`` (s).

    Returns ``speed`` and ``speed_error``, arrays like ``time``: the slope of
    a least-squares line through the samples in the window of length
    ``window`` centred on each sample, and its standard error (NaN where the
    window reaches past the series or over a coalescence jump);
    ``max``, ``max_error``, ``max_time``: the largest of these slopes, its
    error and where; ``mean``, ``mean_error``: the slope over all samples
    once the extension without the jumps exceeds one ``horizon`` (None when
    fewer than 3); ``coalescence``: ``[(time, length), ...]`` of the jumps
    (:func:`coalescence_jumps`).
    """
    t, e = np.asarray(time, dtype=float), np.asarray(extension, dtype=float)
    jumps = coalescence_jumps(t, e, horizon, c_r)
    segment = np.zeros(len(t), dtype=np.int64)
    segment[jumps + 1] = 1
    segment = np.cumsum(segment)  # samples between two jumps share a number
    speed, error = np.full(len(t), np.nan), np.full(len(t), np.nan)
    half = 0.5 * window
    eps = 1e-9 * max(window, 1e-300)
    for i in range(len(t)):
        if t[i] - half < t[0] - eps or t[i] + half > t[-1] + eps:
            continue
        sel = (t >= t[i] - half - eps) & (t <= t[i] + half + eps)
        if np.any(segment[sel] != segment[i]):
            continue
        speed[i], error[i] = _slope(t[sel], e[sel])
    out = {
        "speed": speed,
        "speed_error": error,
        "max": None,
        "max_error": None,
        "max_time": None,
        "mean": None,
        "mean_error": None,
        "coalescence": [(float(t[j + 1]), float(e[j + 1] - e[j])) for j in jumps],
    }
    if np.any(np.isfinite(speed)):
        k = int(np.nanargmax(speed))
        out.update(max=float(speed[k]), max_error=float(error[k]), max_time=float(t[k]))
    running = e.copy()
    for j in jumps:
        running[j + 1 :] -= e[j + 1] - e[j]
    growing = running > horizon
    if np.count_nonzero(growing) >= 3:
        out["mean"], out["mean_error"] = _slope(t[growing], running[growing])
    return out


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
    out["intergranular_ratio"] = (
        out["intergranular_fraction"] / out["gb_bond_share"]
        if out["intergranular_fraction"] is not None and out["gb_bond_share"] > 0
        else None
    )
    window = speed_window(model)
    horizon = model.lattice.stencil.horizon
    fits, events = [], []
    for i in range(len(model.case.precrack)):
        key = f"crack_extension_{i}"
        if key in history:
            fit = crack_speed_measures(history["time"], history[key], window, horizon, out["rayleigh_speed"])
            history[f"crack_speed_{i}"] = fit["speed"]
            history[f"crack_speed_error_{i}"] = fit["speed_error"]
            out[f"crack_extension_{i}"] = float(history[key][-1])
            fits.append(fit)
            events += [{"notch": i, "time": t, "length": length} for t, length in fit["coalescence"]]
    fastest = max((f for f in fits if f["max"] is not None), key=lambda f: f["max"], default=None)
    out["max_crack_speed"] = fastest["max"] if fastest else None
    out["max_crack_speed_error"] = fastest["max_error"] if fastest else None
    out["max_crack_speed_time"] = fastest["max_time"] if fastest else None
    means = [(f["mean"], f["mean_error"]) for f in fits if f["mean"] is not None]
    out["mean_crack_speed"] = float(np.mean([m for m, _ in means])) if means else None
    out["mean_crack_speed_error"] = (
        float(math.sqrt(sum(err * err for _, err in means if math.isfinite(err))) / len(means)) if means else None
    )
    out["crack_speed_window"] = window
    out["crack_speed_window_horizons"] = SPEED_WINDOW_HORIZONS
    out["coalescence"] = sorted(events, key=lambda ev: ev["time"])
    return out


def energy_balance_error(history: dict) -> float:
    """max |E - E_0 - W| / max(W, U, E_0): relative error of the energy balance.

    E = KE + U + D, plus the contact (penalty) energy and the friction loss
    when the run has indenters, and the energy of the crushed ice cleared from
    the model (``cleared_energy``); E_0 its value at t = 0 (the kinetic energy of
    an initial velocity; 0 for a sheet starting at rest).
    """
    total = history["kinetic_energy"] + history["elastic_energy"] + history["dissipated_energy"]
    for key in ("contact_energy", "friction_dissipated", "cleared_energy"):
        if key in history:
            total = total + history[key]
    balance = total - total[0] - history["external_work"]
    scale = max(
        float(np.max(np.abs(history["external_work"]))),
        float(np.max(history["elastic_energy"])),
        float(total[0]),
        1e-300,
    )
    return float(np.max(np.abs(balance)) / scale)
