"""Checkpoint and resume: a stopped dynamic run continues to the same result.h5, bit for bit."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import h5py
import numpy as np
import pytest

import icepd
from icepd.case import dump_toml
from icepd.cli import main
from icepd.driver.resume import for_run
from icepd.driver.runner import run
from icepd.solvers import checkpoint

ROOT = Path(__file__).resolve().parents[1]
FRACTURE = ROOT / "cases" / "fracture.toml"
# 40 x 40 nodes, edges pulled at 5 m/s: bonds break from step 140 on (s0 = 5.8e-4 < v0/c_p = 1.5e-3)
SMALL = [
    "grid.nx=40",
    "grid.ny=40",
    "solver.steps=400",
    "solver.history_every=20",
    "bc.0.value=-5.0",
    "bc.1.value=5.0",
    "output.figures=false",
    "output.vtu=false",
]


def small_case(*extra):
    return icepd.load_case(FRACTURE, [*SMALL, *extra])


def datasets(path: Path) -> dict:
    """Every dataset of an HDF5 file by its path, and the file's ``case`` attribute."""
    out = {}
    with h5py.File(path) as f:
        f.visititems(lambda name, obj: out.__setitem__(name, obj[()]) if isinstance(obj, h5py.Dataset) else None)
        out["@case"] = f.attrs["case"]
    return out


def assert_same_results(a: Path, b: Path) -> int:
    """result.h5 of run directories ``a`` and ``b``: the same datasets, dtypes and values (NaN = NaN)."""
    da, db = datasets(a / "result.h5"), datasets(b / "result.h5")
    assert da.keys() == db.keys()
    for key in da:
        x, y = np.asarray(da[key]), np.asarray(db[key])
        assert x.dtype == y.dtype and x.shape == y.shape, key
        assert np.array_equal(x, y, equal_nan=x.dtype.kind == "f"), f"{key} differs"
    return len(da)


def signal_at(step: int, signum: int):
    """An observer that sends ``signum`` to this process at history step ``step``."""

    def observer(model, state):
        if state.step == step:
            os.kill(os.getpid(), signum)
        return {}

    return observer


class PeakKinetic:
    """A stateful observer (state between calls): the running maximum of the kinetic energy."""

    def __init__(self):
        self.peak, self.calls = 0.0, 0

    def __call__(self, model, state):
        self.peak, self.calls = max(self.peak, state.kinetic_energy), self.calls + 1
        return {"peak_kinetic": self.peak, "observer_calls": self.calls}

    def checkpoint_state(self) -> dict:
        return {"peak": self.peak, "calls": self.calls}

    def restore_state(self, d: dict) -> None:
        self.peak, self.calls = d["peak"], d["calls"]


def test_save_load_round_trip(tmp_path):
    path = tmp_path / "c" / "checkpoint.h5"
    arrays = {
        "u": np.random.default_rng(0).normal(size=(2, 3, 4)),
        "code": np.arange(12, dtype=np.uint16),
        "u32": np.ones((2, 2), dtype=np.float32),
        "empty": np.zeros((0, 2)),
    }
    scalars = {"work": 0.1 + 0.2, "count": 7, "flag": True, "big": 2**40, "np": np.float32(1.5), "none": None}
    history = {"step": [0, 10, 20], "time": [0.0, 1e-8, 2e-8], "f32": [np.float32(0.25)], "empty": []}
    parts = {"contact": {"force": np.array([1.0, -2.0]), "label": 'indenter ü\n"q"', "nested": {"k": [1.5, 2.5]}}}
    snaps = [{"step": 10, "u": np.zeros((2, 3, 4))}, {"step": 20, "u": np.ones((2, 3, 4))}]
    checkpoint.save(path, arrays, scalars, history, {"step": 20, "case_toml": "x = 1"}, parts=parts, snapshots=snaps)
    checkpoint.save(path, arrays, scalars, history, {"step": 30}, parts=parts, snapshots=snaps)  # replaced
    assert sorted(p.name for p in path.parent.iterdir()) == ["checkpoint.h5"]  # no temporary left
    ck = checkpoint.load(path)
    assert ck.step == 30 and checkpoint.read_meta(path)["step"] == 30
    for k, a in arrays.items():
        assert ck.arrays[k].dtype == a.dtype and np.array_equal(ck.arrays[k], a)
    assert ck.scalars == scalars and type(ck.scalars["count"]) is int and type(ck.scalars["np"]) is np.float32
    assert ck.history == history and type(ck.history["step"][0]) is int and type(ck.history["f32"][0]) is np.float32
    assert list(ck.history) == list(history)  # key order kept
    assert ck.parts["contact"]["label"] == parts["contact"]["label"]
    assert ck.parts["contact"]["nested"] == {"k": [1.5, 2.5]}
    assert [s["step"] for s in ck.snapshots] == [10, 20] and np.array_equal(ck.snapshots[1]["u"], snaps[1]["u"])
    with pytest.raises(ValueError, match="cannot store"):
        checkpoint.save(path, {"bad": object()}, {}, {}, {"step": 1})
    assert checkpoint.load(path).step == 30  # a failed write leaves the previous checkpoint


