"""Cut-outs (shapes) and boundary conditions on regions (issue 9, parts 1-2).

Every mask and bond set is checked against a reference computed here in a
different way: per node and per bond, in plain Python.
"""

from __future__ import annotations

import copy
import math

import numpy as np
import pytest

from icepd.case import CaseError, case_from_dict
from icepd.core.geometry import Circle, Polygon, polygon_self_intersection, rectangle
from icepd.model import build_model
from icepd.model.bonds import damage, neighbour_values
from icepd.model.lattice import make_lattice

L = 1.0e-3  # plate side (m)
N = 30  # nodes a side
DX = L / N

BASE = {
    "plate": {"lx": L, "ly": L, "thickness": 1.0e-3},
    "grid": {"nx": N, "ny": N},
    "material": {"model": "isotropic"},
    "solver": {"kind": "static", "kinematics": "linear", "tolerance": 1e-9},
    "bc": [
        {"type": "fixed", "edge": "bottom", "components": ["x", "y"]},
        {"type": "traction", "edge": "top", "component": "y", "value": 1.0e6},
    ],
}


def case_with(**parts):
    data = copy.deepcopy(BASE)
    data.update(copy.deepcopy(parts))
    return case_from_dict(data)


def lattice_with(shapes, n=N, layers=None):
    dx = L / n
    return make_lattice(L, L, n, n, 3.015 * dx, 1.0e-3, layers or {}, True, cutouts=shapes)


# --------------------------------------------------------------------------- references (plain Python)


def inward_sign(vertices):
    """+1 for a counter-clockwise polygon (interior on the left of each edge), -1 for clockwise."""
    twice_area = sum(
        vertices[i - 1][0] * vertices[i][1] - vertices[i][0] * vertices[i - 1][1] for i in range(len(vertices))
    )
    return 1.0 if twice_area > 0 else -1.0


def convex_chord(a, b, vertices):
    """Length of the part of segment a-b strictly inside a convex polygon (Cyrus-Beck clipping)."""
    sign = inward_sign(vertices)
    t_lo, t_hi = 0.0, 1.0
    d = (b[0] - a[0], b[1] - a[1])
    for i in range(len(vertices)):
        p, q = vertices[i - 1], vertices[i]
        n = (-sign * (q[1] - p[1]), sign * (q[0] - p[0]))  # inward normal
        num = n[0] * (a[0] - p[0]) + n[1] * (a[1] - p[1])  # > 0 inside
        den = n[0] * d[0] + n[1] * d[1]
        if den == 0:
            if num <= 0:
                return 0.0
            continue
        t = -num / den
        if den > 0:
            t_lo = max(t_lo, t)
        else:
            t_hi = min(t_hi, t)
    return max(0.0, t_hi - t_lo) * math.hypot(*d)


def circle_chord(a, b, center, r):
    """Length of the part of segment a-b strictly inside a circle (roots of |a + t d - c| = r)."""
    d = (b[0] - a[0], b[1] - a[1])
    f = (a[0] - center[0], a[1] - center[1])
    A = d[0] ** 2 + d[1] ** 2
    B = 2 * (f[0] * d[0] + f[1] * d[1])
    C = f[0] ** 2 + f[1] ** 2 - r * r
    disc = B * B - 4 * A * C
    if disc <= 0:
        return 0.0
    t1, t2 = (-B - math.sqrt(disc)) / (2 * A), (-B + math.sqrt(disc)) / (2 * A)
    return max(0.0, min(1.0, t2) - max(0.0, t1)) * math.sqrt(A)


def reference_bonds(lat, chord, node_inside):
    """(K, NY, NX) bool, bond by bond: both ends on the grid and outside the shape,
    and the chord of the bond inside the shape no longer than 1e-9 dx."""
    x, y = lat.coordinates
    st = lat.stencil
    ny, nx = lat.shape
    out = np.zeros((st.size, ny, nx), dtype=bool)
    for iy in range(ny):
        for ix in range(nx):
            a = (x[iy, ix], y[iy, ix])
            if node_inside(*a):
                continue
            for k in range(st.size):
                jy, jx = iy + st.dj[k], ix + st.di[k]
                if not (0 <= jy < ny and 0 <= jx < nx):
                    continue
                b = (x[jy, jx], y[jy, jx])
                if not node_inside(*b):
                    out[k, iy, ix] = chord(a, b) <= 1e-9 * lat.dx
    return out


