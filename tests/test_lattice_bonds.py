"""Grid, stencil, pre-cracks and damage on small hand cases."""

import numpy as np
import pytest

from icepd.model.bonds import damage, precrack_cuts
from icepd.model.lattice import Stencil, make_lattice


def lattice(n=12, layers=None, horizon_factor=3.015, lx=1.0):
    dx = lx / n
    return make_lattice(lx, lx, n, n, horizon_factor * dx, 1.0, layers or {}, True)


def test_stencil_counts_and_symmetry():
    st = Stencil(1.0, 3.015)
    assert st.size == 28  # the lattice count for delta = 3.015 dx
    assert np.all(st.di[st.opposite] == -st.di) and np.all(st.dj[st.opposite] == -st.dj)
    assert Stencil(1.0, 1.0).size == 4 and Stencil(1.0, 1.5).size == 8
    # partial-volume weights: 1 inside delta - dx/2, linear in the rim
    assert np.all(st.weight[st.length <= 2.515] == 1.0)
    assert st.weight[np.isclose(st.length, 3.0)] == pytest.approx(0.515)


def test_interior_nodes_have_full_family_and_edges_fewer():
    lat = lattice(12)
    count = lat.bond_exists.sum(axis=0)
    assert np.all(count[3:-3, 3:-3] == 28)
    assert count[0, 0] < 28 and count[0, 6] < 28
    # corner of a plate: neighbours within 3.015 in the quarter plane, excluding itself
    quarter = sum(1 for i in range(4) for j in range(4) if 0 < i * i + j * j <= 3.015**2)
    assert count[0, 0] == quarter


def test_virtual_layers_and_regions():
    lat = lattice(10, {"left": 3, "bottom": 3})
    assert lat.shape == (13, 13)
    assert lat.region[0, 0] == -1 and not lat.exists[0, 0]  # empty corner block
    assert lat.layer_mask("left").sum() == 30 and lat.layer_mask("bottom").sum() == 30
    x, y = lat.coordinates
    assert x[lat.real].min() == pytest.approx(0.05) and y[lat.real].max() == pytest.approx(0.95)
    assert x[lat.layer_mask("left")].max() < 0 and y[lat.layer_mask("bottom")].max() < 0


def brute_force_crossings(lat, p, q):
    """Reference: loop over every bond, segment-segment intersection with the tie rule."""
    x, y = lat.coordinates
    st = lat.stencil
    cross = lambda a, b: a[0] * b[1] - a[1] * b[0]  # noqa: E731
    out = np.zeros((st.size,) + lat.shape, dtype=bool)
    t_vec = (q[0] - p[0], q[1] - p[1])
    for k in range(st.size):
        for iy in range(lat.shape[0]):
            for ix in range(lat.shape[1]):
                if not lat.bond_exists[k, iy, ix]:
                    continue
                a = (x[iy, ix], y[iy, ix])
                b = (x[iy + st.dj[k], ix + st.di[k]], y[iy + st.dj[k], ix + st.di[k]])
                da = cross(t_vec, (a[0] - p[0], a[1] - p[1]))
                db = cross(t_vec, (b[0] - p[0], b[1] - p[1]))
                if (da >= 0) == (db >= 0):
                    continue
                bvec = (b[0] - a[0], b[1] - a[1])
                t = cross((a[0] - p[0], a[1] - p[1]), bvec) / cross(t_vec, bvec)
                out[k, iy, ix] = -1e-9 <= t <= 1 + 1e-9
    return out


def test_precrack_removes_exactly_the_crossing_bonds():
    lat = lattice(12)
    p, q = (0.5 + 0.3 / 12, 1.0), (0.5 + 0.3 / 12, 0.6)
    cut = precrack_cuts(lat, [(p, q)])
    ref = brute_force_crossings(lat, p, q)
    # the bond from each end must agree; the reference is evaluated from the lower-index end
    ref = lat.stencil.mirror(ref)
    assert np.array_equal(cut, ref)
    assert cut.sum() > 0
    # no bond entirely on one side of the line is cut
    x, _ = lat.coordinates
    st = lat.stencil
    xb = x[None] + st.di[:, None, None] * lat.dx
    assert not np.any(cut & (x[None] < p[0]) & (xb < p[0]))


