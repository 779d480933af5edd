"""Measures of an indenter's load history: peak and mean force, global pressure, dominant frequency."""

from __future__ import annotations

import numpy as np

from icepd.analysis.vibration import spectral_peak, vibration_measures
from icepd.model.contact import ContactSetup


def contact_measures(setup: ContactSetup, history: dict, dt: float, history_every: int) -> dict:
    """Summary measures of each indenter's load history.

    ``peak_force`` and ``mean_force`` (N) of the load (the contact force along
    the body's direction) over the window from the first history step with a
    node in contact to the end of the run (``mean`` as the time average);
    ``global_pressure`` = peak / (w h) and ``mean_pressure`` = mean / (w h) (Pa,
    w the body's width, h the plate thickness); ``dominant_frequency`` (Hz): the
    peak of the amplitude spectrum (NumPy FFT, mean removed) of the load over
    the window's regularly spaced history samples (None with fewer than 8);
    ``max_penetration`` (m): the deepest any node went inside the body over
    every step (0 if none); ``first_contact_time`` (s).  A compliant
    structure adds ``structure_frequency`` (f_n, Hz), ``structure_peak_displacement``
    (the largest |q| of any step, m) and ``structure_rms_displacement`` (the
    time-average rms of q over the run's history samples, m) and, when the ice or the body
    moves, the response of :func:`icepd.analysis.vibration.vibration_measures` over the settled
    second half of the record as ``structure_<key>`` (amplitude, velocity ratio to the ice speed
    ``ContactSetup.ice_speed``, load frequency over f_n, regime, ...).  The first
    indenter's measures are also top-level keys.
    """
    if not setup.indenters:
        return {}
    t = np.asarray(history["time"], dtype=float)
    steps = np.asarray(history["step"])
    per = []
    for i, ind in enumerate(setup.indenters):
        key = f"indenter_{i}_"
        load = np.asarray(history[key + "load"], dtype=float)
        nodes = np.asarray(history[key + "contact_nodes"])
        rec = {
            "indenter": i,
            "width": ind.width,
            "mean_force_window": "first contact to the end of the run",
            "max_penetration": max(0.0, -float(history[key + "min_distance"][-1])),
            "impulse_x": float(history[key + "impulse_x"][-1]),
            "impulse_y": float(history[key + "impulse_y"][-1]),
        }
        touched = np.flatnonzero(nodes > 0)
        if len(touched) == 0:
            rec.update(
                first_contact_time=None,
                peak_force=0.0,
                mean_force=0.0,
                global_pressure=0.0,
                mean_pressure=0.0,
                dominant_frequency=None,
            )
        else:
            a = int(touched[0])
            tw, lw = t[a:], load[a:]
            mean = float(np.trapezoid(lw, tw) / (tw[-1] - tw[0])) if tw[-1] > tw[0] else float(lw[0])
            area = ind.width * setup.thickness
            rec.update(
                first_contact_time=float(t[a]),
                peak_force=float(lw.max()),
                mean_force=mean,
                global_pressure=float(lw.max()) / area,
                mean_pressure=mean / area,
                dominant_frequency=dominant_frequency(lw[steps[a:] % history_every == 0], dt * history_every),
            )
        if ind.structure is not None:
            q = np.asarray(history[key + "structure_displacement"], dtype=float)
            span = t[-1] - t[0]
            rec.update(
                structure_frequency=ind.structure.frequency,
                structure_peak_displacement=float(history[key + "structure_peak_displacement"][-1]),
                structure_rms_displacement=float(np.sqrt(np.trapezoid(q * q, t) / span)) if span > 0 else abs(q[0]),
            )
            if span > 0 and setup.ice_speed > 0:
                response = vibration_measures(
                    t,
                    load,
                    q,
                    np.asarray(history[key + "structure_velocity"], dtype=float),
                    ind.structure.frequency,
                    ind.structure.stiffness,
                    setup.ice_speed,
                )
                rec.update({f"structure_{k}": v for k, v in response.items()})
        per.append(rec)
    out = {
        k: per[0][k]
        for k in (
            "peak_force",
            "mean_force",
            "global_pressure",
            "mean_pressure",
            "dominant_frequency",
            "first_contact_time",
            "max_penetration",
        )
    }
    out.update({k: v for k, v in per[0].items() if k.startswith("structure_")})
    out["indenter_width"] = per[0]["width"]
    out["indenters"] = per
    return out


def dominant_frequency(signal: np.ndarray, spacing: float) -> float | None:
    """Frequency (Hz) of the largest non-zero peak of the amplitude spectrum of ``signal``
    sampled every ``spacing`` s (mean removed); None with fewer than 8 samples."""
    signal = np.asarray(signal, dtype=float)
    if len(signal) < 8:
        return None
    amp = np.abs(np.fft.rfft(signal - signal.mean()))
    freq = np.fft.rfftfreq(len(signal), d=spacing)
    return float(freq[1 + int(np.argmax(amp[1:]))])


def crushing_frequency(load: np.ndarray, spacing: float, min_cycles: float = 4.0) -> float | None:
    """Frequency (Hz) of the largest peak of the amplitude spectrum of a load history ``load``
    (N) sampled every ``spacing`` s, its linear trend removed, among the frequencies of at
    least ``min_cycles`` cycles over the record (the lowest bins only say how long it was);
    None with fewer than 16 samples (:func:`icepd.analysis.vibration.spectral_peak`)."""
    return spectral_peak(load, spacing, min_cycles=min_cycles)


def load_drops(load: np.ndarray, fraction: float = 0.25) -> int:
    """Number of load drops: peaks of ``load`` that stand out by at least ``fraction`` of its
    mean (scipy.signal.find_peaks prominence) -- the build-ups and drops of a crushing record."""
    from scipy.signal import find_peaks

    load = np.asarray(load, dtype=float)
    if len(load) < 3 or load.mean() <= 0:
        return 0
    peaks, _ = find_peaks(load, prominence=fraction * float(load.mean()))
    return int(len(peaks))