def inside_convex(p, vertices, tol):
    """Strictly inside a convex polygon: on the inner side of every edge by more than tol."""
    sign = inward_sign(vertices)
    for i in range(len(vertices)):
        q0, q1 = vertices[i - 1], vertices[i]
        n = (-sign * (q1[1] - q0[1]), sign * (q1[0] - q0[0]))
        if (n[0] * (p[0] - q0[0]) + n[1] * (p[1] - q0[1])) / math.hypot(*n) <= tol:
            return False
    return True


# --------------------------------------------------------------------------- shapes


@pytest.mark.parametrize(
    "c, r, cut_between_existing",
    [
        ((0.43 * L, 0.52 * L), 0.21 * L, 0),  # large: every crossing bond has a removed end
        ((15 * DX, 15 * DX), 1.2 * DX, 32),  # small, at a cell corner: 4 nodes gone, 16 bonds across it
    ],
)
def test_circle_hole_removes_the_nodes_inside_and_no_bond_crosses_it(c, r, cut_between_existing):
    lat = lattice_with((Circle(c, r),))
    x, y = lat.coordinates
    inside = np.hypot(x - c[0], y - c[1]) < r
    assert np.array_equal(lat.exists, ~inside)
    assert 0 < inside.sum() < N * N
    ref = reference_bonds(
        lat, lambda a, b: circle_chord(a, b, c, r), lambda px, py: math.hypot(px - c[0], py - c[1]) < r
    )
    assert np.array_equal(lat.bond_exists, ref)
    # bonds between two existing nodes that pass through the hole (directed: both copies)
    both_exist = lat.exists[None] & neighbour_values(lat, lat.exists, fill=False)
    assert np.count_nonzero(both_exist & ~lat.bond_exists) == cut_between_existing


@pytest.mark.parametrize(
    "vertices",
    [
        ((0.2 * L, 0.15 * L), (0.75 * L, 0.3 * L), (0.41 * L, 0.8 * L)),  # triangle (ccw)
        ((0.31 * L, 0.27 * L), (0.31 * L, 0.77 * L), (0.68 * L, 0.77 * L), (0.68 * L, 0.27 * L)),  # rectangle (cw)
        tuple(
            (L * (0.52 + 0.23 * math.cos(a)), L * (0.47 + 0.23 * math.sin(a)))  # 24-gon
            for a in np.linspace(0.1, 0.1 + 2 * math.pi, 24, endpoint=False)
        ),
    ],
)
def test_convex_polygon_hole_matches_clipping_reference(vertices):
    lat = lattice_with((Polygon(vertices),))
    x, y = lat.coordinates
    tol = 1e-9 * lat.dx
    inside = np.array(
        [[inside_convex((x[i, j], y[i, j]), vertices, tol) for j in range(x.shape[1])] for i in range(x.shape[0])]
    )
    assert np.array_equal(lat.exists, ~inside)
    ref = reference_bonds(
        lat, lambda a, b: convex_chord(a, b, vertices), lambda px, py: inside_convex((px, py), vertices, tol)
    )
    assert np.array_equal(lat.bond_exists, ref)


def test_rectangle_and_concave_polygon():
    """An L-shaped polygon equals the union of its two rectangles (shared edge off the node rows)."""
    lo, mid, hi = 0.2 * L, 0.51 * L, 0.8 * L
    ell = Polygon(((lo, lo), (hi, lo), (hi, mid), (mid, mid), (mid, hi), (lo, hi)))
    union = (rectangle(lo, hi, lo, mid), rectangle(lo, mid, mid, hi))
    a, b = lattice_with((ell,)), lattice_with(union)
    assert np.array_equal(a.exists, b.exists)
    # a bond crossing the shared edge y = mid inside the L meets both rectangles' interiors: same bonds
    assert np.array_equal(a.bond_exists, b.bond_exists)
    # and the rectangle is the plain box (open set, node centres never on its edges here)
    x, y = b.coordinates
    box = (x > lo) & (x < hi) & (y > lo) & (y < mid)
    assert not np.any(b.exists & box)


