"""Ice-induced vibration measures (analysis/vibration.py): known signals give their amplitude,
frequency and regime; a compliant run reports them; the regime map draws; bad input is refused."""

from __future__ import annotations

import copy
import math

import numpy as np
import pytest

from icepd.analysis.vibration import spectral_peak, vibration_measures, vibration_regime
from icepd.case import case_from_dict
from icepd.driver.runner import run
from icepd.figures.vibration import regime_map_plot
from icepd.studies.sweep import _fmt
from test_structure import CRUSH as CRUSH_1500

F_N = 500.0  # Hz
K = 9.87e6  # N/m
V = 0.5  # m/s
T = np.arange(0.0, 0.04, 2e-6)  # 40 ms: 20 periods of f_n, sampled every 2 us


def test_lock_in_signal():
    """A harmonic response at f_n whose velocity amplitude is the ice speed (the velocity criterion)
    and a load at f_n: lock-in, amplitude and velocity ratio exact to the sampling (measured
    amplitude error 1e-9 relative, velocity ratio 1.0000)."""
    a = V / (2 * math.pi * F_N)
    q = -2e-4 + a * np.sin(2 * math.pi * F_N * T)
    dq = a * 2 * math.pi * F_N * np.cos(2 * math.pi * F_N * T)
    load = 2e3 + 5e2 * np.sin(2 * math.pi * F_N * T + 0.3)
    m = vibration_measures(T, load, q, dq, F_N, K, V)
    assert m["regime"] == "lock-in"
    assert m["amplitude"] == pytest.approx(a, rel=1e-6)
    assert m["velocity_ratio"] == pytest.approx(1.0, rel=1e-6)
    assert m["load_frequency"] == pytest.approx(F_N, rel=0.02)
    assert m["load_frequency_ratio"] == pytest.approx(1.0, rel=0.02)
    assert m["response_frequency"] == pytest.approx(F_N, rel=0.02)
    assert m["static_deflection"] == pytest.approx(2e3 / K, rel=1e-3)
    assert m["ice_speed"] == V


def test_intermittent_signal():
    """A saw-tooth at 0.4 f_n (4 cycles in the settled window): the load builds up over 95% of each cycle while the structure is
    pushed back with it (q = -F / k), then drops in 5% while the structure springs towards the ice
    at 19 x the speed it was pushed back: intermittent, the load's frequency f_n / 5."""
    f = 0.4 * F_N
    phase = (T * f) % 1.0
    rise = 0.95
    load = np.where(phase < rise, phase / rise, (1.0 - phase) / (1.0 - rise)) * 4e3
    q = -load / K
    dq = np.gradient(q, T)
    v_back = 4e3 / K / (rise / f)  # m/s: how fast the structure is pushed back
    m = vibration_measures(T, load, q, dq, F_N, K, v_back)
    assert m["regime"] == "intermittent"
    assert m["load_frequency"] == pytest.approx(f, rel=0.02)
    assert m["speed_ratio"] == pytest.approx(rise / (1 - rise), rel=0.05)


def test_continuous_signal():
    """A load random about its mean and a structure that follows it quasi-statically plus a small
    ring at f_n (velocity amplitude 2% of v): continuous crushing."""
    rng = np.random.default_rng(1)
    load = 2e3 + 2e2 * rng.standard_normal(len(T))
    a = 0.02 * V / (2 * math.pi * F_N)
    q = -load.mean() / K + a * np.sin(2 * math.pi * F_N * T)
    dq = a * 2 * math.pi * F_N * np.cos(2 * math.pi * F_N * T)
    m = vibration_measures(T, load, q, dq, F_N, K, V)
    assert m["regime"] == "continuous"
    assert m["velocity_ratio"] == pytest.approx(0.02, rel=1e-3)


def test_regime_rules_at_their_edges():
    """The thresholds: 15% around f_n and half the ice speed for lock-in."""
    base = {"load_frequency_ratio": 1.0, "velocity_ratio": 0.6, "speed_ratio": 0.6}
    assert vibration_regime(base) == "lock-in"
    assert vibration_regime({**base, "load_frequency_ratio": 1.2}) == "continuous"
    assert vibration_regime({**base, "velocity_ratio": 0.4}) == "continuous"
    assert vibration_regime({**base, "load_frequency_ratio": 0.5, "speed_ratio": 2.0}) == "intermittent"
    assert vibration_regime({**base, "load_frequency_ratio": None}) == "continuous"


