"""``icepd animate RUN_DIR``: a GIF of damage over time from a run's snapshots.

Each frame is one snapshot (``solver.snapshot_every``): damage of the real
nodes at their current positions and the indenters where they are at that
time (the prescribed motion, plus q(t) e for a body on a compliant structure,
:func:`icepd.figures.contact.body_offsets`).  A run with indenters gets a
second panel: the load on each indenter over the whole run (grey), drawn in
colour up to the frame's time with a marker there, and a structure's
displacement q on a twin axis with its marker; so the crushed zone and the
load it carries are seen together.  Written with matplotlib's
``PillowWriter`` (Pillow comes with matplotlib).

Crushed bonds (``material.crushed_strength``) count in the damage; the
snapshots hold node damage only, so the crushed share is not drawn apart.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np


class AnimateError(ValueError):
    """The run directory cannot be animated (the message says why)."""


class RunFrames:
    """The figure of a run's animation, redrawn for each snapshot by :meth:`draw`.

    Attributes:
        fig: the matplotlib figure
        snapshots: the run's snapshots (``time`` s, ``u`` (N, 2) m, ``damage`` (N,))
        ax: the damage map (x, y in mm)
        load_ax: the load panel (time ms, load kN); None for a run without indenters
        around: the map shows the ice within this distance (m) of the indenters; None: all of it
        q_ax: its twin axis of structure displacement q (mm); None without a structure
    """

    def __init__(self, run_dir: Path, around: float | None = None):
        import tomllib

        from icepd.figures.contact import _draw_structures, _grid_spacing, indenters_from_toml
        from icepd.figures.draw import _plt
        from icepd.output.run_dir import load_run, load_snapshots

        run_dir = Path(run_dir)
        if not (run_dir / "result.h5").is_file():
            raise AnimateError(f"{run_dir} is not a run directory (no result.h5)")
        self.snapshots = load_snapshots(run_dir)
        if len(self.snapshots) < 2:
            raise AnimateError(
                f"{run_dir}: {len(self.snapshots)} snapshot(s); an animation needs at least 2 "
                "(run the case with solver.snapshot_every > 0)"
            )
        data = load_run(run_dir)
        self.name = tomllib.loads(data["case_toml"]).get("name", "")
        self.indenters = indenters_from_toml(data["case_toml"])
        self.history = data["history"]
        self.real = data["region"] == 0
        if around is not None and not (around > 0 and self.indenters):
            raise AnimateError(
                f"--around {around}: give a distance > 0 (m) from the indenters, for a run with indenters"
                + ("" if self.indenters else f" ({run_dir} has none)")
            )
        self.around = around
        self.x, self.dx = data["x"], _grid_spacing(data["x"])
        self._plt = _plt()
        n_loads = sum(f"indenter_{i}_load" in self.history for i in range(len(self.indenters)))
        self.fig = self._plt.figure(figsize=(10.5 if n_loads else 6, 4.6))
        self.load_ax = self.q_ax = None
        if n_loads:
            q_room = any(k.endswith("_structure_displacement") for k in self.history)  # the twin axis's label
            gs = self.fig.add_gridspec(
                1, 2, width_ratios=[1.15, 1.0], left=0.07, right=0.92 if q_room else 0.98, bottom=0.12, top=0.9
            )
            self.ax, self.load_ax = self.fig.add_subplot(gs[0]), self.fig.add_subplot(gs[1])
            self._load_panel(n_loads)
            self.q_ax = _draw_structures(self.load_ax, self.history, len(self.indenters))
            self._q_markers = self._q_panel()
            if self.q_ax is not None:  # one legend, on the twin axis (drawn above the loads)
                self.q_ax.get_legend().remove()
                self.load_ax.get_legend().remove()
                handles = [h for a in (self.load_ax, self.q_ax) for h in a.get_legend_handles_labels()[0]]
                self.q_ax.legend(handles=handles, fontsize=8, loc="upper right")
        else:
            self.ax = self.fig.add_subplot(111)
        self._colorbar()

    def _colorbar(self) -> None:
        from matplotlib.cm import ScalarMappable
        from matplotlib.colors import Normalize

        mappable = ScalarMappable(norm=Normalize(0.0, 1.0), cmap="inferno")
        self.fig.colorbar(mappable, ax=self.ax, shrink=0.8, pad=0.02, label="damage φ")

    def _load_panel(self, n: int) -> None:
        """The whole load record of each indenter (grey) and the artists each frame moves."""
        t = np.asarray(self.history["time"]) * 1e3
        lx, self._loads = self.load_ax, []
        for i in range(n):
            load = np.asarray(self.history[f"indenter_{i}_load"]) / 1e3
            lx.plot(t, load, color="0.8", lw=0.8)
            (shown,) = lx.plot([], [], color=f"C{i}", lw=1.0, label=f"indenter {i}: load")
            (mark,) = lx.plot([], [], "o", color=f"C{i}", mec="k", ms=6, zorder=6, clip_on=False)
            self._loads.append((load, shown, mark))
        self._now = lx.axvline(t[0], color="k", lw=0.8, ls="--")
        lx.set_xlim(t[0], t[-1])
        lx.set_xlabel("time (ms)")
        lx.set_ylabel("ice load (kN)")
        lx.legend(fontsize=8, loc="upper left")

    def _q_panel(self) -> list:
        """A marker on each structure's q curve of the twin axis, (index, marker) pairs."""
        from icepd.figures.contact import Q_COLOR

        if self.q_ax is None:
            return []
        out = []
        for i in range(len(self.indenters)):
            if f"indenter_{i}_structure_displacement" in self.history:
                (mark,) = self.q_ax.plot([], [], "D", color=Q_COLOR, mec="k", ms=5, zorder=6, clip_on=False)
                out.append((i, mark))
        return out

    def draw(self, j: int) -> list:
        """Draw snapshot ``j`` (negative: from the end); returns the indenter patches (vertices in mm)."""
        from icepd.figures.contact import draw_damage_current, draw_indenters, frame_limits

        s = self.snapshots[j]
        ax, t = self.ax, s["time"]
        ax.clear()
        lim = frame_limits(self.x[self.real], self.indenters, t, self.dx, history=self.history, around=self.around)
        shown = self.real
        if self.around is not None:  # the nodes in view only: squares sized for the view
            pos, d = self.x + s["u"], self.dx
            shown = shown & (pos[:, 0] > lim[0] - d) & (pos[:, 0] < lim[1] + d)
            shown &= (pos[:, 1] > lim[2] - d) & (pos[:, 1] < lim[3] + d)
        draw_damage_current(
            ax, self.x, s["u"], s["damage"], shown, self.dx, title=f"{self.name}: damage at t = {t * 1e3:.4g} ms"
        )
        patches = draw_indenters(ax, self.indenters, t, history=self.history)
        ax.set_xlim(lim[0] * 1e3, lim[1] * 1e3)
        ax.set_ylim(lim[2] * 1e3, lim[3] * 1e3)
        ax.set_ylabel("y (mm)")
        if self.load_ax is not None:
            self._mark(t)
        return patches

    def _mark(self, t: float) -> None:
        """Move the load panel's markers to time ``t`` (s)."""
        th = np.asarray(self.history["time"])
        shown = th <= t + 1e-15
        loads = []
        for load, line, mark in self._loads:
            line.set_data(th[shown] * 1e3, load[shown])
            f = float(np.interp(t, th, load))
            mark.set_data([t * 1e3], [f])
            loads.append(f"{f:.3g}")
        self._now.set_xdata([t * 1e3, t * 1e3])
        title = f"load at t = {t * 1e3:.4g} ms: {', '.join(loads)} kN"
        for i, mark in self._q_markers:
            q = float(np.interp(t, th, np.asarray(self.history[f"indenter_{i}_structure_displacement"]))) * 1e3
            mark.set_data([t * 1e3], [q])
            title += f"; q = {q * 1e3:.3g} µm"
        self.load_ax.set_title(title, fontsize=9)

    def marker_positions(self) -> dict:
        """Where the load panel's markers are: ``load`` [(t ms, F kN)] per indenter and ``q``
        [(t ms, q mm)] per structure (the frame last drawn)."""
        xy = lambda line: (float(line.get_xdata()[0]), float(line.get_ydata()[0]))  # noqa: E731
        return {"load": [xy(m) for _, _, m in self._loads], "q": [xy(m) for _, m in self._q_markers]}

    def close(self) -> None:
        self._plt.close(self.fig)


