"""Specimen outlines (``[plate] shape``), arc regions and the Brazilian test (issue 17, item 8).

Masks and bond sets are checked against references computed here in a
different way (per node and per bond, in plain Python); the elastic disc
against Hondros' centre stress; the splitting strength against the direct
tension of the same ice (slow).
"""

from __future__ import annotations

import copy
import math
from pathlib import Path

import numpy as np
import pytest

from icepd.analysis.strength import (
    hondros_centre_stress,
    hondros_factor,
    primary_failure_load,
    splitting_strength,
    strain_at,
)
from icepd.case import CaseError, case_from_dict, load_case
from icepd.model import build_model

CASES = Path(__file__).resolve().parents[1] / "cases"
D = 0.025  # disc diameter (m)
R = D / 2
E = 9.584e9


def disc_case(n=40, shape=None, bc=None, **plate):
    """An isotropic disc specimen of n x n nodes, static with two arc platens (or ``bc``)."""
    p = {"shape": "disc", "diameter": D, "thickness": 0.01, **(shape or {}), **plate}
    return {
        "plate": p,
        "grid": {"nx": n, "ny": n},
        "material": {"model": "isotropic", "E": E},
        "solver": {"kind": "quasistatic", "kinematics": "linear", "load_steps": 1, "breaking": False},
        "bc": bc if bc is not None else platens(D / n),
    }


def arc(angle, depth, half=10.0, center=(R, R), radius=R):
    return {"arc": {"center": list(center), "radius": radius, "depth": depth, "angle": angle, "half_angle": half}}


def platens(dx, half=10.0, value=-1.0e-6):
    """The bottom arc holds u_x, u_y; the top arc moves down by ``value`` (m); arcs 2 dx deep."""
    return [
        {"name": "bottom", "type": "fixed", "components": ["x", "y"], "region": arc(-90.0, 2 * dx, half)},
        {"name": "top", "type": "displacement", "component": "y", "value": value, "region": arc(90.0, 2 * dx, half)},
    ]


def node_positions(lattice):
    """Every grid node (real and virtual) as a list of (iy, ix, x, y)."""
    x, y = lattice.coordinates
    return [(iy, ix, float(x[iy, ix]), float(y[iy, ix])) for iy in range(x.shape[0]) for ix in range(x.shape[1])]


def point_in_polygon(px, py, vertices) -> bool:
    """Crossing number, plain Python (points on an edge are not tested here)."""
    inside = False
    for i in range(len(vertices)):
        (x0, y0), (x1, y1) = vertices[i - 1], vertices[i]
        if (y0 > py) != (y1 > py) and px < x0 + (py - y0) * (x1 - x0) / (y1 - y0):
            inside = not inside
    return inside


def reference_bonds(lattice, leaves, near=None):
    """(K, NY, NX) bool, bond by bond: both ends exist and ``leaves(a, b)`` is False (asked only for
    bonds from the nodes of ``near``, (NY, NX) bool, when given)."""
    x, y = lattice.coordinates
    st, ex = lattice.stencil, lattice.exists
    ny, nx = lattice.shape
    out = np.zeros((st.size, ny, nx), dtype=bool)
    for iy, ix in zip(*np.nonzero(ex)):
        for k in range(st.size):
            jy, jx = iy + st.dj[k], ix + st.di[k]
            if 0 <= jy < ny and 0 <= jx < nx and ex[jy, jx]:
                ask = near is None or near[iy, ix]
                out[k, iy, ix] = not (ask and leaves((x[iy, ix], y[iy, ix]), (x[jy, jx], y[jy, jx])))
    return out


# --------------------------------------------------------------------------- masks and bonds


def test_disc_mask_nodes_within_a_cell_of_the_circle_and_no_bond_cut_between_nodes():
    """Exactly the nodes in the closed disc exist (none outside, none inside missing); their count
    lies between the areas of the discs R -+ dx/sqrt(2) over dx^2 (1976 nodes for pi R^2 / dx^2 =
    1963.5 at 50 x 50); a disc is convex, so every bond between two of its nodes stays."""
    model = build_model(case_from_dict(disc_case(50)))
    lat = model.lattice
    dx = lat.dx
    for iy, ix, x, y in node_positions(lat):
        assert lat.exists[iy, ix] == (math.hypot(x - R, y - R) <= R), (x, y)
    n = int(lat.exists.sum())
    band = dx / math.sqrt(2)
    assert math.pi * (R - band) ** 2 / dx**2 < n < math.pi * (R + band) ** 2 / dx**2, n
    assert np.array_equal(lat.bond_exists, reference_bonds(lat, lambda a, b: False))


