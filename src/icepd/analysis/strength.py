"""Strength measures of a test specimen from its peak force: tension and three-point bending."""

from __future__ import annotations


def strength_of(case, peak_force: float | None, control_axis: int | None) -> dict:
    """The case's strength measure from the peak force (N): ``{"strength": Pa, ...}``.

    ``tension``: peak force over the ligament area ``ligament x thickness``
    (ligament default: the plate's width across the load direction);
    ``three_point_bending``: sigma_f = 3 F L / (2 b h^2) with the span L,
    thickness b and depth h (default ``plate.ly``).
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
    return out
