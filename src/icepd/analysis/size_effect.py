"""Bazant's size-effect law fitted to a series of geometrically similar specimens.

For geometrically similar notched specimens of a quasi-brittle material the
nominal strength follows (Bazant 1984)

    sigma_N = B f_t / sqrt(1 + D / D0)

flat (``B f_t``, strength theory) for ``D << D0`` and falling as ``D^-1/2``
(LEFM) for ``D >> D0``.  Everything here is dimensionless: sizes in units of
Hillerborg's characteristic length ``l_ch = E Gc / f_t^2`` and strengths in
units of ``f_t``, so a series may vary the depth D at fixed ice or l_ch (through
Gc) at fixed D: by dimensional analysis the two are the same series when the
horizon is a fixed fraction of D (a grid that scales with the specimen).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class SizeEffectFit:
    """``sigma_N / f_t = B / sqrt(1 + D / D0)`` fitted in log space.

    Attributes:
        B: the small-size (strength) plateau, in f_t
        D0: the transitional size, in l_ch
        rms_log_residual: root-mean-square residual of ln(sigma_N) (dimensionless)
        large_size_slope: the log-log slope between the two largest sizes of the data
    """

    B: float
    D0: float
    rms_log_residual: float
    large_size_slope: float

    def strength(self, size) -> np.ndarray:
        """The fitted ``sigma_N / f_t`` at sizes ``size`` (in l_ch)."""
        return self.B / np.sqrt(1.0 + np.asarray(size, dtype=float) / self.D0)

    def as_dict(self) -> dict:
        return {
            "B": self.B,
            "D0_over_lch": self.D0,
            "rms_log_residual": self.rms_log_residual,
            "large_size_slope": self.large_size_slope,
        }


def fit_size_effect(size, strength) -> SizeEffectFit:
    """Fit Bazant's law to sizes ``size`` (D / l_ch) and nominal strengths ``strength`` (sigma_N / f_t).

    Least squares on ``ln sigma_N`` (every size weighs the same), starting from
    the linear regression of ``1 / sigma_N^2 = (1 + D / D0) / B^2`` on D, Bazant's
    classical linearisation.  Needs at least 3 sizes.
    """
    from scipy.optimize import least_squares

    d = np.asarray(size, dtype=float)
    s = np.asarray(strength, dtype=float)
    ok = np.isfinite(d) & np.isfinite(s) & (d > 0) & (s > 0)
    d, s = d[ok], s[ok]
    if len(d) < 3:
        raise ValueError(f"a size-effect fit needs at least 3 sizes with a strength, got {len(d)}")
    slope, intercept = np.polyfit(d, 1.0 / s**2, 1)
    b0 = 1.0 / np.sqrt(max(intercept, 1e-12))
    d00 = intercept / slope if slope > 0 else float(np.median(d))

    def residual(p):
        b, log_d0 = p
        return np.log(b / np.sqrt(1.0 + d / np.exp(log_d0))) - np.log(s)

    fit = least_squares(residual, [b0, np.log(max(d00, 1e-6))])
    b, d0 = float(fit.x[0]), float(np.exp(fit.x[1]))
    order = np.argsort(d)
    big = order[-2:]
    slope_big = float(np.diff(np.log(s[big]))[0] / np.diff(np.log(d[big]))[0])
    return SizeEffectFit(B=b, D0=d0, rms_log_residual=float(np.sqrt(np.mean(fit.fun**2))), large_size_slope=slope_big)
