"""A sweep's outputs: its table (``table.csv``), the seed statistics (``stats.csv``) and the
figures and fits its swept keys call for (pressure against width, the regime map of a structure,
strength against grain size, the size effect, a damage montage).  :func:`write_outputs` is the
last step of :func:`icepd.studies.sweep.run_sweep`."""

from __future__ import annotations

import csv
import io as _io
import math
import os
from pathlib import Path

#: the fracture measures of a dynamic run's summary (the paper's study, Fig 16)
FRACTURE_MEASURES = (
    "intergranular_fraction",
    "gb_bond_share",
    "intergranular_ratio",
    "damaged_area_fraction",
    "broken_bonds",
    "broken_grain_boundary",
    "broken_interior",
    "max_crack_speed",
    "mean_crack_speed",
    "energy_balance_error",
)
#: the summary entries a sweep's table has (those a run reports)
MEASURES = (
    *FRACTURE_MEASURES,
    "nodes",
    "bonds",
    "wall_seconds",
    "bond_updates_per_second",
    # ice against structures (first indenter; docs/ice_loads.md)
    "indenter_width",
    "peak_force",
    "mean_force",
    "global_pressure",
    "mean_pressure",
    "dominant_frequency",
    "max_penetration",
    # a compliant structure's response (analysis/vibration.py)
    "structure_frequency",
    "structure_ice_speed",
    "structure_amplitude",
    "structure_velocity_ratio",
    "structure_speed_ratio",
    "structure_load_frequency",
    "structure_load_frequency_ratio",
    "structure_response_frequency",
    "structure_dynamic_amplification",
    "structure_regime",
    # quasi-static strength tests (docs/strength.md)
    "strength",
    "displacement_at_peak",
    "fracture_work",
    "grains",
    "solves",
    # softening bonds: the scales of a size-effect series (docs/strength.md)
    "tensile_strength",
    "characteristic_length",
    "specimen_depth",
)
SEED_KEY = "grains.seed"


def write_outputs(
    out: Path, runs: list[dict], results: dict, parameters: dict, montage: dict | None, redone: int
) -> dict:
    """Write the outputs of a finished sweep to ``out``: ``runs`` as :meth:`SweepSpec.runs` with
    ``run_dir``, ``results`` each run's summary by name, ``parameters`` the swept keys and their
    values, ``montage`` the sweep's montage table (or None), ``redone`` how many runs ran now.
    Returns the counts and the paths written."""
    rows = [{"name": r["name"], **r["values"], **_row(results[r["name"]])} for r in runs]
    csv_path = write_table(out / "table.csv", rows, list(parameters))
    report = {
        "runs": len(runs),
        "done": sum(r["status"] in ("done", "cached") for r in rows),
        "failed": sum(r["status"] == "failed" for r in rows),
        "redone": redone,
        "csv": str(csv_path),
    }
    if SEED_KEY in parameters:
        report["stats"] = str(write_stats(out / "stats.csv", rows, [k for k in parameters if k != SEED_KEY]))
    if any(k.startswith("indenter.") for k in parameters):  # global pressure against structure width
        from icepd.figures.contact import sweep_pressure_plot

        report["pressure_width"] = str(sweep_pressure_plot(rows, out / "pressure_width.png"))
    if any(r.get("structure_amplitude") is not None for r in rows):  # a structure's response against v
        from icepd.figures.vibration import regime_map_plot

        if (path := regime_map_plot(rows, out / "regime_map.png")) is not None:
            report["regime_map"] = str(path)
    if "grains.mean_size" in parameters and any(r.get("strength") is not None for r in rows):
        from icepd.figures.strength import sweep_strength_plot  # strength against d^-1/2

        report["strength_grain_size"] = str(sweep_strength_plot(rows, out / "strength_grain_size.png"))
    sizes = {r["specimen_depth"] / r["characteristic_length"] for r in rows if r.get("characteristic_length")}
    if len(sizes) >= 3 and any(r.get("strength") is not None for r in rows):
        report.update(size_effect_outputs(rows, out))
    if montage is not None:
        from icepd.figures.run import damage_montage

        rk, ck = montage["rows"], montage["cols"]
        items = [
            {
                "row": r["values"][rk],
                "col": r["values"][ck],
                "run_dir": r["run_dir"] if results[r["name"]]["status"] != "failed" else None,
            }
            for r in runs
            if all(r["values"][k] == parameters[k][0] for k in parameters if k not in (rk, ck))
        ]
        report["montage"] = str(
            damage_montage(
                items,
                parameters[rk],
                parameters[ck],
                rk.rsplit(".", 1)[-1],
                ck.rsplit(".", 1)[-1],
                out / "montage.png",
            )
        )
    return report


