"""Property-based: mutate the shipped cases as a user would, and every bad input is refused cleanly.

Each example takes one file of ``cases/`` and one mutation that is bad by
construction: a value of the wrong type, a number out of its range (a value
the schema's own check refuses, NaN or infinity), a word not among the
allowed ones, a point or region moved far outside the plate (a slip of
units), or a required key deleted.  Values go in through ``--set`` (the
override path), deletions through an edited copy of the file.  The CLI runs
in-process (``icepd.cli.main``, the code behind ``icepd run``), and the
example must end with exit status 2, one line on stderr that starts with
``error: KEY:`` where KEY is the mutated key or a table above it, no
traceback, and nothing written (no run directory).  If a mutation slipped
through the checks, the run would start: the test stops it at the first
piece of work (``start_background``) and fails.

The examples are derandomised (the same ones on every machine and run);
``test_mutated_shipped_cases_many`` (slow) draws ten times as many.
The last tests check the geometry the checks rest on against the lattice.
"""

from __future__ import annotations

import contextlib
import copy
import dataclasses
import io
import math
import tempfile
import tomllib
from pathlib import Path

import numpy as np
import pytest
import tomli_w
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from icepd.case import ARRAYS, TABLES, case_from_dict
from icepd.case.geometry_checks import PlateNodes
from icepd.case.schema import NUM
from icepd.cli import main

ROOT = Path(__file__).resolve().parents[1]
SHIPPED = {p.stem: tomllib.loads(p.read_text()) for p in sorted((ROOT / "cases").glob("*.toml"))}

#: candidate out-of-range numbers; a mutation uses those the field's own check refuses
NUMBERS = [-1e30, -1.0, -1e-12, 0, 0.5, 0.9, 1e30]
NOT_FINITE = [math.nan, math.inf, -math.inf]
#: keys whose deletion is an error in the shipped cases that have them (beyond the schema's required ones)
NEEDED = {
    "solver.dt": lambda d: d["solver"]["kind"] == "dynamic",
    "solver.steps": lambda d: d["solver"]["kind"] == "dynamic",
    "grains": lambda d: d.get("material", {}).get("model") == "ice",
    "strength.span": lambda d: d.get("strength", {}).get("measure") == "three_point_bending",
}
NEEDED_IN_BC = {key: ("velocity", "traction", "displacement", "force") for key in ("value", "component")}
NEEDED_BY_SHAPE = {"circle": ("center", "radius"), "flat": ("center", "width"), "polygon": ("vertices",)}
#: keys holding a point [x, y] (m) in the plate's frame
POINT_KEYS = {"bc": ("at",), "precrack": ("start", "end"), "indenter": ("center",)}


def toml_value(v) -> str:
    """The TOML text of a scalar or an array, as typed after ``--set KEY=``."""
    return tomli_w.dumps({"v": v}).split("=", 1)[1].strip()


def entries(data: dict):
    """(path, value, field) for every key of the case that the schema knows, tables and arrays."""
    for name, cls in TABLES.items():
        fields = {f.name: f for f in dataclasses.fields(cls)}
        for key, value in data.get(name, {}).items():
            yield f"{name}.{key}", value, fields[key]
    for name, cls in ARRAYS.items():
        fields = {f.name: f for f in dataclasses.fields(cls)}
        for i, item in enumerate(data.get(name, [])):
            for key, value in item.items():
                yield f"{name}.{i}.{key}", value, fields[key]


def bad_values(value, field) -> list:
    """Values of ``field`` that are wrong by construction (type, range, allowed words)."""
    meta = field.metadata
    kinds = meta["kind"] if isinstance(meta["kind"], tuple) else (meta["kind"],)
    out = []
    if str not in kinds:
        out.append("oops")
    if not set(kinds) & {int, float}:
        out.append(3)
    if bool not in kinds:
        out.append(True)
    if int in kinds and float not in kinds:
        out.append(2.5)
    if set(kinds) & {int, float}:
        out += NOT_FINITE
        if meta["check"] is not None:
            for v in NUMBERS:
                v = int(v) if kinds == (int,) and v == int(v) and abs(v) < 1e18 else v
                if isinstance(v, float) and kinds == (int,):
                    continue
                if not meta["check"](v)[0]:
                    out.append(v)
    if meta["allowed"] is not None:
        out.append("bogus")
    if isinstance(value, list) and value and all(isinstance(a, NUM) for a in value):  # a point or a list of numbers
        out += [("0", "oops"), ("0", math.nan)]
    return out