def test_ring_removes_the_hole_and_cuts_the_bonds_across_it():
    """Ring: nodes with r_in <= r <= R exist; a bond is cut when its segment passes closer than r_in
    to the centre (distance to the segment computed here by projection).  A small hole (1.2 dx at
    the cell corner in the middle: 4 nodes gone) so that bonds between existing nodes cross it."""
    r_in = 1.2 * D / 40

    def seg_distance(a, b):
        vx, vy = b[0] - a[0], b[1] - a[1]
        t = min(1.0, max(0.0, ((R - a[0]) * vx + (R - a[1]) * vy) / (vx * vx + vy * vy)))
        return math.hypot(a[0] + t * vx - R, a[1] + t * vy - R)

    model = build_model(case_from_dict(disc_case(40, {"shape": "ring", "inner_diameter": 2 * r_in})))
    lat = model.lattice
    for iy, ix, x, y in node_positions(lat):
        assert lat.exists[iy, ix] == (r_in <= math.hypot(x - R, y - R) <= R), (x, y)
    ref = reference_bonds(lat, lambda a, b: seg_distance(a, b) < r_in * (1 - 1e-12))
    assert ref.sum() < reference_bonds(lat, lambda a, b: False).sum()  # some bonds do cross the hole
    assert np.array_equal(lat.bond_exists, ref)


# a dog-bone (m) with square shoulders: grips 20 mm wide at both ends (on the edges x = 0 and
# x = 60 mm), a 9.6 mm gauge; its re-entrant corners cut the bonds that pass round them
DOG_BONE = [[0, 0], [0.0152, 0], [0.0152, 0.0052], [0.0448, 0.0052], [0.0448, 0], [0.06, 0], [0.06, 0.02],
            [0.0448, 0.02], [0.0448, 0.0148], [0.0152, 0.0148], [0.0152, 0.02], [0, 0.02]]  # fmt: skip