def test_spectral_peak_ignores_the_record_length_bins():
    """A 3 kHz ripple on a ramp: the peak is the ripple's, not the ramp's lowest bins."""
    signal = 1e3 * T + np.sin(2 * math.pi * 3e3 * T)
    assert spectral_peak(signal, 2e-6) == pytest.approx(3e3, rel=0.01)
    assert spectral_peak(signal[:10], 2e-6) is None


@pytest.mark.parametrize(("f_n", "k", "v"), [(0.0, K, V), (F_N, -1.0, V), (F_N, K, 0.0)])
def test_bad_input_is_refused(f_n, k, v):
    with pytest.raises(ValueError, match="must be > 0"):
        vibration_measures(T, T, T, T, f_n, k, v)


# the shipped compliant_indenter case, shorter (test_structure's), 800 steps
CRUSH = {**CRUSH_1500, "solver": {**CRUSH_1500["solver"], "steps": 800}}


def test_a_compliant_run_reports_its_response():
    """The summary of a run with a structure has the measures of its own history over the
    settled half: the amplitude is sqrt(2) x the rms of q about its mean there, the ice speed is
    the ice's (1 m/s: its initial and edge speed, not their sum), the regime one of the three."""
    case = case_from_dict(copy.deepcopy(CRUSH))
    res = run(case)
    s, h = res.summary, res.history
    t, q = np.asarray(h["time"]), np.asarray(h["indenter_0_structure_displacement"])
    window = t >= s["structure_window"]
    assert s["structure_window"] == pytest.approx(0.5 * t[-1], abs=1e-12)
    assert s["structure_ice_speed"] == pytest.approx(1.0)
    assert s["structure_amplitude"] == pytest.approx(math.sqrt(2) * q[window].std(), rel=1e-12)
    assert s["structure_amplitude"] > 0
    assert s["structure_regime"] in ("lock-in", "intermittent", "continuous")
    assert s["structure_static_deflection"] == pytest.approx(
        np.mean(np.asarray(h["indenter_0_load"])[window]) / res.model.contact.indenters[0].structure.stiffness
    )


def test_regime_map_draws_the_rows(tmp_path):
    rows = [
        {
            "structure_ice_speed": v,
            "structure_amplitude": a,
            "structure_load_frequency_ratio": r,
            "structure_velocity_ratio": vr,
            "structure_regime": g,
            "mean_pressure": 1.5e6,
        }
        for v, a, r, vr, g in [
            (0.1, 2e-4, 0.3, 2.0, "intermittent"),
            (0.5, 1e-4, 1.0, 1.0, "lock-in"),
            (2.0, 1e-6, None, 0.01, "continuous"),
        ]
    ]
    path = regime_map_plot(rows, tmp_path / "regime_map.png")
    assert path is not None and path.stat().st_size > 10_000
    assert regime_map_plot(rows[:1], tmp_path / "one.png") is None


def test_list_values_name_sweep_runs_without_brackets():
    assert _fmt([0.5, -0.05]) == "0.5_-0.05"
    assert _fmt(0.25) == "0.25"


def test_contact_ringing_far_above_f_n_is_not_the_load_frequency():
    """A 100 kHz ripple (a node ringing on the penalty) ten times the size of a 300 Hz load
    oscillation: the load frequency is the 300 Hz one, the ripple lies beyond 5 f_n."""
    load = 2e3 + 50 * np.sin(2 * math.pi * 300 * T) + 500 * np.sin(2 * math.pi * 1e5 * T)
    q = -load / K
    m = vibration_measures(T, load, q, np.gradient(q, T), F_N, K, V)
    assert m["load_frequency"] == pytest.approx(300, rel=0.02)
    assert spectral_peak(load, 2e-6) == pytest.approx(1e5, rel=0.01)