def test_boundary_on_a_node_row_keeps_those_nodes_and_their_bonds_along_it():
    """A cut-out is an open set: nodes on its edge exist, and bonds running along the edge stay."""
    y_row = 10.5 * DX  # node row j = 10
    lat = lattice_with((rectangle(0.3 * L, 0.7 * L, y_row, 0.8 * L),))
    x, y = lat.coordinates
    on_edge = np.isclose(y, y_row) & (x > 0.3 * L) & (x < 0.7 * L)
    assert on_edge.sum() > 0 and np.all(lat.exists[on_edge])
    k = int(np.flatnonzero((lat.stencil.di == 1) & (lat.stencil.dj == 0))[0])
    iy, ixs = np.nonzero(on_edge)
    assert np.all(lat.bond_exists[k, iy[:-1], ixs[:-1]])
    # but a bond from the edge row diagonally up into the cut-out and out again is cut
    kd = int(np.flatnonzero((lat.stencil.di == 2) & (lat.stencil.dj == 1))[0])
    assert not lat.bond_exists[kd, iy[2], ixs[2]]  # ends at a removed node
    assert np.array_equal(lat.bond_exists, lat.stencil.mirror(lat.bond_exists))


def test_polygon_self_intersection():
    assert polygon_self_intersection([(0, 0), (1, 0), (1, 1), (0, 1)]) is None
    assert polygon_self_intersection([(0, 0), (1, 1), (1, 0), (0, 1)]) is not None  # bow tie
    assert polygon_self_intersection([(0, 0), (2, 0), (2, 2), (1, 0), (0, 2)]) is not None  # touches an edge


def test_hole_is_not_damage_and_grains_are_clipped():
    grains = {"count": 6, "seed": 3}
    plain = build_model(case_with(material={"model": "ice"}, grains=grains))
    holed = build_model(
        case_with(
            material={"model": "ice"},
            grains=grains,
            cutout=[{"shape": "circle", "center": [0.5 * L, 0.5 * L], "radius": 0.2 * L}],
        )
    )
    lat = holed.lattice
    assert lat.real.sum() < N * N
    # cut bonds are not damage: an intact plate with a hole has zero damage everywhere
    assert np.all(damage(lat, holed.bonds)[lat.exists] == 0.0)
    assert np.array_equal(holed.bonds.geometric, lat.bond_exists)
    # no bond reaches a removed node; bonds that remain keep the class they had without the hole
    code = holed.bonds.initial_code
    assert not np.any(code[:, ~lat.exists])
    kind_holed = holed.bonds.kind_table[code]
    kind_plain = plain.bonds.kind_table[plain.bonds.initial_code]
    alive = code != 0
    assert np.array_equal(kind_holed[alive], kind_plain[alive])
    assert set(np.unique(holed.grain[lat.real])) <= set(np.unique(plain.grain[plain.lattice.real]))


def test_traction_row_skips_a_notch_through_the_edge():
    notch = {"shape": "rectangle", "xmin": 0.4 * L, "xmax": 0.6 * L, "ymin": 0.7 * L, "ymax": 2 * L}
    m = build_model(case_with(cutout=[notch]))
    lat = m.lattice
    row = lat.edge_row("top")
    assert np.all(lat.exists[row])
    x, _ = lat.coordinates
    expected = int(np.count_nonzero((x[row.any(axis=1)][0] < 0.4 * L) | (x[row.any(axis=1)][0] > 0.6 * L)))
    assert row.sum() == expected == N - 6
    total = m.loads.body_force[1].sum() * lat.volume
    assert total == pytest.approx(1.0e6 * expected * DX * 1.0e-3, rel=1e-12)


def test_cell_mesh_has_the_shape_of_the_plate():
    skfem = pytest.importorskip("skfem")
    lat = lattice_with((Circle((0.5 * L, 0.5 * L), 0.25 * L),), layers={"bottom": 3})
    p, t = lat.cell_mesh()
    mesh = skfem.MeshQuad(p, t)
    assert mesh.nelements == lat.real.sum()
    x, y = lat.coordinates
    centroids = p[:, t].mean(axis=1)
    assert np.allclose(centroids[0], x[lat.real]) and np.allclose(centroids[1], y[lat.real])
    corners = p[:, t]  # counter-clockwise cells of side dx
    area = 0.5 * np.sum(
        corners[0] * np.roll(corners[1], -1, axis=0) - np.roll(corners[0], -1, axis=0) * corners[1], axis=0
    )
    assert np.allclose(area, lat.dx**2)
    assert p[1].min() == pytest.approx(0.0)  # virtual layers left out