def dog_bone_case(n=60):
    return {
        "plate": {"shape": "polygon", "outline": DOG_BONE, "thickness": 0.01},
        "grid": {"nx": n, "ny": n // 3},
        "material": {"model": "isotropic", "E": E},
        "solver": {"kind": "quasistatic", "kinematics": "linear", "load_steps": 1, "breaking": False},
        "bc": [
            {"name": "left", "type": "fixed", "edge": "left", "components": ["x"]},
            {"name": "pin", "type": "pin", "at": [0.0, 0.01], "components": ["y"]},
            {"name": "right", "type": "displacement", "edge": "right", "component": "x", "value": 1.0e-6},
        ],
    }


def test_dog_bone_polygon_mask_bonds_and_virtual_layers():
    """A concave outline: the real nodes inside exist (plain crossing number); a bond between two of
    them whose segment leaves the polygon near a shoulder is cut (reference: 1001 points along the
    segment, one outside and off the outline); the virtual layers continue the grips straight out."""
    case = case_from_dict(dog_bone_case(30))
    assert (case.plate.lx, case.plate.ly) == (0.06, 0.02)  # derived from the outline
    lat = build_model(case).lattice
    poly = [tuple(p) for p in DOG_BONE]
    for iy, ix, x, y in node_positions(lat):
        if 0 < x < 0.06 and 0 < y < 0.02:  # the real plate's nodes (none lies on an edge of the outline)
            assert lat.exists[iy, ix] == point_in_polygon(x, y, poly), (x, y)
    s = np.linspace(0.0, 1.0, 1001)
    edges = [(poly[i - 1], poly[i]) for i in range(len(poly))]

    def outline_distance(px, py):
        out = np.full(np.shape(px), np.inf)
        for (x0, y0), (x1, y1) in edges:
            t = np.clip(((px - x0) * (x1 - x0) + (py - y0) * (y1 - y0)) / ((x1 - x0) ** 2 + (y1 - y0) ** 2), 0, 1)
            out = np.minimum(out, np.hypot(px - x0 - t * (x1 - x0), py - y0 - t * (y1 - y0)))
        return out

    def leaves(a, b):
        px, py = a[0] + s * (b[0] - a[0]), a[1] + s * (b[1] - a[1])
        inside = np.zeros(s.shape, dtype=bool)
        for (x0, y0), (x1, y1) in edges:  # crossing number over the sample points
            if y0 != y1:
                inside ^= ((y0 > py) != (y1 > py)) & (px < x0 + (py - y0) * (x1 - x0) / (y1 - y0))
        on_outline = outline_distance(px, py) <= 1e-9 * lat.dx  # a bond through a corner only touches it
        in_box = (px > 0) & (px < 0.06) & (py > 0) & (py < 0.02)
        return bool(np.any(in_box & ~inside & ~on_outline))

    # a bond that leaves the outline crosses it, so both its ends lie within a horizon of it
    near = outline_distance(*lat.coordinates) <= lat.stencil.horizon
    ref = reference_bonds(lat, leaves, near)
    assert ref.sum() < reference_bonds(lat, lambda a, b: False).sum()  # the shoulders cut some bonds
    assert np.array_equal(lat.bond_exists, ref)
    layers = lat.layer_mask("left")[:, : lat.offset_x]
    grip = lat.real[:, lat.offset_x]  # the rows where the outermost real column exists: the grip
    assert grip.sum() == 10 and np.array_equal(layers, np.repeat(grip[:, None], lat.offset_x, axis=1))


def test_dog_bone_is_stiffer_than_its_gauge_and_softer_than_the_rectangle():
    """An elastic pull of the dog-bone: its stiffness lies between that of the gauge section
    alone (9.6 mm wide over 60 mm) and that of the full 20 mm rectangle (E w t / L, plane stress)."""
    from icepd.driver.runner import run

    k = run(case_from_dict(dog_bone_case())).summary["initial_stiffness"]
    gauge, full = E * 0.0096 * 0.01 / 0.06, E * 0.02 * 0.01 / 0.06
    assert gauge < abs(k) < full, (k, gauge, full)


# --------------------------------------------------------------------------- arc regions


def test_arc_region_selects_the_rim_nodes_in_its_angular_window():
    """The arc's nodes: reference by angle and radius per node, plain Python."""
    depth, half = 1.0e-3, 12.0
    model = build_model(case_from_dict(disc_case(50, bc=platens(D / 50, half)[:1] + [platens(D / 50)[1]])))
    lat = model.lattice
    bottom = model.loads.condition("bottom").mask
    for iy, ix, x, y in node_positions(lat):
        r = math.hypot(x - R, y - R)
        off = abs(math.degrees(math.atan2(y - R, x - R)) + 90.0)
        expect = bool(lat.real[iy, ix]) and R - depth <= r <= R and off <= half
        assert bottom[iy, ix] == expect, (x, y)
    assert 10 <= bottom.sum() <= 30, bottom.sum()


# --------------------------------------------------------------------------- bad input


@pytest.mark.parametrize(
    "plate, key",
    [
        ({"diameter": 0.03, "lx": D, "ly": D}, "plate.diameter"),  # larger than the plate
        ({"center": [0.01, R]}, "plate.diameter"),  # off-centre: sticks out of the grid
        ({"shape": "ring", "inner_diameter": D}, "plate.inner_diameter"),  # inner >= outer
        ({"shape": "ring"}, "plate.inner_diameter"),  # missing
        ({"shape": "ring", "inner_diameter": 1.0e-4}, "plate.inner_diameter"),  # a hole between the nodes
        ({"outline": [[0, 0], [1, 0], [1, 1]]}, "plate.outline"),  # not a key of the disc
        ({"shape": "polygon", "diameter": None, "outline": [[0, 0], [D, D], [D, 0], [0, D]]}, "plate.outline"),
        ({"shape": "polygon", "diameter": None, "outline": [[0, 0], [D / 2, 0], [D, 0]]}, "plate.outline"),
        ({"shape": "polygon", "diameter": None, "outline": [[0, 0], [D, 0]]}, "plate.outline"),
        ({"shape": "polygon", "diameter": None, "outline": [[-0.001, 0], [D, 0], [D, D]]}, "plate.outline"),
        ({"shape": "polygon", "diameter": None, "outline": [[0, 0], [D, 0], [D, "x"]]}, "plate.outline.2"),
        ({"shape": "rectangle", "diameter": None}, "plate.lx"),
        ({"shape": "rectangle", "lx": D, "ly": D}, "plate.diameter"),  # diameter not a rectangle key
        ({"shape": "ellipse"}, "plate.shape"),
    ],
)
def test_bad_plate_shape_names_the_key(plate, key):
    data = disc_case(40)
    data["plate"].update(plate)
    data["plate"] = {k: v for k, v in data["plate"].items() if v is not None}
    with pytest.raises(CaseError) as err:
        case_from_dict(data)
    assert str(err.value).startswith(key + ":"), str(err.value)


@pytest.mark.parametrize(
    "change, key",
    [
        (lambda a: a.update(depth=0.02), "bc.0.region.arc.depth"),  # deeper than the radius
        (lambda a: a.pop("half_angle"), "bc.0.region.arc.half_angle"),
        (lambda a: a.update(half_angle=0), "bc.0.region.arc.half_angle"),
        (lambda a: a.update(center=[0.0]), "bc.0.region.arc.center"),
        (lambda a: a.update(width=1.0), "bc.0.region.arc.width"),
        (lambda a: a.update(radius=-1.0), "bc.0.region.arc.radius"),
    ],
)
def test_bad_arc_names_the_key(change, key):
    data = disc_case(40)
    change(data["bc"][0]["region"]["arc"])
    with pytest.raises(CaseError) as err:
        case_from_dict(data)
    assert str(err.value).startswith(key + ":"), str(err.value)


def test_bad_brazilian_strength_names_the_key():
    data = disc_case(40)
    data["strength"] = {"measure": "tension", "half_angle": 10.0}
    with pytest.raises(CaseError, match=r"^strength.half_angle: only for measure = 'brazilian'"):
        case_from_dict(data)
    data = copy.deepcopy(data)
    data["plate"] = {"shape": "ring", "diameter": D, "inner_diameter": 0.005, "thickness": 0.01}
    data["strength"] = {"measure": "brazilian"}
    with pytest.raises(CaseError, match=r"^strength.diameter: required"):
        case_from_dict(data)


def test_cli_exits_2_on_an_oversized_disc(tmp_path, capsys):
    import tomli_w

    from icepd.cli import main

    data = disc_case(40, lx=0.02, ly=0.02)
    path = tmp_path / "bad.toml"
    path.write_text(tomli_w.dumps(data))
    assert main(["run", str(path), "--out", str(tmp_path / "run"), "--quiet"]) == 2
    assert "plate.diameter: the disc of diameter 0.025 m" in capsys.readouterr().err
    assert list(tmp_path.iterdir()) == [path]


def test_fem_validation_refuses_a_shaped_plate():
    from icepd.studies.validate import check_case

    data = disc_case(40, bc=[{"type": "fixed", "edge": "bottom", "components": ["x", "y"]}])
    data["bc"].append({"type": "traction", "edge": "top", "component": "y", "value": 1.0e6})
    data["solver"] = {"kind": "static", "kinematics": "linear"}
    with pytest.raises(CaseError, match=r"^plate.shape: validation against FEM solves the full rectangle"):
        check_case(case_from_dict(data))


def test_resolved_disc_case_round_trips():
    case = case_from_dict(disc_case(40))
    again = case_from_dict(case.to_dict())
    assert again.plate == case.plate and (case.plate.lx, case.plate.ly, case.plate.center) == (D, D, [R, R])


# --------------------------------------------------------------------------- Brazilian: formulas and the elastic disc


def test_hondros_factor_is_the_integral_of_the_point_load_solution_over_the_arc():
    """Superpose diametral point-load pairs at angle theta over the arc (each gives 2 dP / (pi D t)
    across and -6 dP / (pi D t) along its line at the centre; dP = p R t dtheta) by the trapezoid
    rule, and divide by 2 P / (pi D t) with the resultant P = p D t sin alpha."""
    for half in (5.0, 10.0, 15.0, 30.0):
        a = math.radians(half)
        th = np.linspace(-a, a, 20001)
        sxx = np.trapezoid(2 * np.cos(th) ** 2 - 6 * np.sin(th) ** 2, th) * 0.5 / math.pi  # x p
        syy = np.trapezoid(2 * np.sin(th) ** 2 - 6 * np.cos(th) ** 2, th) * 0.5 / math.pi
        ref = 2.0 * math.sin(a) / math.pi  # 2 P / (pi D t) / p
        assert hondros_factor(half) == pytest.approx(sxx / ref, rel=1e-8)
        assert hondros_centre_stress(1.0, D, 0.01, half)[1] / splitting_strength(1.0, D, 0.01) == pytest.approx(
            syy / ref, rel=1e-8
        )
    assert hondros_factor(10.0) == pytest.approx(0.9645, abs=1e-4)


def test_primary_failure_load_is_the_highest_force_up_to_the_first_unstable_step():
    history = {
        "step": [1, 2, 3, 4],
        "unstable": [0, 0, 1, 0],
        "path_force": [0.0, -5.0, -8.0, -7.0, -3.0, -4.0, -12.0],
        "path_step": [0, 1, 2, 3, 3, 4, 4],
    }
    assert primary_failure_load(history, -12.0) == (8.0, 3)
    assert primary_failure_load({**history, "unstable": [0, 0, 0, 0]}, -12.0) == (12.0, None)


def test_elastic_disc_centre_stress_matches_hondros():
    """Elastic disc (40 x 40 nodes, isotropic, nu = 1/3), platens over arcs of +-10 degrees: the
    strain fitted to the nodes within 1.6 dx of the centre against Hondros' centre stresses for the
    measured force.  Measured: eps_xx 1.1%, sigma_xx 1.5%, sigma_yy 0.7% above Hondros at 40 x 40;
    0.7-1.0% below at 60 x 60, 1.4% below at 80 x 80 (a rigid platen is not a uniform pressure).
    Bound: 3%."""
    from icepd.driver.runner import run

    case = case_from_dict(disc_case(40))
    result = run(case)
    force = result.summary["peak_force"]
    eps = strain_at(result.x, result.u, (R, R), 1.6 * case.dx)
    nu = 1.0 / 3.0
    sxx = E / (1 - nu**2) * (eps[0, 0] + nu * eps[1, 1])
    syy = E / (1 - nu**2) * (eps[1, 1] + nu * eps[0, 0])
    hx, hy = hondros_centre_stress(force, D, 0.01, 10.0)
    assert sxx > 0 > syy  # tension across the loaded diameter, compression along it
    assert abs(sxx / hx - 1) < 0.03, (sxx, hx)
    assert abs(syy / hy - 1) < 0.03, (syy, hy)
    assert abs(eps[0, 0] / ((hx - nu * hy) / E) - 1) < 0.03


# --------------------------------------------------------------------------- the Brazilian case


def test_brazilian_case_splits_along_the_loaded_diameter():
    """cases/brazilian_disc.toml at 30 x 30 nodes (delta = 2.5 mm): the disc splits in an unstable
    step, the damage lies along the vertical diameter (mean |x - R| of the damaged nodes under R / 4),
    and the splitting strength 2 P / (pi D t) is taken at that load.  A bond-based body fails at a
    bond stretch: with sigma_yy = -3 sigma_xx at the centre the horizontal strain is (1 + 3 nu)
    sigma_xx / E = 2 sigma_xx / E, so the disc splits near sigma_xx = E s0 / 2 (measured
    0.88 E s0 / 2 here, 0.84 at 50 x 50, the shipped case); bound [0.6, 1.1]."""
    from icepd.driver.runner import run
    from icepd.model.build import interior_critical_stretch

    case = load_case(CASES / "brazilian_disc.toml", ["grid.nx=30", "grid.ny=30"])
    result = run(case)
    s = result.summary
    assert s["failure_load_step"] is not None and s["complete_failure"]
    assert s["strength"] == pytest.approx(splitting_strength(s["failure_load"], D, 0.01), rel=1e-12)
    assert s["strength_hondros"] == pytest.approx(hondros_factor(10.0) * s["strength"], rel=1e-12)
    damaged = result.damage > 0.3
    assert np.mean(np.abs(result.x[damaged, 0] - R)) < R / 4
    s0 = interior_critical_stretch(case)
    assert 0.6 < s["strength"] / (E * s0 / 2) < 1.1, s["strength"] / (E * s0 / 2)


@pytest.mark.slow
def test_brazilian_against_direct_tension_of_the_same_ice():
    """The shipped Brazilian disc against cases/tension_polycrystal.toml (same ice, dx = 0.5 mm):
    measured 2.02 MPa against 4.25 MPa, ratio 0.48, the 1 / (1 + 3 nu) = 0.5 of a stretch
    criterion (docs/strength.md); bound [0.4, 0.6]."""
    from icepd.driver.runner import run

    brazilian = run(load_case(CASES / "brazilian_disc.toml")).summary["strength"]
    tension = run(load_case(CASES / "tension_polycrystal.toml")).summary["strength"]
    assert 0.4 < brazilian / tension < 0.6, (brazilian, tension)
