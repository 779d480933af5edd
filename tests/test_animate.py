"""Pictures over time: indenters drawn where they are (rigid motion, a compliant structure's q(t)),
``icepd animate``'s load panel with its markers at each frame's time, a run without indenters."""

from __future__ import annotations

import copy

import numpy as np
import pytest

from icepd.case import case_from_dict
from icepd.cli import main
from icepd.driver.runner import run
from icepd.figures.animate import AnimateError, RunFrames, animate_run
from icepd.figures.contact import body_offsets, draw_indenters
from icepd.figures.draw import _plt

# An elastic plate flying at 2 m/s into a flat face on a spring (m = 10 g, f_n = 5 kHz, 3% damping;
# the IMPACT case of test_structure): the face is pushed back by up to 46 um.
# Every step in the history, a snapshot every 70 steps (7 us).
COMPLIANT = {
    "plate": {"lx": 0.04, "ly": 0.02, "thickness": 0.01},
    "grid": {"nx": 40, "ny": 20},
    "material": {"model": "isotropic"},
    "solver": {
        "kind": "dynamic",
        "dt": 1.0e-7,
        "steps": 700,
        "breaking": False,
        "history_every": 1,
        "snapshot_every": 70,
        "initial_velocity": [-2.0, 0.0],
    },
    "indenter": [
        {
            "shape": "flat",
            "center": [0.0, 0.01],
            "width": 0.03,
            "depth": 0.01,
            "direction": [1.0, 0.0],
            "structure_mass": 0.01,
            "structure_frequency": 5.0e3,
            "structure_damping": 0.03,
        }
    ],
    "output": {"figures": False, "vtu": False},
}


@pytest.fixture(scope="module")
def compliant_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("animate") / "compliant"
    res = run(case_from_dict(copy.deepcopy(COMPLIANT)), out)
    return out, res


def _history(res) -> dict:
    return {k: np.asarray(v) for k, v in res.history.items()}


def test_frames_draw_the_compliant_body_displaced_by_q(compliant_run):
    """Each frame's patch is the face's base outline plus q(t) e, q the history's value at the
    snapshot's time (every step recorded: exact to 1e-12 mm).  Measured: q reaches -45.8 um
    (the face pushed away from the plate, e = +x); the frames' patches move by up to 45.7 um
    (bound 20 um) where the old drawing left them at the base."""
    out, res = compliant_run
    hist = _history(res)
    frames = RunFrames(out)
    try:
        ind = frames.indenters[0]
        assert ind.structure is not None and len(frames.snapshots) == 10  # steps 70, 140, ..., 700
        shifts = []
        for j, snap in enumerate(frames.snapshots):
            (patch,) = frames.draw(j)
            step = int(round(snap["time"] / 1e-7))
            q = hist["indenter_0_structure_displacement"][step]
            assert hist["time"][step] == pytest.approx(snap["time"], rel=1e-12)
            base = ind.outline(snap["time"]) * 1e3
            np.testing.assert_allclose(patch.get_xy(), base + np.array([q, 0.0]) * 1e3, rtol=0, atol=1e-12)
            shifts.append(np.abs(patch.get_xy() - base).max())
        assert np.min(hist["indenter_0_structure_displacement"]) < -30e-6
        assert max(shifts) > 20e-3  # mm: the body moved with its spring in the frames
    finally:
        frames.close()


def test_structure_displacement_is_interpolated_between_history_rows(compliant_run):
    """With the history every 25 steps (the snapshots' steps 70, 140, ... fall between rows) q is
    interpolated linearly to the snapshot time.  Measured: the interpolated q is within 0.044 um of the
    q of that step (bound 0.2 um); the nearest row alone is off by up to 1.29 um."""
    _, res = compliant_run
    hist = _history(res)
    coarse = {k: v[::25] for k, v in hist.items()}
    ind = res.model.contact.indenters
    q = hist["indenter_0_structure_displacement"]
    worst = nearest = 0.0
    for step in range(70, 701, 70):
        t = hist["time"][step]
        (off,) = body_offsets(ind, coarse, t)
        assert off[1] == 0.0
        worst = max(worst, abs(off[0] - q[step]))
        near = int(np.argmin(np.abs(coarse["time"] - t)))
        nearest = max(nearest, abs(coarse["indenter_0_structure_displacement"][near] - q[step]))
    assert worst < 0.2e-6
    assert nearest > 5 * worst


