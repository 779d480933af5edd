"""Validation: a raw dict (as read from TOML) in, a frozen :class:`~icepd.case.schema.Case` out.

Every key is checked before any work starts: unknown keys, missing keys,
wrong types and impossible values raise :class:`~icepd.case.schema.CaseError`
with a message that names the key (``grid.nx``) and says what is allowed.
Single values are checked from the schema's field metadata (:func:`_build`);
rules across keys are the ``_check_*`` functions, with the shape and
indenter rules in :mod:`icepd.case.shapes` and the points and regions
against the plate's nodes (pins, regions, no-fail boxes, pre-crack ends,
grain seeds) in :mod:`icepd.case.geometry_checks`.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path
from typing import Any

from icepd.case.bond_law import check_bond_law
from icepd.case.schema import (
    ARRAYS,
    BC_UNITS,
    COMPONENTS,
    EDGES,
    NUM,
    TABLES,
    TOP_SCALARS,
    BCSpec,
    Case,
    CaseError,
    GrainsSpec,
    MaterialSpec,
    _point,
)


def _type_name(kind) -> str:
    kinds = kind if isinstance(kind, tuple) else (kind,)
    names = {int: "integer", float: "number", str: "string", bool: "true/false", list: "array", dict: "table"}
    return " or ".join(dict.fromkeys(names.get(k, k.__name__) for k in kinds))


def _build(cls, data: Any, where: str):
    if not isinstance(data, dict):
        raise CaseError(f"{where}: expected a table, got {type(data).__name__}")
    fields = {f.name: f for f in dataclasses.fields(cls)}
    unknown = sorted(set(data) - set(fields))
    if unknown:
        raise CaseError(
            f"{where}.{unknown[0]}: unknown key; allowed keys in [{where.split('.')[0]}] are "
            + ", ".join(sorted(fields))
        )
    values = {}
    for name, f in fields.items():
        key = f"{where}.{name}"
        if name not in data:
            if f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING:
                raise CaseError(
                    f"{key}: missing required key ({f.metadata.get('doc') or _type_name(f.metadata['kind'])})"
                )
            continue
        v = data[name]
        kind = f.metadata["kind"]
        kinds = kind if isinstance(kind, tuple) else (kind,)
        is_bool = isinstance(v, bool)
        if (
            (is_bool and bool not in kinds)
            or (not is_bool and not isinstance(v, kinds))
            or (bool in kinds and not is_bool and kinds == (bool,))
        ):
            raise CaseError(f"{key}: expected {_type_name(kind)}, got {v!r}")
        if isinstance(v, float) and not math.isfinite(v):
            raise CaseError(f"{key}: must be finite, got {v!r}")
        if f.metadata["allowed"] is not None and v not in f.metadata["allowed"]:
            allowed = ", ".join(repr(a) for a in f.metadata["allowed"])
            raise CaseError(f"{key}: {v!r} is not allowed; choose one of {allowed}")
        if f.metadata["check"] is not None:
            ok, why = f.metadata["check"](v)
            if not ok:
                raise CaseError(f"{key}: {why}, got {v!r}")
        if kinds == NUM and not is_bool:
            v = float(v)
        values[name] = v
    return cls(**values)


def case_from_dict(data: dict, source: str | None = None) -> Case:
    """Validate a raw dict (as read from TOML) into a :class:`Case`."""
    if not isinstance(data, dict):
        raise CaseError("case: expected a table at the top level")
    unknown = sorted(set(data) - set(TABLES) - set(ARRAYS) - TOP_SCALARS)
    if unknown:
        allowed = ", ".join(sorted(set(TABLES) | set(ARRAYS) | TOP_SCALARS))
        raise CaseError(f"{unknown[0]}: unknown top-level key; allowed are {allowed}")
    for required in ("plate", "grid", "solver"):
        if required not in data:
            raise CaseError(f"{required}: missing required table [{required}]")
    parts: dict[str, Any] = {}
    for name, cls in TABLES.items():
        if name in data:
            parts[name] = _build(cls, data[name], name)
    parts.setdefault("material", MaterialSpec())
    from icepd.case.shapes import resolve_plate

    parts["plate"] = resolve_plate(parts["plate"])
    from icepd.case.sheet import resolve_sheet

    parts = resolve_sheet(parts)  # an unramped driven sheet starts at its speed
    for name, cls in ARRAYS.items():
        items = data.get(name, [])
        if not isinstance(items, list):
            raise CaseError(f"{name}: expected an array of tables ([[{name}]]), got {type(items).__name__}")
        parts[name] = tuple(_build(cls, item, f"{name}.{i}") for i, item in enumerate(items))
    for key in TOP_SCALARS:
        if key in data and not isinstance(data[key], str):
            raise CaseError(f"{key}: expected a string, got {data[key]!r}")
    name = data.get("name") or (Path(source).stem if source else "case")
    case = Case(name=name, description=data.get("description", ""), source=source, **parts)
    _check_consistency(case)
    return case


def _check_consistency(case: Case) -> None:
    """Cross-key rules that a single field cannot check."""
    g, p, s, m = case.grid, case.plate, case.solver, case.material
    dy = p.ly / g.ny
    if abs(dy - case.dx) > 1e-6 * case.dx:
        raise CaseError(
            f"grid.ny: the grid must be square (plate.lx/grid.nx = {case.dx:.6g} m but "
            f"plate.ly/grid.ny = {dy:.6g} m); choose grid.ny = {p.ly / case.dx:.6g}"
        )
    if g.horizon is not None and g.horizon_factor is not None:
        raise CaseError("grid.horizon: give either grid.horizon (m) or grid.horizon_factor, not both")
    if case.horizon < case.dx * (1 - 1e-9):
        raise CaseError(f"grid.horizon: horizon {case.horizon:.4g} m is smaller than the grid spacing {case.dx:.4g} m")
    if case.horizon > 8.0 * case.dx:
        raise CaseError(f"grid.horizon: horizon {case.horizon / case.dx:.3g} dx is larger than allowed (at most 8 dx)")
    if s.kind == "dynamic":
        for key in ("dt", "steps"):
            if getattr(s, key) is None:
                raise CaseError(f"solver.{key}: required for solver.kind = 'dynamic'")
    if s.kind == "quasistatic" or case.strength is not None:
        _check_quasistatic(case)
    if s.kind == "static" and (s.checkpoint_every or s.checkpoint_seconds):
        key = "checkpoint_every" if s.checkpoint_every else "checkpoint_seconds"
        raise CaseError(
            f"solver.{key}: checkpoints are written by dynamic and quasi-static runs only "
            "(solver.kind = 'dynamic' or 'quasistatic'); a static run has none"
        )
    if s.kind == "static" and s.precision == "float32" and s.tolerance < 1e-5:
        raise CaseError(
            f"solver.tolerance: {s.tolerance:g} is below what float32 ADR reaches (its residual "
            "stalls near 3e-6); use solver.tolerance >= 1e-5 or solver.precision = 'float64'"
        )
    if s.kind == "static" and not any(
        bc.type in ("traction", "force") or (bc.type == "displacement" and bc.value) for bc in case.bc
    ):
        raise CaseError(
            "bc: solver.kind = 'static' needs a load: add a [[bc]] with type = 'traction' or 'force', "
            "or type = 'displacement' with a non-zero value"
        )
    if m.model == "ice":
        if case.grains is None:
            raise CaseError("grains: material.model = 'ice' needs a [grains] table")
        if m.crystal == "paper":
            q12 = m.q12 if m.q12 is not None else m.q22 / 3.0
            if m.q11 < m.q22:
                raise CaseError("material.q11: must be >= material.q22 (Q11 is the stiffness along the c-axis)")
            if m.q12 is not None and not math.isclose(q12, m.q22 / 3.0, rel_tol=1e-9):
                raise CaseError(
                    "material.q12: the two-family bond model represents only Q12 = Q66 = Q22/3; "
                    f"omit it or set {m.q22 / 3.0:.6g} (or use material.crystal = 'fitted')"
                )
            if m.q66 is not None:
                raise CaseError(
                    "material.q66: the paper law represents only Q66 = Q12 = Q22/3; "
                    "omit it or use material.crystal = 'fitted'"
                )
        else:
            _check_fitted_q(m)
        _check_grains(case.grains)
    elif case.grains is not None:
        raise CaseError("grains: a [grains] table needs material.model = 'ice'")
    check_bond_law(case)
    if case.grains is not None and case.grains.flaw_count and case.grains.flaw_fraction:
        raise CaseError("grains.flaw_count: give grains.flaw_count or grains.flaw_fraction, not both")
    for i, bc in enumerate(case.bc):
        _check_bc(bc, f"bc.{i}", s.kind)
    _check_bc_names(case.bc)
    _check_edge_layers(case.bc)
    edges = [
        (bc.edge, c)
        for bc in case.bc
        if bc.edge is not None and bc.type in ("fixed", "velocity", "displacement")
        for c in (bc.components if bc.type == "fixed" else [bc.component])
    ]
    if len(edges) != len(set(edges)):
        raise CaseError("bc: two boundary conditions prescribe the same component on the same edge")
    from icepd.case.shapes import check_cutout, check_node_sets

    for i, c in enumerate(case.cutout):
        check_cutout(c, f"cutout.{i}")
    check_node_sets(case)
    from icepd.case.sheet import check_sheet

    check_sheet(case)
    _check_indenters(case)
    from icepd.case.geometry_checks import check_geometry

    check_geometry(case)


def _check_quasistatic(case: Case) -> None:
    """solver.kind = 'quasistatic' and the [strength] table."""
    s = case.solver
    if s.kind != "quasistatic":
        raise CaseError("strength: a [strength] table needs solver.kind = 'quasistatic'")
    if s.kinematics != "linear":
        raise CaseError(
            "solver.kinematics: quasi-static runs use linear bonds (the sequentially linear solution "
            "is exact for them); set solver.kinematics = 'linear'"
        )
    if s.precision != "float64":
        raise CaseError(
            "solver.precision: quasi-static runs solve in float64 (sparse factorisation); "
            "omit solver.precision or set 'float64'"
        )
    for i, bc in enumerate(case.bc):
        if bc.type == "velocity":
            raise CaseError(
                f"bc.{i}.type: 'velocity' is not supported in quasi-static runs (no time); "
                "use type = 'displacement' with the final displacement (m)"
            )
    if not any(bc.type == "displacement" and bc.value for bc in case.bc):
        raise CaseError(
            "bc: quasi-static runs are displacement-controlled: add a [[bc]] type = 'displacement' "
            "with a non-zero value (the final displacement, m)"
        )
    st = case.strength
    if st is not None and st.measure == "three_point_bending" and st.span is None:
        raise CaseError("strength.span: required for measure = 'three_point_bending' (support span, m)")
    if st is not None and st.measure != "tension" and st.ligament is not None:
        raise CaseError(f"strength.ligament: only for measure = 'tension' (got measure = '{st.measure}')")
    if st is not None and st.measure != "three_point_bending" and (st.span is not None or st.depth is not None):
        key = "span" if st.span is not None else "depth"
        raise CaseError(f"strength.{key}: only for measure = 'three_point_bending' (got measure = '{st.measure}')")
    if st is not None:
        from icepd.case.shapes import check_brazilian

        check_brazilian(case)


def _check_indenters(case: Case) -> None:
    """Rigid indenters and contact (the checks that need the lattice are in :mod:`icepd.model.contact`)."""
    from icepd.case.shapes import check_indenter_spec, check_structure_spec

    if case.solver.initial_velocity is not None and case.solver.kind != "dynamic":
        raise CaseError("solver.initial_velocity: only for solver.kind = 'dynamic'")
    self_contact = case.contact is not None and case.contact.self_contact
    if case.contact is not None and not case.indenter and not self_contact:
        raise CaseError("contact: a [contact] table needs at least one [[indenter]] (or contact.self_contact = true)")
    if (case.indenter or self_contact) and case.solver.kind != "dynamic":
        raise CaseError("indenter: rigid indenters and contact need solver.kind = 'dynamic'")
    if case.contact is not None and case.contact.self_distance is not None and not self_contact:
        raise CaseError("contact.self_distance: only with contact.self_contact = true")
    if case.contact is not None and case.contact.clear_damage is not None and case.breaking is False:
        raise CaseError("contact.clear_damage: nothing is crushed with solver.breaking = false; remove one")
    for i, spec in enumerate(case.indenter):
        check_indenter_spec(spec, f"indenter.{i}", case.solver.initial_velocity)
        check_structure_spec(spec, f"indenter.{i}")


def _check_fitted_q(m: MaterialSpec) -> None:
    """crystal = 'fitted': the given Q and its nearest Cauchy tensor must be positive definite."""
    from icepd.core.material import gammon_q

    _, _, g12, g66 = gammon_q()
    q12 = m.q12 if m.q12 is not None else g12
    q66 = m.q66 if m.q66 is not None else g66
    if m.q11 * m.q22 <= q12 * q12:
        raise CaseError(f"material.q12: Q11 Q22 - Q12^2 must be > 0 (positive definite Q), got Q12 = {q12:.6g}")
    q = (q12 + 2.0 * q66) / 3.0
    if m.q11 * m.q22 <= q * q:
        raise CaseError(
            f"material.q66: the nearest Cauchy tensor (Q12 = Q66 = (Q12 + 2 Q66)/3 = {q:.6g}) "
            "must be positive definite: Q11 Q22 > ((Q12 + 2 Q66)/3)^2"
        )


def _check_bc(bc: BCSpec, where: str, solver_kind: str) -> None:
    if bc.type == "pin":
        for key in ("edge", "region"):
            if getattr(bc, key) is not None:
                raise CaseError(f"{where}.{key}: not for type = 'pin' (it pins the real node nearest to 'at')")
    elif bc.type == "traction":
        if bc.region is not None:
            raise CaseError(
                f"{where}.region: type = 'traction' acts on an edge; for a region use type = 'force' "
                "(a total force in N)"
            )
        if bc.edge is None:
            raise CaseError(f"{where}.edge: required for type = 'traction'; one of {', '.join(EDGES)}")
    elif (bc.edge is None) == (bc.region is None):
        raise CaseError(
            f"{where}: give exactly one of {where}.edge ({', '.join(EDGES)}) or {where}.region "
            f"({{box = [xmin, xmax, ymin, ymax]}} or {{disc = [x, y, r]}}) for type = '{bc.type}'"
        )
    if bc.region is not None:
        from icepd.case.shapes import check_region

        check_region(bc.region, f"{where}.region")
    if bc.type in BC_UNITS:
        if bc.component is None:
            raise CaseError(f"{where}.component: required for type = '{bc.type}'; 'x' or 'y'")
        if bc.value is None:
            raise CaseError(f"{where}.value: required for type = '{bc.type}' ({BC_UNITS[bc.type]})")
    if bc.type == "displacement" and solver_kind == "dynamic":
        raise CaseError(
            f"{where}.type: 'displacement' is not supported by solver.kind = 'dynamic'; "
            "use type = 'velocity' (with a ramp) to move nodes in a dynamic run"
        )
    if bc.layers is not None and (bc.type not in ("fixed", "velocity", "displacement") or bc.edge is None):
        raise CaseError(
            f"{where}.layers: only for type = 'fixed', 'velocity' or 'displacement' on an edge "
            f"(true: the virtual layers outside it, false: its outermost real row), not for "
            f"type = '{bc.type}'" + (" on a region" if bc.region is not None else "")
        )
    if bc.no_fail is not None and bc.type == "pin":
        raise CaseError(f"{where}.no_fail: not for type = 'pin'")
    if bc.name is not None and not bc.name.strip():
        raise CaseError(f"{where}.name: must be a non-empty string")
    if bc.type in ("fixed", "pin"):
        if not bc.components or any(c not in COMPONENTS for c in bc.components):
            raise CaseError(f"{where}.components: must be a non-empty list of 'x' and/or 'y', got {bc.components!r}")
    if bc.type == "pin" and bc.at is None:
        raise CaseError(f"{where}.at: required for type = 'pin' (point [x, y] in m)")
    if bc.ramp is not None:
        if bc.type != "velocity":
            raise CaseError(f"{where}.ramp: only for type = 'velocity' (got type = '{bc.type}')")
        if not (math.isfinite(bc.ramp) and bc.ramp >= 0):
            raise CaseError(f"{where}.ramp: must be a finite time >= 0 (s), got {bc.ramp!r}")


def _check_edge_layers(bcs) -> None:
    """The kinematic conditions on one edge all act on its virtual layers or all on its outermost real
    row (``layers``): an edge has layers or not."""
    first: dict[str, tuple[int, bool]] = {}
    for i, bc in enumerate(bcs):
        if bc.type not in ("fixed", "velocity", "displacement") or bc.edge is None:
            continue
        on = bc.layers is not False
        j, other = first.setdefault(bc.edge, (i, on))
        if other != on:
            raise CaseError(
                f"bc.{i}.layers: {str(on).lower()} here but {str(other).lower()} for bc.{j} on the same "
                f"{bc.edge} edge; the conditions on one edge act all on its virtual layers (true, the "
                "default) or all on its outermost real row (false)"
            )


def _check_bc_names(bcs) -> None:
    names = [bc.name or f"bc.{i}" for i, bc in enumerate(bcs)]
    for i, name in enumerate(names):
        if name in names[:i]:
            raise CaseError(
                f"bc.{i}.name: {name!r} is already the name of bc.{names.index(name)}; names must be unique"
            )


def _check_grains(g: GrainsSpec) -> None:
    sources = [k for k in ("count", "mean_size", "seeds", "file") if getattr(g, k) is not None]
    if len(sources) != 1:
        raise CaseError(
            "grains: give exactly one of grains.count, grains.mean_size, grains.seeds or grains.file"
            + (f" (got {', '.join(sources)})" if sources else "")
        )
    if g.seeds is not None:
        for i, s in enumerate(g.seeds):
            if not isinstance(s, list) or not _point(s)[0]:
                raise CaseError(f"grains.seeds.{i}: must be a pair of finite numbers [x, y] (m)")
    if isinstance(g.theta_deg, list):
        if not all(isinstance(t, NUM) and not isinstance(t, bool) and math.isfinite(t) for t in g.theta_deg):
            raise CaseError(
                f"grains.theta_deg: must be a number or a list of finite numbers (degrees), got {g.theta_deg}"
            )
        n = len(g.seeds) if g.seeds is not None else g.count
        if n is not None and len(g.theta_deg) != n:
            raise CaseError(f"grains.theta_deg: {len(g.theta_deg)} angles given for {n} grains")
    if g.seeds is not None and g.theta_deg is None:
        pass  # random orientations for the given seeds
