"""Checks of the case keys that describe shapes: ``[[cutout]]``, ``bc.I.region`` and ``[[indenter]]``.

Called by :func:`icepd.case.case_from_dict` (they raise :class:`~icepd.case.CaseError`
naming the key); kept apart from the schema so :mod:`icepd.case.schema` stays short.
"""

from __future__ import annotations

import math

import numpy as np

from icepd.case.schema import CUTOUT_KEYS, NUM, Case, CaseError, CutoutSpec, IndenterSpec
from icepd.core import geometry
from icepd.core.geometry import polygon_area, polygon_self_intersection


def _finite_numbers(v, n: int) -> bool:
    return (
        isinstance(v, list)
        and len(v) == n
        and all(isinstance(a, NUM) and not isinstance(a, bool) and math.isfinite(a) for a in v)
    )


def check_region(region: dict, where: str) -> None:
    """``{box = [xmin, xmax, ymin, ymax]}`` or ``{disc = [x, y, r]}`` (m)."""
    if len(region) != 1 or next(iter(region)) not in ("box", "disc"):
        raise CaseError(
            f"{where}: expected one key, box = [xmin, xmax, ymin, ymax] or disc = [x, y, r] (m), got {sorted(region)}"
        )
    ((kind, v),) = region.items()
    if kind == "box":
        if not _finite_numbers(v, 4):
            raise CaseError(f"{where}.box: must be four finite numbers [xmin, xmax, ymin, ymax] (m), got {v!r}")
        if not (v[0] < v[1] and v[2] < v[3]):
            raise CaseError(f"{where}.box: need xmin < xmax and ymin < ymax, got {v!r}")
    else:
        if not _finite_numbers(v, 3):
            raise CaseError(f"{where}.disc: must be three finite numbers [x, y, r] (m), got {v!r}")
        if not v[2] > 0:
            raise CaseError(f"{where}.disc: the radius r must be > 0, got {v[2]!r}")


def check_cutout(c: CutoutSpec, where: str) -> None:
    """The keys of the cut-out's shape are given, no others; the shape is not degenerate."""
    needed = CUTOUT_KEYS[c.shape]
    for key in needed:
        if getattr(c, key) is None:
            raise CaseError(f"{where}.{key}: required for shape = '{c.shape}'")
    for key in sorted({k for keys in CUTOUT_KEYS.values() for k in keys} - set(needed)):
        if getattr(c, key) is not None:
            raise CaseError(f"{where}.{key}: not a key of shape = '{c.shape}' (its keys: {', '.join(needed)})")
    if c.shape == "rectangle" and not (c.xmin < c.xmax and c.ymin < c.ymax):
        raise CaseError(f"{where}: need xmin < xmax and ymin < ymax")
    if c.shape == "polygon":
        if len(c.vertices) < 3:
            raise CaseError(f"{where}.vertices: a polygon needs at least 3 vertices, got {len(c.vertices)}")
        for i, p in enumerate(c.vertices):
            if not _finite_numbers(p, 2):
                raise CaseError(f"{where}.vertices.{i}: must be a pair of finite numbers [x, y] (m), got {p!r}")
        crossing = geometry.polygon_self_intersection(c.vertices)
        if crossing is not None:
            raise CaseError(
                f"{where}.vertices: the polygon intersects itself (edges {crossing[0]} and {crossing[1]}, "
                "edge i runs from vertex i to vertex i + 1)"
            )
        if geometry.polygon_area(c.vertices) == 0.0:
            raise CaseError(f"{where}.vertices: the polygon has zero area")


def check_node_sets(case: Case) -> None:
    """Cut-outs and condition regions against the real nodes, before any model is built.

    Uses the same node positions ``((i + 1/2) dx, (j + 1/2) dx)`` and the same
    geometry as the lattice (:mod:`icepd.core.geometry`).
    """
    if not case.cutout and not any(bc.region is not None for bc in case.bc):
        return
    dx, g = case.dx, case.grid
    x, y = np.meshgrid((np.arange(g.nx) + 0.5) * dx, (np.arange(g.ny) + 0.5) * dx)
    tol = geometry.TOLERANCE * dx
    removed = np.zeros(x.shape, dtype=bool)
    for i, c in enumerate(case.cutout):
        inside = geometry.shape_of(c).contains(x, y, tol)
        if not inside.any():
            raise CaseError(
                f"cutout.{i}: removes no node of the plate (node centres at ((i + 1/2) dx, (j + 1/2) dx), "
                f"dx = {dx:.6g} m); for a cut of zero width use a [[precrack]]"
            )
        removed |= inside
    if removed.all():
        raise CaseError("cutout: the cut-outs remove every node of the plate")
    for i, bc in enumerate(case.bc):
        if bc.region is not None and not (geometry.region_mask(bc.region, x, y, tol) & ~removed).any():
            raise CaseError(f"bc.{i}.region: selects no node of the plate")


# --------------------------------------------------------------------------- indenters


def _unit(v) -> np.ndarray | None:
    v = np.asarray(v, dtype=float)
    n = float(np.hypot(v[0], v[1]))
    return v / n if n > 0 else None


def load_direction(spec: IndenterSpec, initial_velocity, where: str) -> np.ndarray:
    """Unit vector along which the body goes into the ice (see module docstring)."""
    for candidate in (spec.direction, spec.velocity):
        if candidate is not None and _unit(candidate) is not None:
            return _unit(candidate)
    if initial_velocity is not None and _unit(initial_velocity) is not None:
        return -_unit(initial_velocity)
    raise CaseError(
        f"{where}.direction: the body is still and solver.initial_velocity is not given, so the way "
        "it goes into the ice is unknown; give direction = [dx, dy]"
    )


def check_indenter_spec(spec: IndenterSpec, where: str, initial_velocity=None) -> None:
    """Keys each shape needs and allows; a simple polygon of >= 3 corners.  Raises :class:`CaseError`."""
    needs = {"circle": ("center", "radius"), "polygon": ("vertices",), "flat": ("center", "width")}[spec.shape]
    allowed = set(needs) | {"flat": {"depth"}}.get(spec.shape, set())
    for key in needs:
        if getattr(spec, key) is None:
            raise CaseError(f"{where}.{key}: required for shape = '{spec.shape}'")
    for key in ("center", "radius", "vertices", "width", "depth"):
        if key not in allowed and getattr(spec, key) is not None:
            raise CaseError(
                f"{where}.{key}: not used by shape = '{spec.shape}' (it takes {', '.join(sorted(allowed))})"
            )
    if spec.direction is not None and _unit(spec.direction) is None:
        raise CaseError(f"{where}.direction: must not be [0, 0]")
    if spec.shape == "polygon":
        v = spec.vertices
        if len(v) < 3:
            raise CaseError(f"{where}.vertices: a polygon needs at least 3 corners [[x, y], ...], got {len(v)}")
        for j, p in enumerate(v):
            if not (
                isinstance(p, list)
                and len(p) == 2
                and all(isinstance(a, (int, float)) and not isinstance(a, bool) and math.isfinite(a) for a in p)
            ):
                raise CaseError(f"{where}.vertices.{j}: must be a pair of finite numbers [x, y] (m), got {p!r}")
        crossing = polygon_self_intersection(v)
        if crossing is not None:
            raise CaseError(f"{where}.vertices: edges {crossing[0]} and {crossing[1]} cross; give a simple polygon")
        if polygon_area(v) == 0.0:
            raise CaseError(f"{where}.vertices: the polygon has zero area")
    load_direction(spec, initial_velocity, where)
