"""The regime map of ice-induced vibration: a structure's response against the ice speed."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from icepd.figures.draw import _plt

#: marker and colour per regime (:func:`icepd.analysis.vibration.vibration_regime`)
STYLE = {"intermittent": ("s", "tab:orange"), "lock-in": ("o", "tab:red"), "continuous": ("^", "tab:blue")}


def regime_map_plot(rows: list[dict], path: Path) -> Path | None:
    """Three panels against the ice speed v (m/s, log axis), one marker per run, coloured by
    regime: the structure's amplitude (mm) and its velocity amplitude over v; the load's dominant
    frequency over f_n (the lock-in band shaded); the mean global pressure (MPa).  ``rows``:
    sweep rows with the ``structure_*`` entries of :func:`icepd.analysis.contact.contact_measures`.
    None when fewer than two rows have them."""
    from icepd.analysis.vibration import LOCK_IN_FREQUENCY, LOCK_IN_VELOCITY

    done = sorted(
        (r for r in rows if r.get("structure_ice_speed") and r.get("structure_amplitude") is not None),
        key=lambda r: r["structure_ice_speed"],
    )
    if len(done) < 2:
        return None
    plt = _plt()
    v = np.array([r["structure_ice_speed"] for r in done])
    fig, ax = plt.subplots(1, 3, figsize=(13, 4))
    amp = np.array([r["structure_amplitude"] for r in done]) * 1e3
    ratio = np.array([r["structure_load_frequency_ratio"] or np.nan for r in done])
    velocity = np.array([r["structure_velocity_ratio"] for r in done])
    pressure = np.array([r.get("mean_pressure") or np.nan for r in done]) / 1e6
    ax[0].plot(v, amp, "k-", lw=0.7)
    ax[1].plot(v, ratio, "k-", lw=0.7)
    ax[2].plot(v, pressure, "k-", lw=0.7)
    twin = ax[0].twinx()
    twin.plot(v, velocity, "k:", lw=0.8)
    for i, r in enumerate(done):
        marker, colour = STYLE.get(r.get("structure_regime"), ("x", "k"))
        for a, y in ((ax[0], amp[i]), (ax[1], ratio[i]), (ax[2], pressure[i])):
            a.plot(v[i], y, marker, color=colour, ms=7)
        twin.plot(v[i], velocity[i], marker, mfc="none", color=colour, ms=6)
    for name, (marker, colour) in STYLE.items():
        ax[1].plot([], [], marker, color=colour, label=name)
    ax[1].axhspan(1 - LOCK_IN_FREQUENCY, 1 + LOCK_IN_FREQUENCY, color="tab:red", alpha=0.12)
    ax[1].axhline(1.0, color="tab:red", lw=0.6)
    ax[0].set(xscale="log", xlabel="ice speed v (m/s)", ylabel="structure amplitude (mm), solid", title="response")
    twin.axhline(LOCK_IN_VELOCITY, color="tab:red", ls=":", lw=0.6)
    twin.set_ylabel(f"velocity amplitude / v, dotted (lock-in from {LOCK_IN_VELOCITY:g})")
    for a in (ax[0], twin, ax[2]):
        a.set_ylim(bottom=0)
    ax[1].set(xscale="log", xlabel="ice speed v (m/s)", ylabel="load frequency / f_n", title="load frequency")
    ax[1].legend(fontsize=8)
    ax[2].set(
        xscale="log",
        xlabel="ice speed v (m/s)",
        ylabel="mean global pressure after first contact (MPa)",
        title="load level",
    )
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return Path(path)
