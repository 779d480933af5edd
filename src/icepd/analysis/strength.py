"""Strength measures of a test specimen from its peak force: tension, three-point bending, Brazilian.

Also the elastic references of the Brazilian disc: Hondros' centre stress
for a load spread over platen arcs (:func:`hondros_centre_stress`) and the
strain a displacement field has at a point (:func:`strain_at`), to compare
the model with them (docs/strength.md, "Brazilian test").
"""

from __future__ import annotations

import math

import numpy as np


def splitting_strength(force: float, diameter: float, thickness: float) -> float:
    """Brazilian splitting strength sigma_t = 2 P / (pi D t) (Pa) of a disc of diameter D (m) and
    thickness t (m) under the diametral force P (N): the horizontal stress at the centre of an
    elastic disc under two opposite point loads (Hertz 1883; Timoshenko & Goodier, art. 41)."""
    return 2.0 * abs(force) / (math.pi * diameter * thickness)


def hondros_factor(half_angle_deg: float) -> float:
    """Centre stress of a disc loaded by radial pressure over two opposite arcs of half-angle alpha,
    over 2 P / (pi D t): (sin 2 alpha - alpha) / sin alpha.

    Hondros (1959) gives the centre stress (2 p / pi) (sin 2 alpha - alpha) for the pressure p;
    its resultant is P = p D t sin alpha (Hondros writes P ~ p D t alpha, which gives the factor
    (sin 2 alpha - alpha) / alpha, 0.5% lower at alpha = 10 deg).  1 - 7 alpha^2 / 6 + ... for
    small alpha: 0.965 at 10 deg, 0.920 at 15 deg.
    """
    a = math.radians(half_angle_deg)
    return (math.sin(2.0 * a) - a) / math.sin(a)


def hondros_centre_stress(force: float, diameter: float, thickness: float, half_angle_deg: float) -> tuple:
    """(sigma_xx, sigma_yy) (Pa) at the centre of a disc under the diametral force P (N) spread as
    a uniform radial pressure over arcs of half-angle alpha about the loading (y) axis (Hondros 1959):
    sigma_xx = (2 P / (pi D t)) (sin 2a - a) / sin a (tension), sigma_yy = -(2 P / (pi D t)) (sin 2a + a)
    / sin a (compression; -3 times sigma_xx for point loads)."""
    a = math.radians(half_angle_deg)
    s = splitting_strength(force, diameter, thickness) / math.sin(a)
    return s * (math.sin(2.0 * a) - a), -s * (math.sin(2.0 * a) + a)


def strain_at(x: np.ndarray, u: np.ndarray, point, radius: float) -> np.ndarray:
    """(2, 2) small strain at ``point`` (m): the symmetric part of the gradient of the affine
    field ``u = a + G (x - point)`` fitted by least squares to the nodes within ``radius`` (m).

    ``x``, ``u``: (N, 2) node positions and displacements (m), as a
    :class:`~icepd.output.result.Result` holds them.  Needs at least three
    nodes not on one line within ``radius``.
    """
    d = np.asarray(x, dtype=float) - np.asarray(point, dtype=float)
    near = np.hypot(d[:, 0], d[:, 1]) <= radius
    if np.count_nonzero(near) < 3:
        raise ValueError(f"strain_at: fewer than 3 nodes within {radius:g} m of {point}")
    a = np.column_stack([np.ones(np.count_nonzero(near)), d[near]])
    coef, *_ = np.linalg.lstsq(a, np.asarray(u, dtype=float)[near], rcond=None)
    grad = coef[1:].T  # grad[i, j] = du_i / dx_j
    return 0.5 * (grad + grad.T)


def primary_failure_load(history: dict | None, peak_force: float) -> tuple[float, int | None]:
    """(|F| (N), step) at primary fracture: the highest force on the equilibrium path up to the end of
    the first unstable load step (the first snap-back: a crack that runs at a fixed displacement),
    or (|peak_force|, None) when no step was unstable.

    The Brazilian test's failure load (ASTM D3967, ISRM 1978: the load at which the disc splits).  A
    disc held by bonded platens keeps carrying load after it has split (its halves stay bonded to the
    platens, no contact law separates them), so the run's overall peak can come later and mean nothing.
    """
    if not history or "unstable" not in history or "path_force" not in history:
        return abs(peak_force), None
    unstable = [int(s) for s, flag in zip(history["step"], history["unstable"]) if flag]
    if not unstable:
        return abs(peak_force), None
    first = unstable[0]
    force = np.abs(np.asarray(history["path_force"], dtype=float))
    upto = np.asarray(history["path_step"]) <= first
    return float(force[upto].max()), first


def strength_of(case, peak_force: float | None, control_axis: int | None, history: dict | None = None) -> dict:
    """The case's strength measure from the peak force (N): ``{"strength": Pa, ...}``.

    ``tension``: peak force over the ligament area ``ligament x thickness``
    (ligament default: the plate's width across the load direction);
    ``three_point_bending``: sigma_f = 3 F L / (2 b h^2) with the span L,
    thickness b and depth h (default ``plate.ly``); ``brazilian``: the
    splitting strength 2 F / (pi D t) (:func:`splitting_strength`, D default
    ``plate.diameter``) at the primary failure load F (``failure_load``,
    :func:`primary_failure_load`, from the run's ``history``), with
    ``strength.half_angle`` also Hondros' centre stress (``strength_hondros``,
    :func:`hondros_factor`).
    """
    spec = getattr(case, "strength", None)
    measure = getattr(spec, "measure", "none") if spec is not None else "none"
    out: dict = {"strength_measure": measure}
    if measure == "none" or peak_force is None:
        return out
    b = case.plate.thickness
    if measure == "tension":
        ligament = spec.ligament
        if ligament is None:
            ligament = case.plate.lx if control_axis == 1 else case.plate.ly
        out.update(strength=abs(peak_force) / (ligament * b), ligament=ligament)
    elif measure == "three_point_bending":
        depth = spec.depth if spec.depth is not None else case.plate.ly
        out.update(strength=3.0 * abs(peak_force) * spec.span / (2.0 * b * depth**2), span=spec.span, depth=depth)
    elif measure == "brazilian":
        diameter = spec.diameter if spec.diameter is not None else case.plate.diameter
        load, step = primary_failure_load(history, peak_force)
        out.update(
            strength=splitting_strength(load, diameter, b), diameter=diameter, failure_load=load, failure_load_step=step
        )
        if spec.half_angle is not None:
            factor = hondros_factor(spec.half_angle)
            out.update(half_angle=spec.half_angle, hondros_factor=factor, strength_hondros=factor * out["strength"])
    return out
