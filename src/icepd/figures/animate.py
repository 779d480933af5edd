"""``icepd animate RUN_DIR``: a GIF of damage over time from a run's snapshots.

Each frame is one snapshot (``solver.snapshot_every``): damage of the real
nodes at their current positions, the indenters where they are at that time,
and, for runs with indenters, the load history up to that time.  Written with
matplotlib's ``PillowWriter`` (Pillow comes with matplotlib).
"""

from __future__ import annotations

from pathlib import Path


class AnimateError(ValueError):
    """The run directory cannot be animated (the message says why)."""


def animate_run(
    run_dir: Path, out: Path | None = None, fps: int = 8, frame_png: Path | None = None, frame: int = -1
) -> Path:
    """Write ``out`` (default ``RUN_DIR/damage.gif``); with ``frame_png`` also one frame
    (index ``frame`` of the snapshots) as a PNG.  Returns the GIF path."""
    import tomllib

    from matplotlib.animation import PillowWriter

    from icepd.figures.contact import _frame, _grid_spacing, draw_damage_current, draw_indenters, indenters_from_toml
    from icepd.figures.draw import _plt
    from icepd.output.run_dir import load_run, load_snapshots

    run_dir = Path(run_dir)
    if not (run_dir / "result.h5").is_file():
        raise AnimateError(f"{run_dir} is not a run directory (no result.h5)")
    snaps = load_snapshots(run_dir)
    if len(snaps) < 2:
        raise AnimateError(
            f"{run_dir}: {len(snaps)} snapshot(s); an animation needs at least 2 "
            "(run the case with solver.snapshot_every > 0)"
        )
    data = load_run(run_dir)
    case = tomllib.loads(data["case_toml"])
    inds = indenters_from_toml(data["case_toml"])
    hist = data["history"]
    real = data["region"] == 0
    x, dx = data["x"], _grid_spacing(data["x"])
    plt = _plt()
    with_load = bool(inds) and "indenter_0_load" in hist
    fig = plt.figure(figsize=(10 if with_load else 6, 4.6))
    if with_load:
        gs = fig.add_gridspec(1, 2, width_ratios=[1.15, 1.0], left=0.07, right=0.98, bottom=0.12, top=0.9, wspace=0.25)
        ax, lx = fig.add_subplot(gs[0]), fig.add_subplot(gs[1])
    else:
        ax, lx = fig.add_subplot(111), None

    def draw(j: int):
        ax.clear()
        s = snaps[j]
        draw_damage_current(
            ax,
            x,
            s["u"],
            s["damage"],
            real,
            dx,
            title=f"{case.get('name', '')}: damage at t = {s['time'] * 1e3:.4g} ms",
        )
        draw_indenters(ax, inds, s["time"])
        _frame(ax, x[real], inds, s["time"], dx)
        ax.set_ylabel("y (mm)")
        if lx is not None:
            lx.clear()
            t = hist["time"]
            for i in range(len(inds)):
                lx.plot(t * 1e3, hist[f"indenter_{i}_load"] / 1e3, color="0.8", lw=0.8)
                shown = t <= s["time"] + 1e-15
                lx.plot(t[shown] * 1e3, hist[f"indenter_{i}_load"][shown] / 1e3, lw=1.0, label=f"indenter {i}")
            lx.set_xlabel("time (ms)")
            lx.set_ylabel("ice load (kN)")
            lx.set_title("load on the structure", fontsize=9)

    out = Path(out) if out is not None else run_dir / "damage.gif"
    writer = PillowWriter(fps=fps)
    with writer.saving(fig, str(out), dpi=90):
        for j in range(len(snaps)):
            draw(j)
            writer.grab_frame()
    if frame_png is not None:
        draw(frame if frame >= 0 else len(snaps) + frame)
        fig.savefig(frame_png, dpi=120)
    plt.close(fig)
    return out


def frame_count(run_dir: Path) -> int:
    """Number of snapshots (frames) of a run directory."""
    from icepd.output.run_dir import load_snapshots

    return len(load_snapshots(run_dir))