def mutations(name: str) -> list[tuple]:
    """Every mutation of case ``name``: ("set", key, [(path, value), ...]), ("move", key, [...]) (a point
    or region moved far outside the plate, as a set) or ("delete", key, path)."""
    data = SHIPPED[name]
    out = [("set", "name", [("name", 3)]), ("set", "description", [("description", True)])]
    for path, value, field in entries(data):
        for bad in bad_values(value, field):
            if isinstance(bad, tuple):  # one element of a list of numbers
                out.append(("set", path, [(f"{path}.{bad[0]}", bad[1])]))
            else:
                out.append(("set", path, [(path, bad)]))
        if field.default is dataclasses.MISSING and field.default_factory is dataclasses.MISSING:
            out.append(("delete", path, path))
    for table in ("plate", "grid", "solver"):
        out.append(("delete", table, table))
    for key, applies in NEEDED.items():
        parts = key.split(".")
        if applies(data) and (parts[0] in data and (len(parts) == 1 or parts[1] in data[parts[0]])):
            out.append(("delete", key, key))
    plate = data["plate"]  # a shaped plate (disc, ring, polygon) may leave lx and ly to its outline
    outline = [abs(c) for point in plate.get("outline", []) for c in point]
    size = max(plate.get("lx", 0.0), plate.get("ly", 0.0), plate.get("diameter", 0.0), *outline)
    for array, keys in POINT_KEYS.items():
        for i, item in enumerate(data.get(array, [])):
            for key in keys:
                if key in item:
                    for shift in ((10 * size, 0.0), (0.0, -10 * size), (1e3 * size, 1e3 * size)):
                        moved = [item[key][0] + shift[0], item[key][1] + shift[1]]
                        out.append(("move", f"{array}.{i}.{key}", [(f"{array}.{i}.{key}", moved)]))
    for i, bc in enumerate(data.get("bc", [])):
        for key, types in NEEDED_IN_BC.items():
            if bc["type"] in types and key in bc:
                out.append(("delete", f"bc.{i}.{key}", f"bc.{i}.{key}"))
        for where in ("edge", "region"):
            if where in bc:
                out.append(("delete", f"bc.{i}.{where}", f"bc.{i}.{where}"))
        if "region" in bc:
            ((kind, v),) = bc["region"].items()
            if kind == "arc":  # an arc of the outline: move its centre
                centre = [c + 10 * size for c in v["center"]]
                out.append(("move", f"bc.{i}.region", [(f"bc.{i}.region.arc.center", centre)]))
            else:
                moved = [v[0] + 10 * size, v[1] + 10 * size] + v[2:] if kind == "disc" else [a + 10 * size for a in v]
                out.append(("move", f"bc.{i}.region", [(f"bc.{i}.region.{kind}", moved)]))
    for i, r in enumerate(data.get("no_fail", [])):
        out.append(("move", f"no_fail.{i}", [(f"no_fail.{i}.{k}", r[k] + 10 * size) for k in ("xmin", "xmax")]))
    for i, ind in enumerate(data.get("indenter", [])):
        for key in NEEDED_BY_SHAPE[ind["shape"]]:
            out.append(("delete", f"indenter.{i}.{key}", f"indenter.{i}.{key}"))
    if "seeds" in data.get("grains", {}):
        for j in range(len(data["grains"]["seeds"])):
            moved = [[a + 10 * size for a in p] if k == j else p for k, p in enumerate(data["grains"]["seeds"])]
            out.append(("move", f"grains.seeds.{j}", [("grains.seeds", moved)]))
    return out