def test_precrack_through_a_node_column_counts_the_column_on_the_positive_side():
    # 75 nodes on 15 mm: x = 7.5 mm is exactly the centre of column 37
    lat = make_lattice(15e-3, 15e-3, 75, 75, 3.015 * 0.2e-3, 1.0, {}, True)
    x, _ = lat.coordinates
    assert np.isclose(x[0, 37], 7.5e-3)
    p, q = (7.5e-3, 15e-3), (7.5e-3, 13.8e-3)
    cut = precrack_cuts(lat, [(p, q)])
    assert np.array_equal(cut, precrack_cuts(lat, [(q, p)]))  # direction of the segment does not matter
    eps = 1e-13  # far above round-off, far below the tip tolerance
    shifted = precrack_cuts(lat, [((7.5e-3 - eps, 15e-3), (7.5e-3 - eps, 13.8e-3))])
    assert np.array_equal(cut, shifted)
    bottom = precrack_cuts(lat, [((7.5e-3, 0.0), (7.5e-3, 1.2e-3))])
    flipped = bottom[:, ::-1, :]  # mirror the bottom notch onto the top: same cut pattern
    st = lat.stencil
    flip_k = np.array([np.flatnonzero((st.di == st.di[k]) & (st.dj == -st.dj[k]))[0] for k in range(st.size)])
    assert np.array_equal(flipped[flip_k], cut)
    # bonds from the column to its right are kept, to its left are cut
    st = lat.stencil
    right = (st.di > 0) & (st.dj == 0)
    left = (st.di < 0) & (st.dj == 0)
    top_row = lat.shape[0] - 1
    assert not cut[right, top_row, 37].any() and cut[left, top_row, 37].all()


def test_damage_hand_cases():
    lat = lattice(10)
    from icepd.model.bonds import BondLaw, build_bonds

    law = BondLaw(c1=1.0, s0_interior=1.0, s0_grain_boundary=1.0)
    bonds = build_bonds(lat, law)
    assert np.all(damage(lat, bonds) == 0.0)
    st = lat.stencil
    total = st.weight.sum()
    k_fwd = np.flatnonzero((st.di == 1) & (st.dj == 0))[0]
    k_back = st.opposite[k_fwd]
    code = bonds.code.copy()
    code[k_fwd, 5, 5] = 0  # break the bond (5,5)-(5,6): both stored copies
    code[k_back, 5, 6] = 0
    phi = damage(lat, bonds, code)
    assert phi[5, 5] == pytest.approx(st.weight[k_fwd] / total)
    assert phi[5, 6] == pytest.approx(st.weight[k_back] / total)
    assert np.count_nonzero(phi) == 2
    # a node that loses all its bonds has damage 1
    code[:, 5, 5] = 0
    assert damage(lat, bonds, code)[5, 5] == pytest.approx(1.0)
    # pre-cracked bonds count as broken
    cracked = build_bonds(lat, law, [((0.5, 1.0), (0.5, 0.5))])
    phi_c = damage(lat, cracked)
    assert phi_c[9, 4] > 0 and phi_c[0, 4] == 0


def test_compress_numbers_classes_in_lexicographic_order_like_unique():
    """Codes index the sorted distinct (c, s0, kind) rows, as np.unique(axis=0) would number them."""
    from icepd.model.bonds import KIND_NONE, compress

    rng = np.random.default_rng(3)
    shape = (6, 9, 11)
    c = rng.choice([2.0, 1.0, 3.5], shape)
    s0 = rng.choice([np.inf, 0.2, 0.1], shape)
    kind = rng.choice([KIND_NONE, 1, 2, 3], shape).astype(np.int8)
    geometric = np.ones(shape, dtype=bool)
    b = compress(c, s0, kind, geometric=geometric, cut=np.zeros(shape, dtype=bool))
    alive = kind != KIND_NONE
    rows = np.column_stack([c[alive], s0[alive], kind[alive].astype(float)])
    table, inverse = np.unique(rows, axis=0, return_inverse=True)
    np.testing.assert_array_equal(b.code[alive], inverse.ravel() + 1)
    assert np.all(b.code[~alive] == 0)
    np.testing.assert_array_equal(b.c_table[1:], table[:, 0])
    np.testing.assert_array_equal(b.s0_table[1:], table[:, 1])
    np.testing.assert_array_equal(b.kind_table[1:], table[:, 2].astype(np.int8))
    assert b.c_table[0] == 0.0 and b.s0_table[0] == np.inf and b.kind_table[0] == KIND_NONE
