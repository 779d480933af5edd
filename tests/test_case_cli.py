"""Case validation, overrides, and the command line end to end."""

import json
import math
from pathlib import Path

import h5py
import meshio
import numpy as np
import pytest

from conftest import UNIAXIAL
from icepd.case import CaseError, apply_overrides, case_from_dict, dump_toml, load_case
from icepd.cli import main

ROOT = Path(__file__).resolve().parents[1]

TINY_DYNAMIC = """
name = "tiny"
[plate]
lx = 1.0e-3
ly = 1.0e-3
[grid]
nx = 12
ny = 12
[material]
model = "isotropic"
[solver]
kind = "dynamic"
dt = 2.0e-9
steps = 40
history_every = 10
[[bc]]
type = "velocity"
edge = "left"
component = "x"
value = -1.0
[[bc]]
type = "velocity"
edge = "right"
component = "x"
value = 1.0
[[precrack]]
start = [0.5e-3, 1.0e-3]
end = [0.5e-3, 0.8e-3]
"""


def write(tmp_path, text, name="case.toml"):
    path = tmp_path / name
    path.write_text(text)
    return path


BAD = [
    (TINY_DYNAMIC.replace("ly = 1.0e-3\n", ""), "plate.ly"),  # missing key
    ("[plate]\nlx = 1.0\nly = 1.0\n", "[grid]"),  # missing table
    (TINY_DYNAMIC.replace("nx = 12", "nx = 12\nnz = 4"), "grid.nz"),  # unknown key
    (TINY_DYNAMIC.replace("nx = 12", 'nx = "twelve"'), "grid.nx"),  # wrong type
    (TINY_DYNAMIC.replace("nx = 12", "nx = 12.5"), "grid.nx"),  # float for an integer
    (TINY_DYNAMIC.replace("lx = 1.0e-3", "lx = -1.0e-3"), "plate.lx"),  # negative size
    (TINY_DYNAMIC.replace("[grid]", "[grid]\nhorizon_factor = 0.5"), "grid.horizon_factor"),  # horizon < dx
    (TINY_DYNAMIC.replace('model = "isotropic"', 'model = "isotropic"\ngbc = 0.0'), "material.gbc"),  # gbc <= 0
    (TINY_DYNAMIC.replace('kind = "dynamic"', 'kind = "quasi"'), "solver.kind"),  # not allowed
    (TINY_DYNAMIC.replace("dt = 2.0e-9\n", ""), "solver.dt"),  # missing for dynamic
    (TINY_DYNAMIC.replace("dt = 2.0e-9", "dt = 1.0e-6"), "solver.dt"),  # above the stability bound
    (TINY_DYNAMIC.replace('edge = "left"', 'edge = "west"'), "bc.0.edge"),
    (TINY_DYNAMIC.replace("ny = 12", "ny = 13"), "grid.ny"),  # non-square cells
    (TINY_DYNAMIC + "\n[grains]\ncount = 3\n", "grains"),  # grains need the ice model
    ("[plate\nlx = 1", "not valid TOML"),
]


@pytest.mark.parametrize("text,key", BAD)
def test_bad_case_files_exit_2_naming_the_key(tmp_path, capsys, text, key):
    case = write(tmp_path, text)
    out = tmp_path / "run"
    code = main(["run", str(case), "--out", str(out), "--quiet"])
    err = capsys.readouterr().err
    assert code == 2
    assert key in err and err.startswith("error:")
    assert not out.exists()
    assert not any(p.name.startswith(".run") for p in tmp_path.iterdir())


def test_missing_case_file_exit_2(tmp_path, capsys):
    assert main(["info", str(tmp_path / "nope.toml")]) == 2
    assert "not found" in capsys.readouterr().err


def test_override_and_resolved_case_round_trip(tmp_path):
    path = write(tmp_path, TINY_DYNAMIC)
    case = load_case(path, ["grid.nx=20", "grid.ny=20", "bc.1.value=2.5", "solver.kinematics=linear"])
    assert case.grid.nx == 20 and case.bc[1].value == 2.5 and case.solver.kinematics == "linear"
    assert case.horizon == pytest.approx(3.015 * 1e-3 / 20)  # horizon follows dx
    again = case_from_dict(__import__("tomllib").loads(case.to_toml()))
    assert again.to_dict() == case.to_dict()
    with pytest.raises(CaseError, match="bc.5"):
        load_case(path, ["bc.5.value=1"])
    with pytest.raises(CaseError, match="KEY=VALUE"):
        apply_overrides({}, ["grid.nx"])


def test_run_end_to_end_outputs_open(tmp_path, capsys):
    case = write(tmp_path, TINY_DYNAMIC)
    out = tmp_path / "run"
    assert main(["run", str(case), "--out", str(out), "--quiet"]) == 0
    printed = capsys.readouterr().out
    assert "million bond updates per second" in printed and str(out) in printed
    summary = json.loads((out / "summary.json").read_text())
    for key in ("kind", "nodes", "bonds", "wall_seconds", "bond_updates_per_second"):
        assert key in summary
    assert summary["kind"] == "dynamic" and summary["bond_updates_per_second"] > 0
    with h5py.File(out / "result.h5") as f:
        n = f["x"].shape[0]
        assert f["x"].shape == (n, 2) and f["u"].shape == (n, 2) and f["v"].shape == (n, 2)
        assert f["damage"].shape == (n,) and n == summary["nodes"]
        hist = f["history"]
        for key in ("time", "kinetic_energy", "elastic_energy", "external_work", "broken_bonds"):
            assert len(hist[key]) == 5
        assert "[grid]" in f.attrs["case"]
        driven = f["region"][()] == 1
        assert np.allclose(f["v"][()][driven, 0], -1.0)
    mesh = meshio.read(out / "fields.vtu")
    assert mesh.points.shape == (n, 3) and "damage" in mesh.point_data
    assert (out / "case.toml").is_file() and (out / "damage.png").is_file()
    assert main(["plot", str(out)]) == 0