@pytest.mark.parametrize("variant", ["float64", "float32-ramp"])
def test_interrupted_run_resumes_bit_for_bit(tmp_path, variant):
    """Stop by SIGTERM (float64, snapshots) or twice by SIGINT (float32, ramped layers, periodic
    checkpoints, a stateful observer): the resumed result.h5 equals the uninterrupted one."""
    if variant == "float64":
        extra, stops = ["solver.snapshot_every=100"], [(160, signal.SIGTERM)]
    else:
        extra = ["solver.precision=float32", "bc.0.ramp=2e-7", "bc.1.ramp=2e-7", "solver.checkpoint_every=30"]
        stops = [(240, signal.SIGINT), (320, signal.SIGINT)]
    case = small_case(*extra)
    straight = run(case, tmp_path / "straight", observers=[PeakKinetic()])
    assert straight.summary["broken_bonds"] > 0
    out = tmp_path / "stopped"
    with pytest.raises(checkpoint.Interrupted) as stop:
        run(case, out, observers=[PeakKinetic(), signal_at(stops[0][0], stops[0][1])])
    assert stop.value.step == stops[0][0] and stop.value.resume_command() == f"icepd run --resume {out}"
    assert not out.exists() and checkpoint.has_checkpoint(out)  # nothing that looks like a run directory
    assert not [p for p in tmp_path.iterdir() if ".partial-" in p.name]
    ck = checkpoint.load(checkpoint.checkpoint_path(out))
    assert ck.history["broken_bonds"][-1] > 0  # bonds broke before the stop: the codes are part of the state
    for step, signum in stops[1:]:
        with pytest.raises(checkpoint.Interrupted):
            run(case, out, resume=True, observers=[PeakKinetic(), signal_at(step, signum)])
    resumed = run(case, out, resume=True, observers=[PeakKinetic()])
    assert resumed.summary["resumed_from_step"] == stops[-1][0]
    assert not checkpoint.has_checkpoint(out) and not checkpoint.checkpoint_dir(out).exists()
    assert assert_same_results(tmp_path / "straight", out) > 30
    assert np.array_equal(straight.history["observer_calls"], resumed.history["observer_calls"])
    assert signal.getsignal(signal.SIGTERM) is signal.SIG_DFL  # handlers restored after the run


def test_participants_are_named_by_class():
    """Stateless observers do not shift the names under which stateful ones are saved."""
    a, b = PeakKinetic(), PeakKinetic()
    named = checkpoint.named_participants([signal_at(1, signal.SIGTERM), a, signal_at(2, signal.SIGTERM), b])
    assert list(named) == ["PeakKinetic", "PeakKinetic.1"] and named["PeakKinetic.1"] is b
    a.peak, a.calls = 2.5, 3
    states = checkpoint.participant_states(named)
    fresh = checkpoint.named_participants([PeakKinetic(), PeakKinetic()])
    checkpoint.restore_participants(fresh, states)
    assert (fresh["PeakKinetic"].peak, fresh["PeakKinetic"].calls) == (2.5, 3)
    with pytest.raises(ValueError, match="no saved state for 'PeakKinetic.2'"):
        checkpoint.restore_participants(checkpoint.named_participants([PeakKinetic()] * 3), states)


def test_periodic_checkpoints_by_steps_and_seconds(tmp_path):
    case = small_case("solver.checkpoint_every=100")
    ckpt = for_run(tmp_path / "r", case)
    assert [s for s in range(1, 400) if ckpt.due(s)] == [100, 200, 300]
    timed = checkpoint.Checkpointer(tmp_path / "x.h5", seconds=0.05)
    assert not timed.due(1)
    time.sleep(0.06)
    assert timed.due(2)


def test_resume_refusals(tmp_path, capsys):
    """A mismatching case, a complete run, no checkpoint, a fresh run over a stopped one: exit 2, key named."""
    case = small_case()
    out = tmp_path / "r"
    with pytest.raises(checkpoint.Interrupted):
        run(case, out, observers=[signal_at(100, signal.SIGTERM)])
    other = tmp_path / "other.toml"
    other.write_text(dump_toml(small_case("material.gbc=2.0").to_dict()))
    same = tmp_path / "same.toml"
    same.write_text(dump_toml(small_case("solver.checkpoint_every=50").to_dict()))
    cases = [
        (["run", str(other), "--resume", str(out), "--quiet"], "material.gbc: 2.0 in"),
        (["run", "--resume", str(out), "--set", "solver.steps=500", "--quiet"], "solver.steps"),
        (["run", "--resume", str(tmp_path / "nothing"), "--quiet"], "no checkpoint"),
        (["run", str(same), "--out", str(out), "--quiet"], "icepd run --resume"),
        (["run", "--resume", str(out), "--out", str(tmp_path / "elsewhere"), "--quiet"], "--out"),
        (["run", "--quiet"], "case: a case file is required"),
    ]
    for argv, message in cases:
        assert main(argv) == 2, argv
        err = capsys.readouterr().err
        assert message in err and "Traceback" not in err, (argv, err)
    assert not out.exists() and checkpoint.has_checkpoint(out)
    # the same case (only the checkpoint interval differs) resumes and completes
    assert main(["run", str(same), "--resume", str(out), "--quiet", "--no-figures"]) == 0
    assert (out / "summary.json").is_file()
    assert main(["run", "--resume", str(out), "--quiet"]) == 2
    assert "complete" in capsys.readouterr().err


