"""Tests for icepd.model.grains: geometric Voronoi polycrystals."""

from __future__ import annotations

import math
import os

import numpy as np
import pytest

from icepd.model.grains import (
    Polycrystal,
    load_grains_csv,
    make_polycrystal,
    polycrystal_from_arrays,
    save_grains_csv,
    single_grain,
)

PI = math.pi


def cell_centres(lx: float, ly: float, nx: int, ny: int) -> np.ndarray:
    """(nx*ny, 2) cell-centred grid points on [0, lx] x [0, ly]."""
    x = (np.arange(nx) + 0.5) * lx / nx
    y = (np.arange(ny) + 0.5) * ly / ny
    xx, yy = np.meshgrid(x, y, indexing="ij")
    return np.column_stack([xx.ravel(), yy.ravel()])


def double_grain_plate() -> Polycrystal:
    return polycrystal_from_arrays([[0.6e-3, 0.6e-3], [1.8e-3, 0.6e-3]], [-PI / 4 % PI, PI / 4])


def assert_segments_separate_grains(poly: Polycrystal, seg: np.ndarray, lx: float, ly: float) -> None:
    tol = 1e-12
    assert seg.ndim == 3 and seg.shape[1:] == (2, 2)
    assert np.all(seg[..., 0] >= -tol) and np.all(seg[..., 0] <= lx + tol)
    assert np.all(seg[..., 1] >= -tol) and np.all(seg[..., 1] <= ly + tol)
    d = seg[:, 1] - seg[:, 0]
    length = np.hypot(d[:, 0], d[:, 1])
    assert np.all(length > 0)
    normal = np.column_stack([-d[:, 1], d[:, 0]]) / length[:, None]
    mid = seg.mean(axis=1)
    eps = 1e-3 * length[:, None]
    assert np.all(poly.grain_of(mid + eps * normal) != poly.grain_of(mid - eps * normal))


# ---------------------------------------------------------------- reproducibility


def test_same_seed_is_bitwise_identical_and_different_seed_differs():
    a = make_polycrystal(5e-3, 4e-3, count=40, seed=7)
    b = make_polycrystal(5e-3, 4e-3, count=40, seed=7)
    c = make_polycrystal(5e-3, 4e-3, count=40, seed=8)
    assert a.seeds.tobytes() == b.seeds.tobytes()
    assert a.theta.tobytes() == b.theta.tobytes()
    assert not np.array_equal(a.seeds, c.seeds)
    assert not np.array_equal(a.theta, c.theta)


def test_seeds_do_not_depend_on_theta_and_theta_not_on_relax():
    base = make_polycrystal(3e-3, 3e-3, count=20, seed=3)
    fixed = make_polycrystal(3e-3, 3e-3, count=20, seed=3, theta=0.3)
    unrelaxed = make_polycrystal(3e-3, 3e-3, count=20, seed=3, relax=0)
    assert np.array_equal(base.seeds, fixed.seeds)
    assert np.array_equal(base.theta, unrelaxed.theta)
    assert not np.array_equal(base.seeds, unrelaxed.seeds)


def test_arrays_are_read_only_copies():
    seeds = np.array([[0.1, 0.2], [0.3, 0.4]])
    poly = polycrystal_from_arrays(seeds, [0.0, 1.0])
    seeds[0, 0] = 9.0
    assert poly.seeds[0, 0] == 0.1
    with pytest.raises(ValueError, match="read-only"):
        poly.seeds[0, 0] = 1.0
    assert poly.seeds.dtype == np.float64 and poly.theta.dtype == np.float64


# ---------------------------------------------------------------- grain assignment


def test_grain_ids_cover_the_plate():
    lx = ly = 10e-3
    poly = make_polycrystal(lx, ly, count=100, seed=1)
    ids = poly.grain_of(cell_centres(lx, ly, 200, 200))
    assert ids.dtype == np.int32 and ids.shape == (40000,)
    assert ids.min() >= 0 and ids.max() < poly.count
    assert np.array_equal(np.unique(ids), np.arange(poly.count))
    assert np.array_equal(poly.grain_of(cell_centres(lx, ly, 200, 200)), ids)  # reproducible


def test_grain_of_is_nearest_seed():
    poly = make_polycrystal(1.0, 1.0, count=15, seed=2, relax=0)
    pts = np.random.default_rng(0).uniform(-0.5, 1.5, size=(500, 2))
    brute = np.argmin(((pts[:, None, :] - poly.seeds[None]) ** 2).sum(-1), axis=1)
    assert np.array_equal(poly.grain_of(pts), brute)
    assert poly.grain_of(np.empty((0, 2))).shape == (0,)