ALL = [(name, m) for name in SHIPPED for m in mutations(name)]
#: shipped cases without a point or region to move
NO_POINTS = {"double_grain", "polycrystal", "single_grain"} - {
    n for n, d in SHIPPED.items() if "seeds" in d.get("grains", {})
}


def delete(data: dict, path: str) -> dict:
    data = copy.deepcopy(data)
    node, parts = data, path.split(".")
    for p in parts[:-1]:
        node = node[int(p)] if isinstance(node, list) else node[p]
    del node[parts[-1]]
    return data


def refuse_to_start(*args, **kwargs):
    raise AssertionError("the run started on bad input")


def run_mutation(name: str, mutation: tuple) -> None:
    """Run ``icepd run`` on the mutated case and check the refusal (module docstring)."""
    kind, key, what = mutation
    with tempfile.TemporaryDirectory() as tmp, pytest.MonkeyPatch.context() as mp:
        import icepd.driver.background

        mp.setattr(icepd.driver.background, "start_background", refuse_to_start)
        tmp = Path(tmp)
        data = delete(SHIPPED[name], what) if kind == "delete" else SHIPPED[name]
        case = tmp / f"{name}.toml"
        case.write_text(tomli_w.dumps(data))
        sets = [
            a for path, value in (what if kind != "delete" else []) for a in ("--set", f"{path}={toml_value(value)}")
        ]
        err, out = io.StringIO(), io.StringIO()
        with contextlib.redirect_stderr(err), contextlib.redirect_stdout(out):
            code = main(["run", str(case), *sets, "--quiet", "--no-figures", "--out", str(tmp / "run")])
        err = err.getvalue()
        assert code == 2, (name, mutation, err)
        assert err.startswith("error: ") and err.count("\n") == 1, (name, mutation, err)
        assert "Traceback" not in err + out.getvalue()
        named = err[len("error: ") :].split(": ", 1)[0]
        assert key == named or key.startswith(named + ".") or named.startswith(key + "."), (name, mutation, err)
        assert sorted(p.name for p in tmp.iterdir()) == [case.name]  # no run directory, nothing else


def test_every_shipped_case_has_mutations_of_each_kind():
    """The generator covers each kind of mistake the issue names, on every shipped case."""
    for name in SHIPPED:
        ms = mutations(name)
        assert {m[0] for m in ms} == {"delete", "set", "move"} or name in NO_POINTS, name
        assert any(v != v for m in ms if m[0] == "set" for _, v in m[2] if isinstance(v, float)), name  # NaN
    assert {m[1] for _, m in ALL} >= {"bc.1.at", "precrack.0.start", "grains.seeds.0", "indenter.0.center"}


@settings(max_examples=80, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow])
@given(st.sampled_from(ALL))
def test_mutated_shipped_cases(example):
    run_mutation(*example)


@pytest.mark.slow
@settings(max_examples=800, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow])
@given(st.sampled_from(ALL))
def test_mutated_shipped_cases_many(example):
    run_mutation(*example)


def test_points_outside_the_plate_every_one():
    """Every point and region moved outside the plate, of every shipped case (not a sample)."""
    moves = [(name, m) for name, m in ALL if m[0] == "move"]
    assert len(moves) >= 30
    for name, m in moves:
        run_mutation(name, m)


