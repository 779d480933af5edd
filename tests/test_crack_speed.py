"""Crack speeds you can quote: windowed fits with an uncertainty, jumps as coalescence."""

from pathlib import Path

import numpy as np
import pytest

import icepd
from conftest import assert_matches_table_float, fig16_row
from icepd.analysis.metrics import SPEED_WINDOW_HORIZONS, coalescence_jumps, crack_speed_measures, rayleigh_speed

C_R = rayleigh_speed(9.584e9, 917.0)
HORIZON = 3.015 * 15e-3 / 200  # the fracture case at N = 200
WINDOW = SPEED_WINDOW_HORIZONS * HORIZON / C_R
FRACTURE = Path(__file__).resolve().parents[1] / "cases" / "fracture.toml"


def jittery_crack(speed, start=2e-6, jitter=HORIZON, seed=0):
    """A tip running at ``speed`` from ``start``, seen with damage up to ``jitter`` ahead of it."""
    t = np.arange(101) * 5e-8
    true = np.clip(t - start, 0, None) * speed
    ahead = np.random.default_rng(seed).uniform(0, jitter, len(t)) * (true > 0)
    return t, true + ahead


def test_exact_line_gives_its_speed_with_zero_error():
    t = np.arange(101) * 5e-8
    fit = crack_speed_measures(t, 1200.0 * t, WINDOW, HORIZON, C_R)
    assert fit["max"] == pytest.approx(1200.0, rel=1e-9)
    assert fit["mean"] == pytest.approx(1200.0, rel=1e-9)
    assert fit["max_error"] < 1e-6 and fit["coalescence"] == []
    finite = np.isfinite(fit["speed"])
    assert not finite[0] and not finite[-1] and finite[50]  # centred windows need room on both sides


@pytest.mark.parametrize("seed", range(5))
def test_tip_jitter_of_a_horizon_does_not_read_as_speed(seed):
    """A tip jittering by up to one horizon: two-point speeds reach several c_R, the fit stays near the truth."""
    t, ext = jittery_crack(0.85 * C_R, seed=seed)
    naive = np.max(np.diff(ext) / np.diff(t))
    assert naive > 2 * C_R
    fit = crack_speed_measures(t, ext, WINDOW, HORIZON, C_R)
    assert fit["max"] <= 1.05 * C_R
    assert abs(fit["max"] - 0.85 * C_R) < 4 * fit["max_error"] + 0.1 * C_R
    assert fit["mean"] == pytest.approx(0.85 * C_R, rel=0.03)
    assert fit["coalescence"] == []


def test_link_up_is_a_coalescence_event_not_a_speed():
    t, ext = jittery_crack(0.5 * C_R, jitter=0.3 * HORIZON)
    jump_at = 70
    ext[jump_at:] += 3e-3  # damage ahead links up with the crack: +3 mm in one history interval
    assert coalescence_jumps(t, ext, HORIZON, C_R).tolist() == [jump_at - 1]
    fit = crack_speed_measures(t, ext, WINDOW, HORIZON, C_R)
    ((time, length),) = fit["coalescence"]
    assert time == t[jump_at] and length == pytest.approx(ext[jump_at] - ext[jump_at - 1]) and length > 3e-3
    assert fit["max"] < 0.7 * C_R  # no window spans the jump
    assert fit["mean"] == pytest.approx(0.5 * C_R, rel=0.05)  # the jump's length is left out
    near = (t - WINDOW / 2 <= t[jump_at - 1]) & (t + WINDOW / 2 >= t[jump_at])  # windows over the jump
    assert np.count_nonzero(near) > 5
    assert np.all(np.isnan(fit["speed"][near]))


@pytest.mark.slow
@pytest.mark.parametrize("gbc", [1.0, 2.0])
def test_fracture_crack_speed_below_rayleigh(gbc):
    """The paper's fracture case at N = 200 (GBC >= 1): the quoted maximum is a physical speed."""
    case = icepd.load_case(FRACTURE, [f"material.gbc={gbc}"])
    s = icepd.run(case).summary
    assert s["max_crack_speed"] <= 1.05 * s["rayleigh_speed"]
    assert 0.7 * s["rayleigh_speed"] < s["mean_crack_speed"] < s["max_crack_speed"]
    assert s["coalescence"] == []


@pytest.mark.parametrize("n,gbc", [(75, 1.0), pytest.param(200, 2.0, marks=pytest.mark.slow)])
def test_fig16_table_speed_columns_are_this_metric(n, gbc):
    """docs/fig16_table.csv's crack-speed columns come from this metric (N = 75, GBC = 1: no mean, two jumps);
    floats to FIG16_FLOAT_RTOL (conftest: they move in the last digit between CPUs)."""
    row = fig16_row(n, gbc)
    s = icepd.run(icepd.load_case(FRACTURE, [f"grid.nx={n}", f"grid.ny={n}", f"material.gbc={gbc}"])).summary
    for key in ("max_crack_speed", "mean_crack_speed"):
        assert_matches_table_float(s[key], row[key], key)
    if n == 75:
        assert s["mean_crack_speed"] is None and len(s["coalescence"]) == 2


def test_rayleigh_speed_classical_root_and_equation():
    """nu = 1/3 in plane stress is the Poisson solid (cs^2/cp^2 = 1/3): c_R/c_s = sqrt(2 - 2/sqrt(3));
    at other nu the speed satisfies the unsquared Rayleigh equation."""
    import math

    E, rho = 9.584e9, 917.0
    for nu in (0.0, 0.2, 1.0 / 3.0, 0.45):
        cs = math.sqrt(E / (2 * rho * (1 + nu)))
        cp = math.sqrt(E / (rho * (1 - nu * nu)))
        x = rayleigh_speed(E, rho, nu) / cs
        r = (cs / cp) ** 2
        assert abs((2 - x * x) ** 2 - 4 * math.sqrt(1 - x * x * r) * math.sqrt(1 - x * x)) < 1e-12
        assert 0.87 < x < 0.96
    cs = math.sqrt(E / (2 * rho * (1 + 1 / 3)))
    assert abs(rayleigh_speed(E, rho) / cs - math.sqrt(2 - 2 / math.sqrt(3))) < 1e-12