def test_rigid_bodies_move_with_their_prescribed_motion():
    """A rigid flat face at -5 m/s with a 10 us ramp is drawn at s(t) = v (t - T/2) after the ramp
    (exact), and needs no history: body_offsets is 0 for it."""
    from icepd.case.schema import IndenterSpec
    from icepd.model.rigid import indenter_from_spec

    spec = IndenterSpec(shape="flat", center=[0.04, 0.01], width=0.03, depth=0.01, velocity=[-5.0, 0.0], ramp=1e-5)
    ind = indenter_from_spec(spec, "indenter.0")
    plt = _plt()
    fig, ax = plt.subplots()
    try:
        (patch,) = draw_indenters(ax, [ind], 4e-5, history={"time": np.array([0.0, 1.0])})
        expected = np.vstack([ind.vertices, ind.vertices[:1]]) + np.array([-5.0 * (4e-5 - 0.5e-5), 0.0])
        np.testing.assert_allclose(patch.get_xy(), expected * 1e3, rtol=0, atol=1e-12)
        assert np.all(body_offsets([ind], None, 4e-5) == 0.0)
    finally:
        plt.close(fig)


def test_load_panel_marks_the_frame_time(compliant_run, tmp_path):
    """The second panel: each indenter's load with a marker at the frame's time (the history's load
    there), the structure's q on a twin axis with its marker; the GIF has one frame per snapshot."""
    out, res = compliant_run
    hist = _history(res)
    frames = RunFrames(out)
    try:
        assert frames.load_ax is not None and frames.q_ax is not None
        j = 1
        frames.draw(j)
        step = int(round(frames.snapshots[j]["time"] / 1e-7))
        marks = frames.marker_positions()
        (t_ms, f_kn), (tq_ms, q_mm) = marks["load"][0], marks["q"][0]
        assert t_ms == tq_ms == pytest.approx(hist["time"][step] * 1e3, rel=1e-12)
        assert f_kn == pytest.approx(hist["indenter_0_load"][step] / 1e3, rel=1e-9)
        assert q_mm == pytest.approx(hist["indenter_0_structure_displacement"][step] * 1e3, rel=1e-9)
        assert f_kn > 1.0  # the plate is on the face at 14 us: 1.39 kN
        assert "kN" in frames.load_ax.get_title() and "q =" in frames.load_ax.get_title()
    finally:
        frames.close()
    gif, png = tmp_path / "c.gif", tmp_path / "c.png"
    animate_run(out, gif, frame_png=png, frame=3)
    from PIL import Image

    with Image.open(gif) as im:
        assert im.n_frames == 10
    assert 0 < png.stat().st_size < 300_000
    with pytest.raises(AnimateError, match="--frame-index 10: the run has 10 snapshots"):
        animate_run(out, gif, frame_png=png, frame=10)
    assert main(["animate", str(out), "--frame", str(png), "--frame-index", "-11"]) == 2


def test_around_shows_the_ice_near_the_indenters(compliant_run):
    """``--around 0.005``: the view ends 5 mm in front of the face (at x = q); the other sides stay at
    the plate's (a quarter of its size past it); only the nodes in view (and dx beyond) are drawn."""
    out, res = compliant_run
    hist = _history(res)
    frames = RunFrames(out, around=0.005)
    try:
        frames.draw(-1)
        q = hist["indenter_0_structure_displacement"][-1]
        assert frames.ax.get_xlim() == pytest.approx((-9.25, (q + 0.005) * 1e3), abs=1e-9)
        assert frames.ax.get_ylim() == pytest.approx((-4.25, 24.25), abs=1e-9)
        (dots,) = frames.ax.collections
        x = frames.x[:, 0] + frames.snapshots[-1]["u"][:, 0]
        assert len(dots.get_offsets()) == np.count_nonzero(x < q + 0.006) < 200
    finally:
        frames.close()
    with pytest.raises(AnimateError, match="--around -1.0: give a distance > 0"):
        RunFrames(out, around=-1.0)


def test_run_without_indenters_has_one_panel(tmp_path):
    """No indenter: the damage map alone (and its colour bar), as before."""
    data = {
        "plate": {"lx": 0.02, "ly": 0.01, "thickness": 0.01},
        "grid": {"nx": 20, "ny": 10},
        "material": {"model": "isotropic"},
        "solver": {"kind": "dynamic", "dt": 1.0e-7, "steps": 40, "snapshot_every": 20, "history_every": 10},
        "bc": [{"type": "velocity", "edge": "right", "component": "x", "value": 1.0}],
        "output": {"figures": False, "vtu": False},
    }
    out = tmp_path / "plain"
    run(case_from_dict(data), out)
    frames = RunFrames(out)
    try:
        assert frames.load_ax is None and frames.q_ax is None
        assert frames.draw(-1) == []
        assert len(frames.fig.axes) == 2  # the map and its colour bar
    finally:
        frames.close()
    with pytest.raises(AnimateError, match="for a run with indenters .* has none"):
        RunFrames(out, around=0.01)
