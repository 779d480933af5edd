"""Figures of quasi-static strength tests: the force-displacement curve with damage maps.

``force_displacement.png``: the control condition's force against its
prescribed displacement along the whole path (the load steps and the last
equilibrium before every failure event; vertical drops are bonds breaking at
a fixed displacement), the peak and the unstable steps marked; beside it the
damage at the peak and at the end.  Works from plain arrays, so ``icepd plot``
redraws it from ``result.h5``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from icepd.figures.draw import _plt, boundary_segments_from, draw_field, draw_segments


def snapshot_nodes(result) -> list[dict]:
    """A run's snapshots with node arrays (as ``result.h5`` stores them): step, time, damage (N,)."""
    mask = result.model.lattice.exists
    return [{"step": s["step"], "time": s["time"], "damage": s["damage"][mask]} for s in result.snapshots]


def _snapshot_at(snapshots: list[dict], point: int) -> dict | None:
    for s in snapshots:
        if s["step"] == point:
            return s
    return None


def plot_force_displacement(data: dict, path: Path, lx: float, ly: float, title: str = "") -> Path:
    """Force-displacement path and damage at the peak and at the end (see the module docstring)."""
    plt = _plt()
    hist, summary = data["history"], data.get("summary", {})
    x, gi, real = data["x"], data["grid_index"], data.get("region", np.zeros(len(data["x"]))) == 0
    snapshots = data.get("snapshots", [])
    peak_point = summary.get("peak_path_point")
    peak = _snapshot_at(snapshots, peak_point) if peak_point is not None else None
    fig, axes = plt.subplots(1, 3, figsize=(16, 4.6), gridspec_kw={"width_ratios": [1.25, 1, 1]})
    fig.subplots_adjust(left=0.05, right=0.98, bottom=0.12, top=0.86, wspace=0.28)
    ax = axes[0]
    # a condition pushing in -x or -y (a loading nose) is drawn with both signs flipped
    sign = -1.0 if summary.get("final_displacement", 1.0) < 0 else 1.0
    d_um, f = sign * np.asarray(hist["path_displacement"]) * 1e6, sign * np.asarray(hist["path_force"])
    ax.plot(d_um, f, color="C0", lw=1.2, label="equilibrium path")
    d_steps, f_steps = sign * np.asarray(hist["displacement"]) * 1e6, sign * np.asarray(hist["force"])
    ax.plot(d_steps, f_steps, "o", ms=3, color="C0", label="load steps")
    unstable = np.asarray(hist["unstable"]).astype(bool)
    if unstable.any():
        ax.plot(d_steps[unstable], f_steps[unstable], "x", color="C3", ms=7, label="unstable step (snap-back)")
    if summary.get("peak_force") is not None:
        ax.plot(
            sign * summary["displacement_at_peak"] * 1e6,
            sign * summary["peak_force"],
            "*",
            ms=12,
            color="C1",
            label=f"peak {abs(summary['peak_force']):.4g} N",
        )
    flipped = " (sign flipped)" if sign < 0 else ""
    ax.set_xlabel(f"prescribed displacement of '{summary.get('control_condition', '')}'{flipped} (µm)")
    ax.set_ylabel(f"reaction force{flipped} (N)")
    strength = summary.get("strength")
    ax.set_title("force-displacement" + (f"; strength {strength / 1e6:.3g} MPa" if strength is not None else ""))
    ax.legend(fontsize=8)
    segments = boundary_segments_from(data, lx, ly)
    panels = [(axes[1], peak, "damage at the peak"), (axes[2], {"damage": data["damage"]}, "damage at the end")]
    for ax, snap, name in panels:
        if snap is None:
            ax.set_axis_off()
            ax.text(0.5, 0.5, f"{name}: no snapshot", transform=ax.transAxes, ha="center")
            continue
        draw_field(ax, x[real], gi[real], np.asarray(snap["damage"])[real], name, cmap="inferno", vmin=0.0, vmax=1.0)
        draw_segments(ax, segments, color="cyan", lw=0.4)
    fig.suptitle(title)
    path = Path(path)
    fig.savefig(path, dpi=130)
    plt.close(fig)
    return path


def sweep_strength_plot(rows: list[dict], path: Path) -> Path:
    """Strength (MPa) against d^-1/2 (mm^-1/2) from a sweep's table rows: one series per
    ``material.gbc`` (and ``grid.nx`` when swept), points per microstructure, mean +- std per size."""
    plt = _plt()
    done = [r for r in rows if r.get("status") in ("done", "cached") and r.get("strength") not in (None, "")]
    series: dict[tuple, list[dict]] = {}
    for r in done:
        series.setdefault((r.get("material.gbc"), r.get("grid.nx")), []).append(r)
    fig, ax = plt.subplots(figsize=(7, 4.8), constrained_layout=True)
    gbcs = sorted({k[0] for k in series}, key=str)
    grids = sorted({k[1] for k in series}, key=str)
    for key, members in sorted(series.items(), key=lambda kv: tuple(str(v) for v in kv[0])):
        gbc, nx = key
        parts = ([f"GBC = {gbc}"] if gbc is not None else []) + ([f"nx = {nx}"] if nx is not None else [])
        label = ", ".join(parts) or "strength"  # GBC only where the sweep varies it
        d = np.array([float(r["grains.mean_size"]) for r in members]) * 1e3
        s = np.array([float(r["strength"]) for r in members]) / 1e6
        color = f"C{gbcs.index(gbc) % 10}"  # colour: GBC; marker and line: resolution
        marker, line = ("o", "-") if grids.index(nx) % 2 == 0 else ("s", "--")
        ax.plot(d**-0.5, s, marker, color=color, ms=3, alpha=0.5)
        sizes = np.unique(d)
        means = np.array([s[d == v].mean() for v in sizes])
        stds = np.array([s[d == v].std(ddof=1) if np.count_nonzero(d == v) > 1 else 0.0 for v in sizes])
        ax.errorbar(sizes**-0.5, means, yerr=stds, color=color, marker=marker, ls=line, capsize=3, label=label)
    ax.set_xlabel("d$^{-1/2}$ (mm$^{-1/2}$), d = mean grain size")
    ax.set_ylabel("tensile strength (MPa)")
    ax.set_title("tensile strength against grain size (mean ± std over microstructures)")
    ax.legend(fontsize=8)
    path = Path(path)
    fig.savefig(path, dpi=130)
    plt.close(fig)
    return path
