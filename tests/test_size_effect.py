"""Bazant's size-effect fit (icepd.analysis.size_effect) and its figure."""

from __future__ import annotations

import numpy as np
import pytest

from icepd.analysis.size_effect import fit_size_effect
from icepd.figures.size_effect import size_effect_plot


def test_fit_recovers_the_law_it_was_given():
    """Strengths made by sigma_N = 0.8 / sqrt(1 + D / 2.5) over D = 0.1 ... 50 l_ch are fitted back to
    B = 0.8, D0 = 2.5 (1e-6) with no residual; the slope between the two largest sizes tends to -1/2."""
    d = np.geomspace(0.1, 50.0, 9)
    fit = fit_size_effect(d, 0.8 / np.sqrt(1.0 + d / 2.5))
    assert fit.B == pytest.approx(0.8, rel=1e-6) and fit.D0 == pytest.approx(2.5, rel=1e-6)
    assert fit.rms_log_residual < 1e-9
    assert -0.5 < fit.large_size_slope < -0.45


def test_fit_needs_three_sizes_and_draws(tmp_path):
    with pytest.raises(ValueError, match="at least 3 sizes"):
        fit_size_effect([1.0, 2.0], [0.5, 0.4])
    d = [0.1, 0.4, 1.6, 6.4]
    fit = fit_size_effect(d, [0.76, 0.62, 0.47, 0.36])
    path = size_effect_plot(d, [0.76, 0.62, 0.47, 0.36], fit, tmp_path / "size_effect.png")
    assert path.stat().st_size > 10_000
