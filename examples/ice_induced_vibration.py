"""Ice-induced vibration: the figures and table of the ``ice_speed`` sweep from its result files.

``icepd sweep ice_speed --workers 1`` runs the crushing sheet of ``cases/crushing_face.toml``
against its face on a spring (f_n = 500 Hz) at 0.25 ... 2 m/s and writes its own table.csv and
regime_map.png.  This script reads the finished runs (each run's case.toml and result.h5) and
measures them again with :func:`icepd.analysis.vibration.vibration_measures`, so that the
numbers follow the current definitions without rerunning; it prints the table of
docs/crushing.md ("Ice-induced vibration") and writes ``ice_speed.json``,
``ice_speed_regime_map.png`` and ``ice_speed_history.png`` (load and structure displacement
against time, one panel per speed) to the folder given.

    icepd sweep ice_speed --workers 1                                   # about 25 minutes on 2 cores
    python examples/ice_induced_vibration.py runs/ice_speed docs/figures
"""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

import h5py
import numpy as np

from icepd.analysis.vibration import vibration_measures
from icepd.case import case_from_dict, read_case_dict
from icepd.figures.vibration import regime_map_plot


def measure(run_dir: Path) -> dict:
    """The vibration measures of one finished run, with its speed, pressures and history."""
    case = case_from_dict(read_case_dict(run_dir / "case.toml"))
    ind = case.indenter[0]
    k = ind.structure_stiffness or ind.structure_mass * (2 * math.pi * ind.structure_frequency) ** 2
    f_n = math.sqrt(k / ind.structure_mass) / (2 * math.pi)
    with h5py.File(run_dir / "result.h5", "r") as f:
        h = {key: f["history"][key][:] for key in f["history"]}
    v = float(np.hypot(*case.sheet.speed))
    key = "indenter_0_"
    m = vibration_measures(
        h["time"], h[key + "load"], h[key + "structure_displacement"], h[key + "structure_velocity"], f_n, k, v
    )
    area = ind.width * case.plate.thickness
    summary = json.loads((run_dir / "summary.json").read_text())
    row = {f"structure_{name}": value for name, value in m.items()}
    row.update(
        speed=v,
        natural_frequency=f_n,
        mean_pressure=summary["mean_pressure"],
        global_pressure=summary["global_pressure"],
        settled_pressure=m["mean_load"] / area,
        energy_balance_error=summary["energy_balance_error"],
        wall_seconds=summary["wall_seconds"],
    )
    return row, h


def history_figure(records: list[tuple[dict, dict]], path: Path) -> None:
    from icepd.figures.draw import _plt

    plt = _plt()
    fig, axes = plt.subplots(len(records), 1, figsize=(10, 2.3 * len(records)), sharex=True, squeeze=False)
    for ax, (row, h) in zip(axes[:, 0], records):
        t = h["time"] * 1e3
        ax.plot(t, h["indenter_0_load"] / 1e3, lw=0.3, color="tab:blue")
        ax.set_ylabel("load (kN)", color="tab:blue")
        twin = ax.twinx()
        twin.plot(t, h["indenter_0_structure_displacement"] * 1e3, lw=0.9, color="tab:red")
        twin.set_ylabel("q (mm)", color="tab:red")
        ax.set_title(
            f"v = {row['speed']:.3g} m/s: {row['structure_regime']}, amplitude "
            f"{row['structure_amplitude'] * 1e3:.3f} mm, velocity amplitude "
            f"{row['structure_velocity_ratio']:.2f} v",
            fontsize=9,
        )
        ax.axvline(row["structure_window"] * 1e3, color="0.5", ls=":", lw=0.8)
    axes[-1, 0].set_xlabel("time (ms); dotted: start of the settled window")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def main(sweep_dir: Path, out: Path) -> list[dict]:
    runs = sorted(p for p in (sweep_dir / "runs").iterdir() if (p / "result.h5").exists())
    records = sorted((measure(p) for p in runs), key=lambda r: r[0]["speed"])
    rows = [r for r, _ in records]
    print(
        "| v (m/s) | mean pressure (MPa) | settled (MPa) | peak (MPa) | static deflection (mm) | amplitude (mm) "
        "| velocity amplitude / v | largest speed towards the ice / v | load frequency / f_n "
        "| response (Hz) | regime | energy balance |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        ratio = r["structure_load_frequency_ratio"]
        print(
            f"| {r['speed']:.3g} | {r['mean_pressure'] / 1e6:.2f} | {r['settled_pressure'] / 1e6:.2f} "
            f"| {r['global_pressure'] / 1e6:.2f} | {r['structure_static_deflection'] * 1e3:.3f} "
            f"| {r['structure_amplitude'] * 1e3:.4f} | {r['structure_velocity_ratio']:.3f} "
            f"| {r['structure_speed_ratio']:.3f} | {'-' if ratio is None else f'{ratio:.2f}'} "
            f"| {r['structure_response_frequency'] or 0:.0f} | {r['structure_regime']} "
            f"| {r['energy_balance_error']:.1e} |"
        )
    out.mkdir(parents=True, exist_ok=True)
    (out / "ice_speed.json").write_text(json.dumps(rows, indent=1) + "\n")
    regime_map_plot(rows, out / "ice_speed_regime_map.png")
    history_figure(records, out / "ice_speed_history.png")
    return rows


if __name__ == "__main__":
    main(Path(sys.argv[1]), Path(sys.argv[2]) if len(sys.argv) > 2 else Path("."))