# --------------------------------------------------------------------------- regions


def test_region_conditions_load_exactly_the_nodes_they_name():
    box = [0.2 * L, 0.5 * L, 0.85 * L, L]
    disc = [0.7 * L, 0.3 * L, 0.1 * L]
    bcs = [
        {"type": "fixed", "region": {"box": [0.0, 0.1 * L, 0.0, 0.1 * L]}, "components": ["y"], "name": "support"},
        {"type": "displacement", "region": {"box": box}, "component": "y", "value": -1e-6, "name": "nose"},
        {"type": "force", "region": {"disc": disc}, "component": "x", "value": 2.0},
        {"type": "traction", "edge": "right", "component": "x", "value": 1e5},
    ]
    m = build_model(case_with(bc=bcs))
    lat, loads = m.lattice, m.loads
    x, y = lat.coordinates
    ny, nx = lat.shape
    ref_box = np.zeros((ny, nx), dtype=bool)
    ref_disc = np.zeros((ny, nx), dtype=bool)
    ref_support = np.zeros((ny, nx), dtype=bool)
    for iy in range(ny):
        for ix in range(nx):
            px, py = x[iy, ix], y[iy, ix]
            real = lat.region[iy, ix] == 0
            ref_box[iy, ix] = real and box[0] <= px <= box[1] and box[2] <= py <= box[3]
            ref_disc[iy, ix] = real and (px - disc[0]) ** 2 + (py - disc[1]) ** 2 <= disc[2] ** 2
            ref_support[iy, ix] = real and px <= 0.1 * L and py <= 0.1 * L
    assert [c.name for c in loads.conditions] == ["support", "nose", "bc.2", "bc.3"]
    support, nose, force, traction = loads.conditions
    assert np.array_equal(support.mask, ref_support) and support.components == ("y",)
    assert np.array_equal(nose.mask, ref_box) and nose.type == "displacement" and nose.value == -1e-6
    assert np.array_equal(force.mask, ref_disc)
    assert np.array_equal(traction.mask, lat.edge_row("right"))
    assert np.array_equal(loads.held[1] & lat.exists, ref_support) and not np.any(loads.held[0] & lat.exists)
    assert np.array_equal(loads.displaced[1], ref_box) and not loads.displaced[0].any()
    assert np.all(loads.displacement[1][ref_box] == -1e-6) and np.all(loads.displacement[1][~ref_box] == 0)
    assert np.array_equal(loads.free, ~(loads.held | loads.driven | loads.displaced))
    assert not np.any(loads.free[1][ref_box]) and np.all(loads.free[0][ref_box])
    # no-fail: the displaced region by default, the force region not
    assert np.array_equal(loads.no_fail, ref_box)
    # a box edge exactly on a node column is inside (closed set)
    on_column = build_model(
        case_with(
            bc=[
                BASE["bc"][0],
                {"type": "force", "region": {"box": [15.5 * DX, 16.5 * DX, 0, L]}, "component": "y", "value": 1.0},
            ]
        )
    ).loads.conditions[1]
    assert on_column.mask.sum() == 2 * N


def test_force_condition_total_and_reaction_at_equilibrium():
    from icepd.solvers import solve_static
    from icepd.solvers.forces import ForceField

    value = -3.0  # N, pulling down on a disc near the top; bottom edge clamped
    bcs = [
        {"type": "fixed", "edge": "bottom", "components": ["x", "y"], "name": "base"},
        {
            "type": "force",
            "region": {"disc": [0.5 * L, 0.8 * L, 0.12 * L]},
            "component": "y",
            "value": value,
            "name": "load",
        },
    ]
    case = case_with(bc=bcs, cutout=[{"shape": "circle", "center": [0.5 * L, 0.45 * L], "radius": 0.15 * L}])
    m = build_model(case)
    lat, loads = m.lattice, m.loads
    load = loads.condition("load")
    assert loads.body_force[1].sum() * lat.volume == pytest.approx(value, rel=1e-12)
    assert np.all(loads.body_force[1][load.mask] == value / (load.mask.sum() * lat.volume))
    res = solve_static(m, linear=True, tolerance=1e-9, quiet=True)
    assert res.converged
    field_ = ForceField(m, linear=True, breaking=False)
    field_(res.u, energy=False)
    base = loads.condition("base").reaction(field_.force, lat.volume)
    applied = load.reaction(field_.force, lat.volume)
    assert applied[1] == pytest.approx(value, rel=1e-6)
    assert base[1] == pytest.approx(-value, rel=1e-6)
    assert abs(base[0]) < 1e-6 * abs(value)


