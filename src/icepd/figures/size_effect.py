"""The size-effect figure: nominal strength against specimen size on log-log axes, with Bazant's fit."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from icepd.figures.draw import _plt


def size_effect_plot(size, strength, fit, path: Path, title: str = "") -> Path:
    """``sigma_N / f_t`` against ``D / l_ch`` (points), Bazant's fit ``B / sqrt(1 + D / D0)`` and its two
    asymptotes: the plateau ``B`` (strength theory) and ``B sqrt(D0 / D)`` (LEFM, slope -1/2)."""
    plt = _plt()
    d = np.asarray(size, dtype=float)
    s = np.asarray(strength, dtype=float)
    fig, ax = plt.subplots(figsize=(6.4, 4.6))
    grid = np.geomspace(d.min() / 2, d.max() * 2, 200)
    ax.loglog(d, s, "o", color="C0", ms=7, label="icepd (quasi-static, trilinear bonds)")
    ax.loglog(grid, fit.strength(grid), "-", color="C1", label=f"Bazant: B = {fit.B:.3g}, D0 = {fit.D0:.3g} l_ch")
    ax.loglog(grid, np.full_like(grid, fit.B), "--", color="0.5", lw=1, label="strength asymptote")
    ax.loglog(grid, fit.B * np.sqrt(fit.D0 / grid), ":", color="0.3", lw=1.2, label="LEFM asymptote (slope -1/2)")
    ax.set_xlabel("size D / l_ch  (l_ch = E Gc / f_t^2)")
    ax.set_ylabel("nominal strength sigma_N / f_t")
    ax.set_ylim(s.min() / 2, s.max() * 1.6)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8, loc="lower left")
    ax.set_title(title or "size effect")
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)
    return Path(path)