def test_overwrite_starts_over_a_stopped_run(tmp_path, capsys):
    case_file = tmp_path / "small.toml"
    case_file.write_text(small_case().to_toml())
    out = tmp_path / "r"
    with pytest.raises(checkpoint.Interrupted):
        run(icepd.load_case(case_file), out, observers=[signal_at(100, signal.SIGTERM)])
    assert main(["run", str(case_file), "--out", str(out), "--overwrite", "--quiet", "--no-figures"]) == 0
    assert (out / "summary.json").is_file() and not checkpoint.checkpoint_dir(out).exists()
    assert "resumed_from_step" not in json.loads((out / "summary.json").read_text())


def test_resume_from_another_directory_with_a_grains_file(tmp_path, monkeypatch):
    """A case whose grains come from a CSV named relative to it resumes from any working directory."""
    from icepd.model import build_model
    from icepd.model.grains import save_grains_csv

    (tmp_path / "a").mkdir()
    (tmp_path / "b").mkdir()
    save_grains_csv(build_model(small_case()).polycrystal, tmp_path / "a" / "grains.csv")
    data = small_case().to_dict()
    data["grains"] = {"file": "grains.csv"}
    (tmp_path / "a" / "case.toml").write_text(dump_toml(data))
    monkeypatch.chdir(tmp_path / "a")
    with pytest.raises(checkpoint.Interrupted):
        run(icepd.load_case("case.toml"), "../run", observers=[signal_at(100, signal.SIGTERM)])
    monkeypatch.chdir(tmp_path / "b")
    assert main(["run", "--resume", "../run", "--quiet", "--no-figures"]) == 0
    assert main(["run", "../a/case.toml", "--out", "../straight", "--quiet", "--no-figures"]) == 0
    da, db = datasets(tmp_path / "run" / "result.h5"), datasets(tmp_path / "straight" / "result.h5")
    assert all(np.array_equal(da[k], db[k], equal_nan=np.asarray(da[k]).dtype.kind == "f") for k in da if k != "@case")


def test_static_runs_refuse_checkpoint_keys():
    with pytest.raises(icepd.case.CaseError, match="solver.checkpoint_every: checkpoints are written by dynamic"):
        icepd.load_case(ROOT / "cases" / "uniaxial.toml", ["solver.checkpoint_every=10"])


def test_sweep_run_resumes_from_checkpoint(tmp_path):
    """A sweep's run directory with a checkpoint and no summary.json continues from it."""
    from icepd.studies.sweep import run_one

    overrides = [*SMALL, "material.gbc=0.5"]
    run_dir = tmp_path / "runs" / "gbc-0.5"
    with pytest.raises(checkpoint.Interrupted):
        run(icepd.load_case(FRACTURE, overrides), run_dir, observers=[signal_at(200, signal.SIGTERM)])
    res = run_one(str(FRACTURE), overrides, str(run_dir))
    assert res["status"] == "done" and res["resumed_from_step"] == 200
    run(icepd.load_case(FRACTURE, overrides), tmp_path / "straight")
    assert_same_results(tmp_path / "straight", run_dir)


def test_sigterm_to_icepd_run_resumes_to_the_same_result(tmp_path):
    """`icepd run` killed by SIGTERM halfway (after its first checkpoint) exits 3 with the resume
    command; `icepd run --resume` then gives the uninterrupted run's result.h5."""
    case = small_case("solver.steps=1200", "solver.history_every=50", "solver.checkpoint_every=50")
    case_file = tmp_path / "small.toml"
    case_file.write_text(case.to_toml())
    out = tmp_path / "killed"
    cli = [sys.executable, "-m", "icepd.cli", "run"]
    proc = subprocess.Popen(
        [*cli, str(case_file), "--out", str(out), "--quiet", "--no-figures"],
        cwd=tmp_path,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    deadline = time.monotonic() + 120
    while not checkpoint.has_checkpoint(out) and proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.005)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == checkpoint.EXIT_INTERRUPTED, err
    assert f"resume with: icepd run --resume {out}" in err and "Traceback" not in err
    step = checkpoint.read_meta(checkpoint.checkpoint_path(out))["step"]
    assert 50 <= step < 1200 and not out.exists()
    done = subprocess.run(
        [*cli, "--resume", str(out), "--quiet", "--no-figures"],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert done.returncode == 0, done.stderr
    assert not checkpoint.checkpoint_dir(out).exists()
    run(icepd.load_case(case_file), tmp_path / "straight")
    assert assert_same_results(tmp_path / "straight", out) > 30