def test_static_run_summary(tmp_path):
    path = write(tmp_path, dump_toml({**UNIAXIAL, "grid": {"nx": 20, "ny": 20}}))
    out = tmp_path / "static"
    assert main(["run", str(path), "--out", str(out), "--quiet", "--no-figures"]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["kind"] == "static" and summary["converged"] is True
    assert summary["iterations"] > 0 and summary["residual"] < 1e-8


def test_info_json_and_setup_plot(tmp_path, capsys):
    case = write(tmp_path, TINY_DYNAMIC)
    png = tmp_path / "setup.png"
    assert main(["info", str(case), "--json", "--plot", str(png)]) == 0
    data = json.loads(capsys.readouterr().out)
    for key in ("nodes", "bonds", "dt_stable", "memory_bytes"):
        assert data[key] > 0
    assert data["nodes"] == 12 * 18 and png.stat().st_size > 1000


def test_failed_run_leaves_no_complete_looking_directory(tmp_path, monkeypatch):
    """A write that fails half-way (after result.h5, at fields.vtu) removes the partial directory and
    leaves an earlier run directory at ``out`` as it was.  The fake writer records that it was reached
    and what the partial directory held then, so the test fails if the run stops earlier (any other
    RuntimeError) or if nothing had been written that the clean-up had to remove."""
    import icepd.output.run_dir as io

    seen = []

    def boom(path, result):
        seen.append(sorted(p.name for p in path.parent.iterdir()))
        raise RuntimeError("disk full")

    monkeypatch.setattr(io, "write_vtu", boom)
    case = load_case(write(tmp_path, TINY_DYNAMIC))
    out = tmp_path / "run"
    with pytest.raises(RuntimeError, match="disk full"):
        __import__("icepd").run(case, out)
    assert seen == [["case.toml", "result.h5"]]  # reached the VTU after the other files
    assert not out.exists() and list(tmp_path.glob(".run*")) == []
    out.mkdir()  # an earlier run directory: kept, untouched, when the rewrite fails
    (out / "summary.json").write_text("{}")
    with pytest.raises(RuntimeError, match="disk full"):
        __import__("icepd").run(case, out)
    assert len(seen) == 2 and [p.name for p in out.iterdir()] == ["summary.json"]
    assert (out / "summary.json").read_text() == "{}" and list(tmp_path.glob(".run*")) == []


@pytest.mark.parametrize(
    "name, layered_edges", [("uniaxial.toml", ("bottom",)), ("notched_plate.toml", ("left", "right"))]
)
def test_shipped_cases_build_as_documented(name, layered_edges, capsys):
    """The README's two cases pass every build-time check of ``icepd info`` (time step, conditions),
    and what it reports is computed here independently: nodes = real nodes plus 3 virtual layers per
    held or driven edge (none under a traction); 28 bonds per interior node (lattice points within
    3.015 dx); Eq 7's s0 = sqrt(4 pi Gc / (9 E delta)) to 1e-12; the pre-cracks remove bonds only
    where there are pre-cracks; and the shipped dt lies below the stability bound."""
    case = load_case(ROOT / "cases" / name)
    assert main(["info", str(ROOT / "cases" / name), "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    nx, ny = case.grid.nx, case.grid.ny
    extra_x = 3 * sum(e in ("left", "right") for e in layered_edges)
    extra_y = 3 * sum(e in ("bottom", "top") for e in layered_edges)
    assert d["real_nodes"] == nx * ny and d["nodes"] == (nx + extra_x) * (ny + extra_y)
    m = case.grid.horizon_factor
    family = sum(1 for i in range(-3, 4) for j in range(-3, 4) if 0 < i * i + j * j <= m * m)
    assert d["bonds_per_interior_node"] == family == 28
    s0 = math.sqrt(4.0 * math.pi * case.material.Gc / (9.0 * case.material.E * case.horizon))
    assert d["s0_interior"] == pytest.approx(s0, rel=1e-12)
    assert (d["precrack_bonds_removed"] > 0) == bool(case.precrack)
    if case.solver.kind == "dynamic":
        assert 0 < d["dt"] == case.solver.dt < d["dt_stable"]


def test_precision_key(tmp_path, capsys):
    case = load_case(write(tmp_path, TINY_DYNAMIC), ["solver.precision=float32"])
    assert case.solver.precision == "float32"
    result = __import__("icepd").run(case, None)
    assert result.summary["kind"] == "dynamic" and np.all(np.isfinite(result.u))
    static = write(tmp_path, dump_toml({**UNIAXIAL, "grid": {"nx": 20, "ny": 20}}), "static.toml")
    assert main(["info", str(static), "--set", "solver.precision=float32"]) == 2
    assert "solver.tolerance" in capsys.readouterr().err