def test_paper_grain_count_and_mean_size():
    lx = ly = 15e-3
    target = 1.15e-3
    poly = make_polycrystal(lx, ly, mean_size=target)
    assert poly.count == 170
    assert abs(poly.mean_size(lx, ly) / target - 1) < 0.05
    # measured on a grid: every grain present, mean of sqrt(grain area) near the target
    n = 300
    area = np.bincount(poly.grain_of(cell_centres(lx, ly, n, n)), minlength=170) * (lx / n) ** 2
    assert np.all(area > 0)
    assert abs(np.sqrt(area).mean() / target - 1) < 0.05


def test_relaxation_makes_grain_areas_more_uniform():
    lx = ly = 1.0
    pts = cell_centres(lx, ly, 150, 150)

    def area_cv(relax: int) -> float:
        poly = make_polycrystal(lx, ly, count=60, seed=4, relax=relax)
        counts = np.bincount(poly.grain_of(pts), minlength=60)
        return counts.std() / counts.mean()

    assert area_cv(2) < 0.8 * area_cv(0)


def test_lloyd_keeps_seeds_in_the_box():
    poly = make_polycrystal(2e-3, 0.5e-3, count=25, seed=5, relax=5)
    assert np.all(poly.seeds >= 0) and np.all(poly.seeds <= [2e-3, 0.5e-3])


# ---------------------------------------------------------------- orientations


def test_theta_options():
    rand = make_polycrystal(1.0, 1.0, count=200, seed=0)
    assert np.all((rand.theta >= 0) & (rand.theta < PI))
    assert rand.theta.min() < 0.3 and rand.theta.max() > PI - 0.3
    same = make_polycrystal(1.0, 1.0, count=5, theta=0.7)
    assert np.array_equal(same.theta, np.full(5, 0.7))
    given = make_polycrystal(1.0, 1.0, count=3, theta=[0.1, -PI / 4, 3 * PI + 0.5])
    assert np.allclose(given.theta, [0.1, 3 * PI / 4, 0.5], rtol=0, atol=1e-12)
    tiny = polycrystal_from_arrays([[0.0, 0.0]], [-1e-300])
    assert 0 <= tiny.theta[0] < PI


def test_single_grain():
    poly = single_grain(2e-3, 1e-3, PI / 6)
    assert poly.count == 1
    assert np.array_equal(poly.seeds, [[1e-3, 0.5e-3]])
    assert poly.theta[0] == PI / 6
    assert np.all(poly.grain_of(cell_centres(2e-3, 1e-3, 20, 10)) == 0)
    assert poly.boundary_segments(2e-3, 1e-3).shape == (0, 2, 2)


# ---------------------------------------------------------------- boundaries


def test_double_grain_plate_has_vertical_boundary_at_mid_plate():
    lx, ly = 2.4e-3, 1.2e-3
    poly = double_grain_plate()
    assert np.array_equal(poly.theta, [3 * PI / 4, PI / 4])
    pts = cell_centres(lx, ly, 48, 24)
    assert np.array_equal(poly.grain_of(pts), (pts[:, 0] > 1.2e-3).astype(np.int32))
    x_near = np.array([[1.2e-3 - 1e-12, 0.3e-3], [1.2e-3 + 1e-12, 0.9e-3]])
    assert np.array_equal(poly.grain_of(x_near), [0, 1])
    seg = poly.boundary_segments(lx, ly)
    assert seg.shape == (1, 2, 2)
    assert np.allclose(seg[0, :, 0], 1.2e-3, rtol=0, atol=1e-15)
    assert np.allclose(sorted(seg[0, :, 1]), [0.0, ly], rtol=0, atol=1e-15)
    length = np.hypot(*(seg[:, 1] - seg[:, 0]).T).sum()
    assert length == pytest.approx(ly, rel=1e-12)
    assert_segments_separate_grains(poly, seg, lx, ly)


@pytest.mark.parametrize("relax", [0, 2])
def test_boundary_segments_inside_box_and_separate_grains(relax):
    lx, ly = 6e-3, 4e-3
    poly = make_polycrystal(lx, ly, count=80, seed=11, relax=relax)
    seg = poly.boundary_segments(lx, ly)
    assert len(seg) >= poly.count  # a planar tiling of G cells has ~3G edges, minus the box edges
    assert_segments_separate_grains(poly, seg, lx, ly)


def test_boundary_segments_with_seeds_outside_the_box():
    lx = ly = 1e-3
    seeds = [[-0.2e-3, 0.5e-3], [0.3e-3, 0.5e-3], [0.5e-3, 5e-3], [0.7e-3, 0.2e-3]]
    poly = polycrystal_from_arrays(seeds, 0.0)
    ids = poly.grain_of(cell_centres(lx, ly, 100, 100))
    assert 2 not in ids and {0, 1, 3} <= set(ids.tolist())  # far grain 2 does not appear
    seg = poly.boundary_segments(lx, ly)
    assert len(seg) == 2
    assert_segments_separate_grains(poly, seg, lx, ly)