def test_displacement_edge_uses_virtual_layers():
    bcs = [
        {"type": "fixed", "edge": "bottom", "components": ["y"]},
        {"type": "displacement", "edge": "top", "component": "y", "value": 2e-6},
        {"type": "force", "edge": "right", "component": "x", "value": 1.0},
    ]
    m = build_model(case_with(bc=bcs))
    lat, loads = m.lattice, m.loads
    top = lat.layer_mask("top")
    assert top.sum() == 3 * N
    assert np.array_equal(loads.displaced[1], top) and np.all(loads.displacement[1][top] == 2e-6)
    assert np.array_equal(loads.no_fail, top)  # driven layers are no-fail
    assert "top" in loads.reaction_edges and "bottom" in loads.reaction_edges
    row = lat.edge_row("right")
    assert loads.body_force[0][row] == pytest.approx(np.full(N, 1.0 / (N * lat.volume)))


# --------------------------------------------------------------------------- bad input


CIRCLE = {"shape": "circle", "center": [0.5 * L, 0.5 * L], "radius": 0.2 * L}


@pytest.mark.parametrize(
    "parts, key",
    [
        (
            {
                "bc": [
                    BASE["bc"][0],
                    {"type": "force", "region": {"box": [2 * L, 3 * L, 0, L]}, "component": "y", "value": 1.0},
                ]
            },
            "bc.1.region: selects no node of the plate",
        ),
        (
            {
                "bc": [
                    BASE["bc"][0],
                    {"type": "force", "region": {"disc": [0.5 * L, 0.5 * L, 0.1 * L]}, "component": "y", "value": 1.0},
                ],
                "cutout": [CIRCLE],
            },
            "bc.1.region: selects no node of the plate",
        ),  # a region inside the hole
        ({"cutout": [{"shape": "rectangle", "xmin": -1.0, "xmax": 1.0, "ymin": -1.0, "ymax": 1.0}]}, "cutout: "),
        (
            {"cutout": [CIRCLE, {"shape": "circle", "center": [5 * L, 5 * L], "radius": 0.1 * L}]},
            "cutout.1: removes no node",
        ),
        (
            {"bc": [BASE["bc"][0], {"type": "fixed", "region": {"box": [0.5 * L, 0.4 * L, 0, L]}}, BASE["bc"][1]]},
            "bc.1.region.box: need xmin < xmax",
        ),
        (
            {"cutout": [{"shape": "circle", "center": [0.5 * L, 0.5 * L], "radius": -1e-4}]},
            "cutout.0.radius: must be > 0",
        ),
        (
            {
                "bc": [
                    BASE["bc"][0],
                    {"type": "force", "region": {"disc": [0.5 * L, 0.5 * L, -1e-4]}, "component": "y", "value": 1.0},
                ]
            },
            "bc.1.region.disc: the radius r must be > 0",
        ),
        (
            {"cutout": [{"shape": "polygon", "vertices": [[0, 0], [L, L]]}]},
            "cutout.0.vertices: a polygon needs at least 3",
        ),
        (
            {"cutout": [{"shape": "polygon", "vertices": [[0, 0], [L, L], [L, 0], [0, L]]}]},
            "cutout.0.vertices: the polygon intersects",
        ),
        ({"cutout": [{"shape": "circle", "center": [0.5 * L, 0.5 * L]}]}, "cutout.0.radius: required"),
        ({"cutout": [dict(CIRCLE, xmin=0.0)]}, "cutout.0.xmin: not a key of shape = 'circle'"),
        (
            {"bc": [{"type": "fixed", "edge": "bottom", "region": {"box": [0, L, 0, 0.1 * L]}}, BASE["bc"][1]]},
            "bc.0: give exactly one of bc.0.edge",
        ),
        ({"bc": [BASE["bc"][1], {"type": "velocity", "component": "y", "value": 1.0}]}, "bc.1: give exactly one of"),
        (
            {
                "bc": [
                    BASE["bc"][0],
                    {"type": "traction", "region": {"box": [0, L, 0, L]}, "component": "y", "value": 1.0},
                ]
            },
            "bc.1.region: type = 'traction' acts on an edge",
        ),
        (
            {"bc": [BASE["bc"][0], {"type": "force", "region": {"sphere": [0, 0, 1]}, "component": "y", "value": 1.0}]},
            "bc.1.region: expected one key",
        ),
        ({"bc": [dict(BASE["bc"][0], name="a"), dict(BASE["bc"][1], name="a")]}, "bc.1.name: 'a' is already"),
        (
            {
                "bc": [
                    BASE["bc"][0],
                    {"type": "displacement", "edge": "top", "component": "y", "value": 1e-6},
                    BASE["bc"][1],
                ],
                "solver": {"kind": "dynamic", "dt": 1e-9, "steps": 10},
            },
            "bc.1.type: 'displacement' is not supported",
        ),
        (
            {
                "bc": [
                    BASE["bc"][0],
                    {"type": "displacement", "region": {"box": [0, L, 0.9 * L, L]}, "component": "y"},
                    BASE["bc"][1],
                ]
            },
            "bc.1.value: required for type = 'displacement' (m)",
        ),
    ],
)
def test_bad_input_names_the_key(parts, key):
    with pytest.raises(CaseError) as err:
        case_with(**parts)
    assert key in str(err.value)


