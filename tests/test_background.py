"""The background process of ``icepd run`` (icepd.driver.background): same run directory with it,
without it, and when it fails; the plotting side never loads numba."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from icepd import cli
from icepd.driver import background, process
from icepd.driver.process import BackgroundError, BackgroundProcess
from test_case_cli import TINY_DYNAMIC

PNGS = ["damage.png", "displacement.png", "fracture_history.png", "history.png"]


def _run(tmp_path, name, monkeypatch, env=None):
    case = tmp_path / "tiny.toml"
    case.write_text(TINY_DYNAMIC)
    for key, value in (env or {}).items():
        monkeypatch.setenv(key, value)
    out = tmp_path / name
    assert cli.main(["run", str(case), "--out", str(out), "--quiet"]) == 0
    return out


def test_background_job_round_trip():
    proc = BackgroundProcess.start()
    if proc is None:
        pytest.skip("background process disabled here (one core or ICEPD_BACKGROUND=0)")
    with proc:
        assert proc.submit("no such job")
        with pytest.raises(BackgroundError, match="no such job"):
            proc.result()
        assert proc.usable  # a failed job leaves the process serving


def test_figures_same_with_and_without_background(tmp_path, monkeypatch):
    answered = []
    result = BackgroundProcess.result
    monkeypatch.setattr(BackgroundProcess, "result", lambda self: answered.append(result(self)) or answered[-1])
    with_bg = _run(tmp_path, "with", monkeypatch, {"ICEPD_BACKGROUND": "1"})
    if process.usable_cores() >= 2:  # drawn by the background process
        drawn = [a for a in answered if isinstance(a, list)]  # (another answer: a kernel warm-up's)
        assert len(drawn) == 1 and sorted(Path(p).name for p in drawn[0]) == PNGS
    without = _run(tmp_path, "without", monkeypatch, {"ICEPD_BACKGROUND": "0"})
    for out in (with_bg, without):
        assert sorted(p.name for p in out.glob("*.png")) == PNGS
        assert all((out / p).stat().st_size > 10_000 for p in PNGS)
    a, b = (json.loads((d / "summary.json").read_text()) for d in (with_bg, without))
    assert a["broken_bonds"] == b["broken_bonds"]
    assert not list(tmp_path.glob(".*partial*"))


def test_dead_background_process_falls_back(tmp_path, monkeypatch):
    """The figures are drawn in the run's own process when the background one is gone."""
    started = []

    def start_and_kill(**flags):
        proc = BackgroundProcess.__new__(BackgroundProcess)
        BackgroundProcess.__init__(
            proc,
            subprocess.Popen([sys.executable, "-c", "pass"], stdin=subprocess.PIPE, stdout=subprocess.PIPE, bufsize=0),
        )
        proc.proc.wait()
        started.append(proc)
        return proc

    monkeypatch.setattr(BackgroundProcess, "start", staticmethod(start_and_kill))
    out = _run(tmp_path, "fallback", monkeypatch)
    assert started and not started[0].usable
    assert sorted(p.name for p in out.glob("*.png")) == PNGS


def test_job_dying_midway_falls_back(tmp_path, monkeypatch):
    """A background process that exits without answering (crash mid-job): figures drawn here."""

    def start_mute(**flags):
        code = "import sys; sys.stdin.buffer.read(8); sys.exit(0)"
        return BackgroundProcess(
            subprocess.Popen([sys.executable, "-c", code], stdin=subprocess.PIPE, stdout=subprocess.PIPE, bufsize=0)
        )

    monkeypatch.setattr(BackgroundProcess, "start", staticmethod(start_mute))
    out = _run(tmp_path, "mute", monkeypatch)
    assert sorted(p.name for p in out.glob("*.png")) == PNGS