def test_subprocess_slip_of_units(tmp_path):
    """The issue's command as a user types it: exit 2, one line naming bc.1.at and the distance, nothing written."""
    import subprocess
    import sys

    r = subprocess.run(
        [sys.executable, "-m", "icepd.cli", "run", str(ROOT / "cases" / "uniaxial.toml"), "--set", "bc.1.at=[5.0,5.0]"],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert r.returncode == 2 and r.stderr.startswith("error: bc.1.at: [5, 5] (m) lies 7.057 m"), r.stderr
    assert "cells" in r.stderr and "Traceback" not in r.stderr and r.stderr.count("\n") == 1
    assert list(tmp_path.iterdir()) == []


# ---------------------------------------------------------------- the geometry behind the checks

HOLED = {
    "plate": {"lx": 1.0e-3, "ly": 0.6e-3},
    "grid": {"nx": 20, "ny": 12},
    "solver": {"kind": "static"},
    "bc": [
        {"type": "fixed", "edge": "bottom", "components": ["y"]},
        {"type": "displacement", "edge": "right", "component": "x", "value": 1e-6},
        {"type": "traction", "edge": "top", "component": "y", "value": 1e6},
    ],
    "cutout": [{"shape": "circle", "center": [0.5e-3, 0.3e-3], "radius": 0.17e-3}],
}


def holed_lattice():
    from icepd.core.geometry import cutout_shapes
    from icepd.model.bc import required_layers
    from icepd.model.lattice import make_lattice

    case = case_from_dict(HOLED)
    p, g = case.plate, case.grid
    lat = make_lattice(p.lx, p.ly, g.nx, g.ny, case.horizon, 1.0, required_layers(case), cutouts=cutout_shapes(case))
    return case, lat


def test_plate_nodes_are_the_lattice_nodes():
    """The checks' node sets (built from the case alone) are exactly the lattice's: the real nodes
    less the hole, and the virtual layers of the held and driven edges less the hole."""
    case, lat = holed_lattice()
    nodes = PlateNodes(case)
    x, y = lat.coordinates
    _, _, real = nodes.window(0, case.grid.nx - 1, 0, case.grid.ny - 1)
    assert np.array_equal(real, lat.real[lat.offset_y : lat.offset_y + 12, lat.offset_x : lat.offset_x + 20])
    assert 0 < np.count_nonzero(~real)  # the hole removed nodes
    for edge in ("bottom", "right"):
        vx, vy = nodes.virtual[edge]
        mask = lat.layer_mask(edge) & lat.exists
        assert sorted(zip(vx.tolist(), vy.tolist())) == sorted(zip(x[mask].tolist(), y[mask].tolist()))
    assert set(nodes.virtual) == {"bottom", "right"}


@settings(max_examples=200, deadline=None, derandomize=True)
@given(st.floats(-1.5e-3, 2.5e-3), st.floats(-1.5e-3, 2.1e-3))
def test_cell_gap_is_the_distance_to_the_real_cells(px, py):
    """The windowed search finds the exact distance (m) to the nearest real node's cell, the
    brute-force minimum over every real node of the lattice (points in the hole, outside the
    plate, on the rim), to 1e-12 m (round-off of the differences of m-sized numbers)."""
    case, lat = holed_lattice()
    x, y = lat.coordinates
    xs, ys = x[lat.real], y[lat.real]
    h = 0.5 * lat.dx
    brute = np.hypot(np.maximum(np.abs(px - xs) - h, 0.0), np.maximum(np.abs(py - ys) - h, 0.0)).min()
    gap, node = PlateNodes(case).cell_gap([px, py])
    assert gap == pytest.approx(brute if brute > 1e-9 * lat.dx else 0.0, abs=1e-12)
    assert node is not None


def test_pin_holds_the_nearest_real_node():
    """A pin on the held bottom edge, between two node columns (the shipped uniaxial set-up), holds
    a real node: the nearest, of the equally near ones the smallest x.  Before, the nearest
    existing node was taken, and the first of the equally near ones was in the virtual layer."""
    from conftest import UNIAXIAL
    from icepd.model.bc import condition_mask, required_layers
    from icepd.model.lattice import REGION_REAL, make_lattice

    case = case_from_dict(UNIAXIAL)
    p, g = case.plate, case.grid
    lat = make_lattice(p.lx, p.ly, g.nx, g.ny, case.horizon, 1.0, required_layers(case))
    pin = condition_mask(lat, case.bc[1])
    (iy, ix), x, y = np.argwhere(pin)[0], *lat.coordinates
    assert np.count_nonzero(pin) == 1 and lat.region[iy, ix] == REGION_REAL
    assert (x[iy, ix], y[iy, ix]) == pytest.approx((0.5e-3 - 0.5 * lat.dx, 0.5 * lat.dx), abs=1e-15)
