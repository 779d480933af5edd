"""Continuous crushing of a driven ice sheet against a still flat face: speed, width and grid.

The sheet of ``cases/driven_sheet.toml`` (0.40 x 0.30 m, 30 mm thick, 15 mm grains, dx = 2.5 mm,
an absorbing far field on three sides) with softening bonds (f_t = 1 MPa, Gc = 1 J/m^2) that are
crushed in compression at f_c = 10 MPa and carry f_r = 2 MPa afterwards
(``material.crushed_strength``), against a still flat face of width w on its right edge.
Per run, after first contact: the mean and peak load and global pressure F / (w h), the share
of the time in contact, the load drops (peaks standing out by 25% of the mean) and the major ones
(by the mean), the travel per major drop, the largest spectral peak of at least 4 cycles over the
record, the farthest node with
damage > 0.5 from the face (in widths) and the energy balance.  Writes ``crushing_study.json``
, ``crushing_study_loads.npz`` (the load records) and ``crushing_study.png`` (load history and
spectrum, travel per major load drop against speed, pressure against width with ISO 19906's
formula) to the folder given (default: here).
Numbers: docs/crushing.md.

    python examples/crushing_study.py docs/figures     # eight runs, about 20 minutes on 2 cores
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

from icepd.analysis.contact import crushing_frequency, load_drops
from icepd.case import apply_overrides, case_from_dict, read_case_dict
from icepd.case.shipped import resolve
from icepd.driver.runner import run
from icepd.kernels.bond_state import damage

sys.path.insert(0, str(Path(__file__).resolve().parent))
from crushing_sheet import ICE  # noqa: E402  (the ice of cases/crushing_face.toml, one source)

THICKNESS = 0.03  # m, the case's plate thickness
#: (label, width m, speed m/s, run ms, grid refinement, residual strength f_r Pa)
RUNS = [
    ("speed", 0.05, 0.25, 10.0, 1, 2e6),
    ("speed", 0.05, 0.5, 10.0, 1, 2e6),
    ("speed", 0.05, 1.0, 10.0, 1, 2e6),
    ("speed", 0.05, 2.0, 10.0, 1, 2e6),
    ("width", 0.025, 0.5, 10.0, 1, 2e6),
    ("width", 0.1, 0.5, 10.0, 1, 2e6),
    ("f_r", 0.05, 0.5, 10.0, 1, 1e6),
    ("f_r", 0.05, 0.5, 10.0, 1, 4e6),
]


def case_for(width: float, speed: float, duration_ms: float, refine: int = 1, residual: float = 2e6, extra=()):
    """The driven sheet against a still flat face of ``width`` (m) at far-field ``speed`` (m/s)."""
    data = read_case_dict(resolve("driven_sheet", "case"))
    lx = data["plate"]["lx"]
    dx = lx / data["grid"]["nx"] / refine
    data["indenter"] = [{"shape": "flat", "center": [lx + 0.5 * dx, 0.15], "width": width, "depth": 0.02}]
    dt = data["solver"]["dt"] / refine
    steps = int(round(duration_ms * 1e-3 / dt))
    overrides = [
        *ICE,
        f"material.crushed_strength={residual}",
        f"sheet.speed=[{speed},0.0]",
        f"solver.steps={steps}",
        f"solver.dt={dt}",
        f"grid.nx={data['grid']['nx'] * refine}",
        f"grid.ny={data['grid']['ny'] * refine}",
        *extra,
    ]
    return case_from_dict(apply_overrides(data, overrides))


def measure(width: float, speed: float, duration_ms: float, refine: int = 1, residual: float = 2e6, extra=()) -> dict:
    """One run: the load record after first contact and what it says."""
    case = case_for(width, speed, duration_ms, refine, residual, extra)
    r = run(case, None, background=None)
    h = r.history
    t = np.array(h["time"])
    load = np.array(h["indenter_0_load"])
    first = int(np.flatnonzero(load > 0)[0]) if np.any(load > 0) else 0
    after, spacing = load[first:], float(t[1] - t[0])
    face = r.model.contact.indenters[0]
    x, y = r.model.lattice.coordinates
    broken = (damage(r.model.lattice, r.model.bonds) > 0.5) & r.model.lattice.real
    x_face = float(face.vertices[:, 0].min())
    reach = float(np.max(np.hypot(x - x_face, y - 0.15)[broken])) / width if broken.any() else 0.0
    area = width * THICKNESS
    freq = crushing_frequency(after, spacing)
    major = load_drops(after, fraction=1.0)  # the build-ups and drops of the whole contact
    contact_time = float(len(after) * spacing)
    return {
        "width": width,
        "speed": speed,
        "duration_ms": duration_ms,
        "refine": refine,
        "crushed_strength": residual,
        "mean_kN": float(after.mean()) / 1e3,
        "peak_kN": float(after.max()) / 1e3,
        "mean_MPa": float(after.mean()) / area / 1e6,
        "peak_MPa": float(after.max()) / area / 1e6,
        "contact_share": float(np.mean(after > 0)),
        "load_drops": load_drops(after),
        "frequency_Hz": freq,
        "major_drops": major,
        "travel_per_major_mm": speed * contact_time / major * 1e3 if major else None,
        "dx_mm": case.plate.lx / case.grid.nx * 1e3,
        "damage_reach_w": reach,
        "energy_balance_error": float(r.summary["energy_balance_error"]),
        "time": t[first:].tolist(),
        "load": after.tolist(),
    }


def iso_pressure(width: float, h: float = THICKNESS, cr: float = 2.8e6) -> float:
    """ISO 19906 global crushing pressure (Pa) of a vertical structure (A.8.2.4.3.2)."""
    n = -0.50 + h / 5.0
    f_ar = np.exp(-width / (3.0 * h)) * np.sqrt(1.0 + 5.0 * h / width)
    return cr * ((h / 1.0) ** n * (width / h) ** -0.16 + f_ar)


def figure(rows: list[dict], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(2, 2, figsize=(11, 7.5))
    standard = [r for r in rows if r["refine"] == 1 and r["crushed_strength"] == 2e6]
    base = next((r for r in standard if r["width"] == 0.05 and r["speed"] == 0.5), standard[0])
    t, load = np.array(base["time"]), np.array(base["load"])
    ax[0, 0].plot((t - t[0]) * 1e3, load / 1e3, lw=0.7)
    ax[0, 0].set(
        xlabel="time after first contact (ms)",
        ylabel="load (kN)",
        title=f"w = 50 mm, v = 0.5 m/s: mean {base['mean_MPa']:.2f} MPa, {base['load_drops']} drops",
    )
    amp = np.abs(np.fft.rfft(load - load.mean()))
    freq = np.fft.rfftfreq(len(load), d=t[1] - t[0])
    ax[0, 1].semilogy(freq[1:] / 1e3, amp[1:])
    ax[0, 1].set(xlabel="frequency (kHz)", ylabel="amplitude", title="load spectrum", xlim=(0, 20))
    speed_rows = sorted((r for r in standard if r["width"] == 0.05), key=lambda r: r["speed"])
    v = np.array([r["speed"] for r in speed_rows])
    travel = np.array([r["travel_per_major_mm"] or np.nan for r in speed_rows])
    ax[1, 0].semilogx(v, travel, "o-", label="model: travel per major load drop")
    ax[1, 0].axhline(base["dx_mm"], color="k", ls="--", lw=0.8, label="grid spacing dx")
    ax[1, 0].axhline(0.3 * THICKNESS * 1e3, color="0.5", ls=":", lw=0.8, label="0.3 h")
    ax[1, 0].set(xlabel="speed (m/s)", ylabel="mm", title="w = 50 mm: what sets the load cycle", ylim=(0, None))
    ax[1, 0].legend(fontsize=8)
    width_rows = sorted((r for r in standard if r["speed"] == 0.5), key=lambda r: r["width"])
    w = np.array([r["width"] for r in width_rows])
    ax[1, 1].loglog(w * 1e3, [r["mean_MPa"] for r in width_rows], "o-", label="model, mean")
    ax[1, 1].loglog(w * 1e3, [r["peak_MPa"] for r in width_rows], "s-", label="model, peak")
    ax[1, 1].loglog(w * 1e3, iso_pressure(w) / 1e6, "k--", label="ISO 19906 (C_R = 2.8 MPa)")
    ax[1, 1].axhspan(1.2, 4.3, color="0.85", label="Sodhi, > 100 mm/s")
    ax[1, 1].set(xlabel="width (mm)", ylabel="global pressure (MPa)", title="v = 0.5 m/s, h = 30 mm")
    ax[1, 1].legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)


def main(out: Path = Path("."), runs=RUNS) -> list[dict]:
    rows = []
    print(
        "| runs | w (mm) | v (m/s) | f_r (MPa) | grid | mean (MPa) | peak (MPa) | in contact | drops | major drops "
        "| travel per major drop (mm) | spectral peak (Hz) | damage within | energy balance |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    for label, width, speed, duration, refine, residual in runs:
        m = measure(width, speed, duration, refine, residual)
        rows.append(m)
        f = f"{m['frequency_Hz']:.0f}" if m["frequency_Hz"] else "-"
        travel = f"{m['travel_per_major_mm']:.2f}" if m["travel_per_major_mm"] else "-"
        print(
            f"| {label} | {width * 1e3:g} | {speed} | {residual / 1e6:g} | dx/{refine} | {m['mean_MPa']:.2f} | "
            f"{m['peak_MPa']:.2f} | {m['contact_share']:.0%} | {m['load_drops']} | {m['major_drops']} | {travel} | "
            f"{f} | {m['damage_reach_w']:.2f} w | {m['energy_balance_error']:.1e} |",
            flush=True,
        )
    out.mkdir(parents=True, exist_ok=True)
    summary = [{k: v for k, v in r.items() if k not in ("time", "load")} for r in rows]
    (out / "crushing_study.json").write_text(json.dumps(summary, indent=1))
    loads = {f"run{i}": np.array([r["time"], r["load"]]) for i, r in enumerate(rows)}
    np.savez_compressed(out / "crushing_study_loads.npz", **loads)
    if any(r["refine"] == 1 and r["crushed_strength"] == 2e6 for r in rows):
        figure(rows, out / "crushing_study.png")
    return rows


if __name__ == "__main__":
    main(Path(sys.argv[1]) if len(sys.argv) > 1 else Path("."))
