"""Ice-induced vibration of a compliant structure: its response and the regime it is in.

A structure on a spring (``[[indenter]]`` with ``structure_mass``, docs/ice_loads.md) against a
sheet of ice moving at v responds in one of three ways that experiments show (Sodhi 1988;
Kärnä et al. 1999; Määttänen 1999; Hendrikse & Metrikine 2015; ISO 19906 A.8.2.6):

- **intermittent crushing** (low v): the load builds up as the structure is pushed back, the
  ice fails, the structure springs forward faster than the ice comes (its largest speed well
  above v) and the load drops: a saw-tooth at a frequency below f_n;
- **frequency lock-in** (intermediate v): the ice fails at the structure's natural frequency,
  the structure oscillates strongly and near-harmonically at f_n with a velocity amplitude of
  about the ice speed (the "velocity criterion", v ≈ (1 .. 1.5) 2 pi f_n A);
- **continuous brittle crushing** (high v): the load is random about its mean, the
  structure's velocity amplitude is a small share of v.

:func:`vibration_measures` gives the numbers these rest on over the settled part of a record,
and :func:`vibration_regime` names the regime by the rules written there (a reading of the
definitions above, with thresholds of our choosing: a label for a map, not a standard's).
"""

from __future__ import annotations

import numpy as np

#: the share of the record (from its start) left out as the structure's transient
SETTLE = 0.5
#: lock-in: the load's dominant frequency within this share of f_n ...
LOCK_IN_FREQUENCY = 0.15
#: ... and a structure velocity amplitude of at least this share of the ice speed
LOCK_IN_VELOCITY = 0.5
#: intermittent crushing: the structure's largest speed towards the ice at least this many times v
INTERMITTENT_SPEED = 1.5
#: the load's dominant frequency is sought up to this many times f_n: above it the load's
#: spectrum is the contact's node-scale ringing (up to the history's Nyquist frequency, some
#: 100 kHz), which a structure of frequency f_n does not follow
BAND = 5.0


def spectral_peak(
    signal: np.ndarray, spacing: float, min_cycles: float = 3.0, max_frequency: float = np.inf
) -> float | None:
    """Frequency (Hz) of the largest peak of the amplitude spectrum of ``signal`` (sampled every
    ``spacing`` s; its linear trend removed) among the frequencies of at least ``min_cycles``
    cycles over the record and at most ``max_frequency`` (Hz); None with fewer than 16 samples
    or no such frequency."""
    signal = np.asarray(signal, dtype=float)
    n = len(signal)
    if n < 16:
        return None
    k = np.arange(n)
    detrended = signal - np.polyval(np.polyfit(k, signal, 1), k)
    amp = np.abs(np.fft.rfft(detrended))
    freq = np.fft.rfftfreq(n, d=spacing)
    usable = (freq >= min_cycles / (n * spacing)) & (freq <= max_frequency)
    if not usable.any():
        return None
    return float(freq[usable][int(np.argmax(amp[usable]))])


def vibration_measures(
    time: np.ndarray,
    load: np.ndarray,
    displacement: np.ndarray,
    velocity: np.ndarray,
    natural_frequency: float,
    stiffness: float,
    ice_speed: float,
    settle: float = SETTLE,
) -> dict:
    """The response of a structure over the settled part of its record.

    Args:
        time: (n,) history times (s), evenly spaced
        load: (n,) the ice's push on the body along its direction (N)
        displacement, velocity: (n,) the structure's q (m) and q' (m/s) along the body's direction
            (into the ice: q < 0 is pushed back by the ice, q' > 0 moves towards it)
        natural_frequency: f_n (Hz); stiffness: k (N/m); ice_speed: v (m/s, > 0)
        settle: the share of the record left out at its start (the transient)

    Returns a dict (the summary has each as ``structure_<key>``; all over the window ``time >= time[0] + settle (time[-1] - time[0])``):
    ``ice_speed`` (v, m/s), ``window`` (s, its start), ``mean_load`` (N), ``static_deflection`` = mean load / k
    (m), ``amplitude`` = sqrt(2) x the rms of q about its mean (m; a sine's amplitude),
    ``dynamic_amplification`` = amplitude / static deflection, ``velocity_ratio`` =
    sqrt(2) x the rms of q' over v (a sine's velocity amplitude over the ice speed; lock-in:
    about 1), ``speed_ratio`` = the largest speed towards the ice (q' > 0) over v,
    ``load_frequency`` and ``response_frequency`` (Hz, :func:`spectral_peak` of the load and of
    q up to ``BAND`` f_n), ``load_frequency_ratio`` = load frequency / f_n, and ``regime``
    (:func:`vibration_regime`).
    """
    t = np.asarray(time, dtype=float)
    if not (natural_frequency > 0 and stiffness > 0 and ice_speed > 0):
        raise ValueError(
            f"vibration_measures: natural_frequency ({natural_frequency}), stiffness ({stiffness}) and "
            f"ice_speed ({ice_speed}) must be > 0"
        )
    start = t[0] + settle * (t[-1] - t[0])
    w = t >= start
    f, q, dq = (np.asarray(a, dtype=float)[w] for a in (load, displacement, velocity))
    spacing = float(t[1] - t[0]) if len(t) > 1 else 0.0
    mean_load = float(f.mean()) if len(f) else 0.0
    amplitude = float(np.sqrt(2.0) * q.std()) if len(q) else 0.0
    static = mean_load / stiffness
    band = BAND * natural_frequency
    load_freq = spectral_peak(f, spacing, max_frequency=band) if spacing > 0 else None
    out = {
        "ice_speed": float(ice_speed),
        "window": float(start),
        "mean_load": mean_load,
        "static_deflection": static,
        "amplitude": amplitude,
        "dynamic_amplification": amplitude / static if static > 0 else None,
        "velocity_ratio": float(np.sqrt(2.0) * dq.std()) / ice_speed if len(dq) else 0.0,
        "speed_ratio": float(max(0.0, dq.max())) / ice_speed if len(dq) else 0.0,
        "load_frequency": load_freq,
        "response_frequency": spectral_peak(q, spacing, max_frequency=band) if spacing > 0 else None,
        "load_frequency_ratio": load_freq / natural_frequency if load_freq is not None else None,
    }
    out["regime"] = vibration_regime(out)
    return out


def vibration_regime(m: dict) -> str:
    """``"lock-in"``, ``"intermittent"`` or ``"continuous"`` from :func:`vibration_measures`.

    - lock-in: the load's dominant frequency within ``LOCK_IN_FREQUENCY`` of f_n and a velocity
      amplitude of at least ``LOCK_IN_VELOCITY`` v;
    - intermittent: otherwise, when the structure springs towards the ice at
      ``INTERMITTENT_SPEED`` v or faster and the load's frequency is below f_n;
    - continuous: everything else.
    """
    ratio = m.get("load_frequency_ratio")
    if ratio is not None and abs(ratio - 1.0) <= LOCK_IN_FREQUENCY and m["velocity_ratio"] >= LOCK_IN_VELOCITY:
        return "lock-in"
    if ratio is not None and ratio < 1.0 - LOCK_IN_FREQUENCY and m["speed_ratio"] >= INTERMITTENT_SPEED:
        return "intermittent"
    return "continuous"