def animate_run(
    run_dir: Path,
    out: Path | None = None,
    fps: int = 8,
    frame_png: Path | None = None,
    frame: int = -1,
    around: float | None = None,
) -> Path:
    """Write ``out`` (default ``RUN_DIR/damage.gif``); with ``frame_png`` also one frame
    (index ``frame`` of the snapshots) as a PNG; ``around`` (m): show only the ice within
    that distance of the indenters.  Returns the GIF path."""
    from matplotlib.animation import PillowWriter

    frames = RunFrames(run_dir, around)
    n = len(frames.snapshots)
    if frame_png is not None and not -n <= frame < n:
        frames.close()
        raise AnimateError(f"--frame-index {frame}: the run has {n} snapshots; give -{n} to {n - 1}")
    out = Path(out) if out is not None else Path(run_dir) / "damage.gif"
    try:
        writer = PillowWriter(fps=fps)
        with writer.saving(frames.fig, str(out), dpi=90):
            for j in range(n):
                frames.draw(j)
                writer.grab_frame()
        if frame_png is not None:
            frames.draw(frame)
            frames.fig.savefig(frame_png, dpi=120)
    finally:
        frames.close()
    return out


def frame_count(run_dir: Path) -> int:
    """Number of snapshots (frames) of a run directory."""
    from icepd.output.run_dir import load_snapshots

    return len(load_snapshots(run_dir))