def test_overlapping_prescriptions_are_an_error():
    bcs = [
        {"type": "fixed", "region": {"box": [0, L, 0, 0.2 * L]}, "components": ["y"]},
        {"type": "displacement", "region": {"box": [0, L, 0.1 * L, 0.3 * L]}, "component": "y", "value": 1e-6},
        BASE["bc"][1],
    ]
    with pytest.raises(CaseError, match=r"bc\.1: prescribes u_y of nodes that bc\.0 \(fixed\) also prescribes"):
        build_model(case_with(bc=bcs))


def test_cli_run_refuses_an_empty_region(tmp_path, capsys):
    import tomli_w

    from icepd.cli import main

    data = copy.deepcopy(BASE)
    data["bc"].append({"type": "force", "region": {"box": [2 * L, 3 * L, 0, L]}, "component": "y", "value": 1.0})
    path = tmp_path / "bad.toml"
    path.write_text(tomli_w.dumps(data))
    out = tmp_path / "run"
    assert main(["run", str(path), "--out", str(out), "--quiet"]) == 2
    assert "bc.2.region: selects no node of the plate" in capsys.readouterr().err
    assert list(tmp_path.iterdir()) == [path]  # no run directory, not even a partial one


def test_region_round_trips_through_the_resolved_case():
    from icepd.case import load_case

    bcs = [
        BASE["bc"][0],
        {
            "type": "force",
            "region": {"disc": [0.5 * L, 0.9 * L, 0.1 * L]},
            "component": "y",
            "value": 1.0,
            "name": "nose",
        },
    ]
    case = case_with(
        bc=bcs, cutout=[CIRCLE, {"shape": "polygon", "vertices": [[0, 0.2 * L], [0.1 * L, 0.25 * L], [0, 0.3 * L]]}]
    )
    import tempfile
    from pathlib import Path

    with tempfile.TemporaryDirectory() as d:
        p = Path(d) / "c.toml"
        p.write_text(case.to_toml())
        again = load_case(p)
    assert again.bc == case.bc and again.cutout == case.cutout


def test_edge_whose_layers_are_all_cut_away_is_an_error():
    """A cut-out over a whole edge and its virtual layers leaves the edge condition no node."""
    bcs = [{"type": "fixed", "edge": "left", "components": ["x"]}, BASE["bc"][1]]
    strip = {"shape": "rectangle", "xmin": -1.0, "xmax": 0.1 * L, "ymin": -1.0, "ymax": 1.0}
    with pytest.raises(CaseError, match=r"bc\.0\.edge: selects no node of the plate"):
        build_model(case_with(bc=bcs, cutout=[strip]))


