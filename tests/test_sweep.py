"""Sweeps on a local Dask cluster: runs, restarts, isolated failures."""

import csv
from pathlib import Path

import pytest

from icepd.case import CaseError
from icepd.cli import main
from icepd.studies.sweep import load_sweep, run_sweep

CASE = Path(__file__).resolve().parents[1] / "cases" / "fracture.toml"


def sweep_file(tmp_path, nx_values, extra=""):
    text = f"""
case = "{CASE}"
out = "{tmp_path / "sweep"}"
[parameters]
"material.gbc" = [0.5, 2.0]
"grid.nx" = {nx_values}
[follow]
"grid.ny" = "grid.nx"
[set]
"solver.steps" = 20
"solver.history_every" = 10
[montage]
rows = "grid.nx"
cols = "material.gbc"
{extra}"""
    path = tmp_path / "sweep.toml"
    path.write_text(text)
    return path


def read_table(path):
    with open(path) as f:
        return list(csv.DictReader(f))


def test_sweep_runs_restarts_and_isolates_failures(tmp_path):
    # grid.nx = 1 is invalid (must be >= 2): those runs fail alone
    spec = load_sweep(sweep_file(tmp_path, "[24, 1]"))
    report = run_sweep(spec, workers=2, quiet=True)
    assert report["runs"] == 4 and report["done"] == 2 and report["failed"] == 2
    rows = read_table(report["csv"])
    assert [r["status"] for r in rows].count("done") == 2
    bad = [r for r in rows if r["grid.nx"] == "1"]
    assert all(r["status"] == "failed" and "grid.nx" in r["error"] for r in bad)
    good = [r for r in rows if r["status"] == "done"]
    assert all(float(r["gb_bond_share"]) > 0 and int(r["nodes"]) > 0 for r in good)
    assert Path(report["montage"]).is_file()
    # started again: the finished runs are not redone, the failed ones are tried again
    again = run_sweep(spec, workers=1, quiet=True)
    assert again["redone"] == 2 and again["done"] == 2
    assert [r["status"] for r in read_table(again["csv"]) if r["grid.nx"] == "24"] == ["cached", "cached"]


def test_bad_sweep_file(tmp_path, capsys):
    path = sweep_file(tmp_path, "[24]", extra="[bogus]\nx = 1\n")
    with pytest.raises(CaseError, match="bogus"):
        load_sweep(path)
    assert main(["sweep", str(path)]) == 2
    assert "bogus" in capsys.readouterr().err