def size_effect_outputs(rows: list[dict], out: Path) -> dict:
    """Bazant's law fitted to the finished rows (:func:`icepd.analysis.size_effect.fit_size_effect`):
    ``size_effect.json`` (the fit and the points) and ``size_effect.png``; their paths."""
    import json

    from icepd.analysis.size_effect import fit_size_effect
    from icepd.figures.size_effect import size_effect_plot

    done = [r for r in rows if r.get("strength") is not None and r.get("characteristic_length")]
    size = [r["specimen_depth"] / r["characteristic_length"] for r in done]
    strength = [r["strength"] / r["tensile_strength"] for r in done]
    fit = fit_size_effect(size, strength)
    points = [{"name": r["name"], "size_over_lch": d, "strength_over_ft": s} for r, d, s in zip(done, size, strength)]
    text = json.dumps({"fit": fit.as_dict(), "points": points}, indent=2) + "\n"
    return {
        "size_effect": str(_write_atomic(out / "size_effect.json", text)),
        "size_effect_figure": str(size_effect_plot(size, strength, fit, out / "size_effect.png")),
    }


def _row(summary: dict) -> dict:
    row = {"status": summary["status"], "error": summary.get("error", "")}
    row.update({m: summary.get(m) for m in MEASURES})
    return row


def _write_atomic(path: Path, text: str) -> Path:
    tmp = path.with_name(f".{path.name}.partial-{os.getpid()}")
    tmp.write_text(text)
    os.replace(tmp, path)
    return path


def write_table(path: Path, rows: list[dict], keys: list[str]) -> Path:
    """One row per run: name, swept keys, status, measures, error (CSV, written atomically)."""
    columns = ["name", *keys, "status", *MEASURES, "error"]
    buf = _io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=columns, extrasaction="ignore")
    writer.writeheader()
    for row in rows:
        writer.writerow({k: ("" if row.get(k) is None else row.get(k)) for k in columns})
    return _write_atomic(path, buf.getvalue())


def write_stats(path: Path, rows: list[dict], group_keys: list[str]) -> Path:
    """Mean and standard deviation of each measure over microstructure seeds."""
    groups: dict[tuple, list[dict]] = {}
    for row in rows:
        if row["status"] in ("done", "cached"):
            groups.setdefault(tuple(row[k] for k in group_keys), []).append(row)
    stats_cols = (
        "intergranular_fraction",
        "gb_bond_share",
        "intergranular_ratio",
        "damaged_area_fraction",
        "max_crack_speed",
        "mean_crack_speed",
        "strength",
        "peak_force",
        "fracture_work",
    )
    columns = [*group_keys, "seeds", *(f"{m}_{s}" for m in stats_cols for s in ("mean", "std"))]
    buf = _io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=columns)
    writer.writeheader()
    for key, members in groups.items():
        rec = dict(zip(group_keys, key))
        rec["seeds"] = len(members)
        for m in stats_cols:
            vals = [float(r[m]) for r in members if r.get(m) is not None]
            mean = sum(vals) / len(vals) if vals else math.nan
            std = math.sqrt(sum((v - mean) ** 2 for v in vals) / (len(vals) - 1)) if len(vals) > 1 else math.nan
            rec[f"{m}_mean"], rec[f"{m}_std"] = mean, std
        writer.writerow(rec)
    return _write_atomic(path, buf.getvalue())