def test_mean_size_method():
    poly = make_polycrystal(4.0, 1.0, count=16)
    assert poly.mean_size(4.0, 1.0) == pytest.approx(0.5)


# ---------------------------------------------------------------- CSV


def test_csv_round_trip_is_exact(tmp_path):
    poly = make_polycrystal(15e-3, 15e-3, count=50, seed=9)
    path = tmp_path / "grains.csv"
    save_grains_csv(poly, path)
    assert path.read_text().splitlines()[0] == "x,y,theta"
    back = load_grains_csv(path)
    assert back.seeds.tobytes() == poly.seeds.tobytes()
    assert back.theta.tobytes() == poly.theta.tobytes()
    save_grains_csv(double_grain_plate(), str(path))  # overwrite in place
    assert load_grains_csv(str(path)).count == 2
    assert os.listdir(tmp_path) == ["grains.csv"]  # no temporary file left behind


@pytest.mark.parametrize(
    "text, word",
    [
        ("a,b,c\n1,2,3\n", "header"),
        ("x,y,theta\n", "no grains"),
        ("x,y,theta\n1,2\n", "line 2"),
        ("x,y,theta\n1,2,zz\n", "line 2"),
        ("x,y,theta\n1,nan,0\n", "seeds"),
        ("x,y,theta\n1,2,inf\n", "theta"),
    ],
)
def test_load_bad_csv(tmp_path, text, word):
    path = tmp_path / "bad.csv"
    path.write_text(text)
    with pytest.raises(ValueError, match=word):
        load_grains_csv(path)


# ---------------------------------------------------------------- validation


@pytest.mark.parametrize(
    "kwargs, name",
    [
        ({}, "count"),
        ({"count": 3, "mean_size": 0.1}, "mean_size"),
        ({"count": 0}, "count"),
        ({"count": 2.5}, "count"),
        ({"count": True}, "count"),
        ({"mean_size": 0.0}, "mean_size"),
        ({"mean_size": -1.0}, "mean_size"),
        ({"mean_size": float("nan")}, "mean_size"),
        ({"count": 3, "theta": [0.1, 0.2]}, "theta"),
        ({"count": 2, "theta": [0.1, float("inf")]}, "theta"),
        ({"count": 2, "theta": float("nan")}, "theta"),
        ({"count": 2, "relax": -1}, "relax"),
        ({"count": 2, "relax": 1.5}, "relax"),
        ({"count": 2, "seed": -3}, "seed"),
        ({"count": 2, "seed": 1.0}, "seed"),
    ],
)
def test_make_polycrystal_rejects_bad_arguments(kwargs, name):
    with pytest.raises(ValueError, match=name):
        make_polycrystal(1.0, 1.0, **kwargs)


@pytest.mark.parametrize("lx, ly, name", [(0.0, 1.0, "lx"), (1.0, -2.0, "ly"), (float("inf"), 1.0, "lx")])
def test_box_size_validated(lx, ly, name):
    with pytest.raises(ValueError, match=name):
        make_polycrystal(lx, ly, count=3)
    with pytest.raises(ValueError, match=name):
        single_grain(lx, ly, 0.0)
    with pytest.raises(ValueError, match=name):
        double_grain_plate().boundary_segments(lx, ly)


@pytest.mark.parametrize(
    "seeds, theta, name",
    [
        ([1.0, 2.0], [0.0], "seeds"),
        (np.empty((0, 2)), [], "seeds"),
        ([[0.0, 0.0, 0.0]], [0.0], "seeds"),
        ([[0.0, np.nan]], [0.0], "seeds"),
        ([[0.0, 0.0], [0.0, 0.0]], [0.0, 1.0], "seeds"),
        ([[0.0, 0.0], [1.0, 0.0]], [0.0], "theta"),
        ([[0.0, 0.0], [1.0, 0.0]], [0.0, np.inf], "theta"),
    ],
)
def test_polycrystal_from_arrays_rejects_bad_arrays(seeds, theta, name):
    with pytest.raises(ValueError, match=name):
        polycrystal_from_arrays(seeds, theta)


def test_grain_of_rejects_bad_points():
    poly = double_grain_plate()
    with pytest.raises(ValueError, match="points"):
        poly.grain_of(np.zeros(2))
    with pytest.raises(ValueError, match="points"):
        poly.grain_of([[0.0, np.nan]])


def test_save_rejects_non_polycrystal(tmp_path):
    with pytest.raises(ValueError, match="poly"):
        save_grains_csv("not a polycrystal", tmp_path / "x.csv")