def test_plotting_modules_do_not_import_numba():
    code = (
        "import sys, icepd.figures.run, icepd.figures.contact, icepd.figures.strength, icepd.driver.background; "
        "background = sys.modules['icepd.driver.background']; background._prepare(); "
        "print('numba' in sys.modules)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


def test_disabled_by_environment(monkeypatch):
    monkeypatch.setenv(process.ENV_SWITCH, "0")
    assert BackgroundProcess.start() is None
    monkeypatch.setenv(process.ENV_SWITCH, "1")
    monkeypatch.setattr(process, "usable_cores", lambda: 1)
    assert BackgroundProcess.start() is None


def test_frames_round_trip():
    import io

    buf = io.BytesIO()
    payload = {"x": np.arange(5.0), "s": 'ü\n"q"'}
    process._write_frame(buf, payload)
    buf.seek(0)
    back = process._read_frame(buf)
    assert back["s"] == payload["s"] and np.array_equal(back["x"], payload["x"])
    with pytest.raises(EOFError):
        process._read_frame(io.BytesIO(b"\x00\x00"))


def test_jobs_answered_in_order_and_start_background(tmp_path):
    proc = BackgroundProcess.start(figures=False)
    if proc is None:
        pytest.skip("background process disabled here")
    with proc:
        assert proc.submit("no such job") and proc.submit("figures", {}, str(tmp_path), 1.0, 1.0, "")
        assert proc.pending == "no such job"
        with pytest.raises(BackgroundError, match="no such job"):
            proc.result()
        assert proc.pending == "figures"
        with pytest.raises(BackgroundError, match="figures"):  # empty data: the job fails, reported
            proc.result()
        assert proc.pending is None and proc.usable
    import icepd

    root = Path(__file__).resolve().parents[1]
    assert background.start_background(icepd.load_case(root / "cases" / "uniaxial.toml"), figures=False) is None
    from icepd.driver.warm_up import needs_warm_up, start_warm_up

    case = icepd.load_case(root / "cases" / "fracture.toml", ["grid.nx=20", "grid.ny=20"])
    dynamic = background.start_background(case, figures=False)
    with dynamic:
        assert dynamic.wait_ready(timeout=60) and dynamic.pending is None
        cold = needs_warm_up(case)
        assert start_warm_up(case, dynamic) == cold  # a job only on a cold cache
        assert dynamic.pending == ("warm_up" if cold else None)
        dynamic.settle()
        assert dynamic.pending is None and not needs_warm_up(case)


def test_hung_process_is_not_waited_for(monkeypatch):
    """A process that never answers: the ready wait gives up after its timeout, a job after
    JOB_TIMEOUT, and the process is killed (the caller then does the work itself).  No wall
    clock: the waits are the timeouts ``select`` was given, and the process sleeping 60 s must
    end killed (by SIGKILL), not by itself after its sleep."""
    import signal

    waits = []
    real_select = process.select.select
    monkeypatch.setattr(process.select, "select", lambda r, w, x, t: waits.append(t) or real_select(r, w, x, t))
    proc = BackgroundProcess(
        subprocess.Popen(
            [sys.executable, "-c", "import time; time.sleep(60)"],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            bufsize=0,
        )
    )
    assert proc.wait_ready(timeout=0.3) is False
    assert waits == [0.3] and proc.usable  # not ready yet is not a failure
    monkeypatch.setattr(process, "JOB_TIMEOUT", 0.3)
    assert proc.submit("figures", {}, "nowhere", 1.0, 1.0, "")
    with pytest.raises(BackgroundError, match="did not answer|never became ready"):
        proc.result()
    assert waits == [0.3, 0.3] and not proc.usable
    assert proc.proc.wait(timeout=30) == -signal.SIGKILL
    proc.close(wait=True)


def test_no_background_process_for_a_large_run():
    import icepd

    root = Path(__file__).resolve().parents[1]
    big = icepd.load_case(root / "cases" / "fracture.toml", ["grid.nx=6000", "grid.ny=6000"])
    assert background.start_background(big, figures=True) is None


def test_python_run_starts_and_closes_its_own_background_process(tmp_path, monkeypatch):
    """``icepd.run()`` from Python draws the figures in a background process of its own, as
    ``icepd run`` does, and closes it before it returns; ``background=None``: none started."""
    import icepd

    case_file = tmp_path / "tiny.toml"
    case_file.write_text(TINY_DYNAMIC)
    case = icepd.load_case(case_file)
    started, answered = [], []
    start, result = BackgroundProcess.start, BackgroundProcess.result
    monkeypatch.setattr(
        BackgroundProcess, "start", staticmethod(lambda **kw: started.append(start(**kw)) or started[-1])
    )
    monkeypatch.setattr(BackgroundProcess, "result", lambda self: answered.append(result(self)) or answered[-1])
    icepd.run(case, tmp_path / "api")
    assert sorted(p.name for p in (tmp_path / "api").glob("*.png")) == PNGS
    if process.usable_cores() >= 2:
        assert len(started) == 1 and started[0] is not None
        drawn = [a for a in answered if isinstance(a, list)]  # (another answer: a kernel warm-up's)
        assert len(drawn) == 1 and sorted(Path(p).name for p in drawn[0]) == PNGS
        assert started[0].proc.stdin.closed and started[0].proc.wait(timeout=30) == 0  # closed: it exits
    started.clear()
    icepd.run(case, tmp_path / "none", background=None)
    icepd.run(case, None)  # nothing to draw, a warm cache: nothing for a background process to do
    assert started == [] and sorted(p.name for p in (tmp_path / "none").glob("*.png")) == PNGS