def test_clip_outside_keeps_exactly_the_parts_outside():
    from icepd.core.geometry import clip_outside

    rng = np.random.default_rng(1)
    segs = rng.uniform(0, L, (200, 2, 2))
    circle, box = Circle((0.4 * L, 0.5 * L), 0.2 * L), rectangle(0.5 * L, 0.9 * L, 0.1 * L, 0.3 * L)
    out = clip_outside(segs, [circle, box])
    mid = out.mean(axis=1)
    assert not np.any(circle.contains(mid[:, 0], mid[:, 1], 1e-12) | box.contains(mid[:, 0], mid[:, 1], 1e-12))
    inside = sum(circle_chord(a, b, circle.center, circle.radius) for a, b in segs)  # the shapes are disjoint
    in_box = sum(convex_chord(a, b, box.vertices) for a, b in segs)
    length = lambda s: float(np.sum(np.hypot(*(s[:, 1] - s[:, 0]).T)))  # noqa: E731
    assert length(out) == pytest.approx(length(segs) - inside - in_box, rel=1e-9)


def test_setup_and_run_figures_with_holes_and_grains(tmp_path):
    pytest.importorskip("matplotlib")
    from icepd.driver.runner import run
    from icepd.figures.run import plot_run_dir, plot_setup

    bcs = [
        {"type": "fixed", "region": {"disc": [0.1 * L, 0.0, 0.1 * L]}, "components": ["x", "y"], "name": "support"},
        {"type": "fixed", "region": {"disc": [0.9 * L, 0.0, 0.1 * L]}, "components": ["y"]},
        {"type": "force", "region": {"box": [0.4 * L, 0.6 * L, 0.9 * L, L]}, "component": "y", "value": -1.0},
    ]
    case = case_with(
        bc=bcs,
        cutout=[CIRCLE],
        material={"model": "ice"},
        grains={"count": 5, "seed": 2},
        solver={"kind": "static", "kinematics": "linear", "tolerance": 1e-5},
    )
    model = build_model(case)
    path = plot_setup(model, tmp_path / "setup.png")
    assert path.stat().st_size > 10_000
    result = run(case, tmp_path / "run", model=model)
    assert result.summary["converged"]
    assert len(result.x) == model.lattice.exists.sum() < N * N
    assert {p.name for p in plot_run_dir(tmp_path / "run")} >= {"damage.png"}


def test_fem_validation_refuses_cutouts():
    from icepd.studies.validate import check_case

    with pytest.raises(CaseError, match=r"^cutout: validation against FEM"):
        check_case(case_with(cutout=[CIRCLE]))


def test_dynamic_run_with_a_driven_region_records_its_reaction():
    from icepd.driver.runner import run

    bcs = [
        {"type": "fixed", "edge": "bottom", "components": ["x", "y"]},
        {
            "type": "velocity",
            "region": {"box": [0.3 * L, 0.7 * L, 0.9 * L, L]},
            "component": "y",
            "value": 0.5,
            "name": "grip",
        },
    ]
    case = case_with(bc=bcs, cutout=[CIRCLE], solver={"kind": "dynamic", "dt": 2e-9, "steps": 40, "history_every": 10})
    result = run(case)
    grip = result.model.loads.condition("grip")
    assert np.array_equal(result.model.loads.driven[1], grip.mask) and np.all(result.model.loads.no_fail[grip.mask])
    pulled = result.history["reaction_grip_y"]
    held = result.history["reaction_bottom_y"]
    assert pulled[-1] < 0  # the plate holds the grip back
    # after 80 ns the P wave (3.4 km/s) has run 0.27 mm of the 0.9 mm to the base: nothing there yet
    assert abs(held[-1]) < 1e-6 * abs(pulled[-1])
    # the driven nodes moved as prescribed
    index = np.flatnonzero(grip.mask[result.model.lattice.exists])  # result arrays: existing nodes in grid order
    assert np.allclose(result.u[index, 1], 0.5 * 40 * 2e-9)


def test_force_on_prescribed_nodes_is_an_error():
    bcs = [
        {"type": "fixed", "region": {"box": [0, L, 0.8 * L, L]}, "components": ["y"]},
        {"type": "force", "region": {"box": [0.4 * L, 0.6 * L, 0.9 * L, L]}, "component": "y", "value": 1.0},
    ]
    with pytest.raises(CaseError, match=r"bc\.1: loads nodes whose u_y another condition prescribes"):
        build_model(case_with(bc=bcs))
    bcs[1]["component"] = "x"  # another component: fine
    assert build_model(case_with(bc=bcs)).loads.body_force[0].sum() > 0
