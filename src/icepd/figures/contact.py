"""Figures of ice against structures: indenter outlines, the load history with damage maps.

Damage maps here are drawn in the current configuration (each node a small
square at x + u), so a moving sheet and a still pier, or a moving indenter,
appear where they are at that time.  matplotlib is imported lazily.
"""

from __future__ import annotations

import tomllib
from pathlib import Path

import numpy as np

from icepd.output.run_dir import load_snapshots

OUTLINE = {"color": "#4cc9f0", "lw": 1.6}
Q_COLOR = "#e76f51"  # a structure's displacement q


def indenters_from_toml(case_toml: str) -> tuple:
    """The :class:`~icepd.model.rigid.Indenter` objects of a resolved case (its TOML text)."""
    from icepd.case.checks import _build
    from icepd.case.schema import IndenterSpec
    from icepd.model.rigid import indenter_from_spec

    data = tomllib.loads(case_toml)
    iv = data.get("solver", {}).get("initial_velocity")
    return tuple(
        indenter_from_spec(_build(IndenterSpec, d, f"indenter.{i}"), f"indenter.{i}", iv)
        for i, d in enumerate(data.get("indenter", []))
    )


def body_offsets(indenters, history: dict | None, t: float) -> np.ndarray:
    """(n, 2) displacement (m) of each body at time ``t`` (s) beyond its prescribed motion.

    A body on a compliant structure is at its base plus q(t) e (e: its
    ``direction``); q (m) is the history's ``indenter_<i>_structure_displacement``
    interpolated linearly to ``t`` (the history's rows are every ``history_every``
    steps, the snapshots' times need not be among them).  Without a history
    (the set-up at t = 0) q is the structure's initial q0.  Rigid bodies: 0.
    """
    out = np.zeros((len(indenters), 2))
    for i, ind in enumerate(indenters):
        if ind.structure is None:
            continue
        key = f"indenter_{i}_structure_displacement"
        if history is not None and key in history and len(history[key]):
            q = float(np.interp(t, np.asarray(history["time"]), np.asarray(history[key])))
        else:
            q = ind.structure.q0
        out[i] = q * np.asarray(ind.direction, dtype=float)
    return out


def draw_indenters(ax, indenters, t: float = 0.0, scale: float = 1e3, label: bool = False, history=None) -> list:
    """Outlines of ``indenters`` where they are at time ``t`` (s), filled grey, in mm (``scale``):
    the prescribed motion plus, for compliant structures, q(t) from ``history``
    (:func:`body_offsets`).  Returns the patches, one per body (vertices (K, 2) in mm)."""
    from matplotlib.patches import Polygon as PolygonPatch

    patches = []
    for i, (ind, offset) in enumerate(zip(indenters, body_offsets(indenters, history, t))):
        xy = (ind.outline(t) + offset) * scale
        patches.append(
            ax.add_patch(
                PolygonPatch(
                    xy,
                    closed=True,
                    facecolor="#9aa5b1",
                    edgecolor=OUTLINE["color"],
                    lw=OUTLINE["lw"],
                    alpha=0.9,
                    zorder=5,
                    label="indenter" if (label and i == 0) else None,
                )
            )
        )
        ax.update_datalim(xy)
    ax.autoscale_view()
    return patches


def draw_damage_current(ax, x, u, damage, real, dx: float, title: str = "", scale: float = 1e3):
    """Damage of the real nodes at their current positions (squares of side ~dx), in mm."""
    pos = (x[real] + u[real]) * scale
    fig_w = ax.figure.get_figwidth() * ax.get_position().width * 72.0  # points across the axes
    span = max(np.ptp(pos[:, 0]), np.ptp(pos[:, 1]), 1e-12) + dx * scale
    size = (1.3 * fig_w * dx * scale / span) ** 2  # a little overlap: no gaps between the squares
    art = ax.scatter(
        pos[:, 0],
        pos[:, 1],
        c=damage[real],
        s=size,
        marker="s",
        cmap="inferno",
        vmin=0.0,
        vmax=1.0,
        linewidths=0,
        rasterized=True,
    )
    ax.set_aspect("equal")
    ax.set_title(title, fontsize=9)
    ax.set_xlabel("x (mm)")
    return art


def plot_contact_history(data: dict, path: Path, times: list[float] | None = None) -> Path:
    """Load on each indenter (kN) over time (ms), with damage maps at three ``times`` (s;
    default: the snapshots nearest the first peak, the middle and the end of the run).

    ``data`` is :func:`icepd.output.run_dir.load_run` output plus ``snapshots`` and ``indenters``.
    """
    from icepd.figures.draw import _plt

    plt = _plt()
    hist, snaps, inds = data["history"], data.get("snapshots", []), data["indenters"]
    t = hist["time"]
    n_maps = 3 if snaps else 0
    fig = plt.figure(figsize=(12, 7.2 if n_maps else 3.8))
    gs = fig.add_gridspec(
        2 if n_maps else 1,
        max(n_maps, 1),
        height_ratios=[1.0, 1.35] if n_maps else [1.0],
        left=0.07,
        right=0.92 if any(k.endswith("_structure_displacement") for k in hist) else 0.98,  # room for q
        top=0.93,
        bottom=0.08,
        hspace=0.32,
        wspace=0.25,
    )
    ax = fig.add_subplot(gs[0, :])
    for i in range(len(inds)):
        ax.plot(t * 1e3, hist[f"indenter_{i}_load"] / 1e3, lw=0.9, label=f"indenter {i}: load along its direction")
    ax.set_xlabel("time (ms)")
    ax.set_ylabel("ice load (kN)")
    _draw_structures(ax, hist, len(inds))
    summary = data.get("summary", {})
    if summary.get("peak_force") is not None:
        f = summary.get("dominant_frequency")
        freq = f"; dominant frequency {f:.3g} Hz" if f else ""
        ax.set_title(
            f"peak {summary['peak_force'] / 1e3:.3g} kN, mean {summary['mean_force'] / 1e3:.3g} kN after "
            f"first contact; global pressure {summary['global_pressure'] / 1e6:.3g} MPa (peak / w h){freq}",
            fontsize=9,
        )
    if n_maps:
        snap_t = np.array([s["time"] for s in snaps])
        if times is None:
            load = hist["indenter_0_load"]
            times = [t[int(np.argmax(load))], 0.5 * t[-1], t[-1]]
        picks = [int(np.argmin(np.abs(snap_t - tt))) for tt in times]
        real = data["region"] == 0
        dx = _grid_spacing(data["x"])
        maps = []
        for k, j in enumerate(picks):
            ax.axvline(snaps[j]["time"] * 1e3, color="0.5", lw=0.8, ls="--")
            mx = fig.add_subplot(gs[1, k])
            maps.append(mx)
            art = draw_damage_current(
                mx,
                data["x"],
                snaps[j]["u"],
                snaps[j]["damage"],
                real,
                dx,
                title=f"damage at t = {snaps[j]['time'] * 1e3:.3g} ms",
            )
            draw_indenters(mx, inds, snaps[j]["time"], history=hist)
            _frame(mx, data["x"][real], inds, snaps[j]["time"], dx, history=hist)
            if k == 0:
                mx.set_ylabel("y (mm)")
        fig.colorbar(art, ax=maps, shrink=0.8, label="damage φ")
    ax.legend(fontsize=8, loc="upper right")
    path = Path(path)
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def _draw_structures(ax, hist: dict, n: int):
    """Compliant structures: their displacement q (mm, along the body's direction) on a second
    axis; returns that axis (None without a structure)."""
    keys = [f"indenter_{i}_structure_displacement" for i in range(n) if f"indenter_{i}_structure_displacement" in hist]
    if not keys:
        return None
    qx = ax.twinx()
    for key in keys:
        i = key.split("_")[1]
        qx.plot(hist["time"] * 1e3, np.asarray(hist[key]) * 1e3, color=Q_COLOR, lw=1.0, label=f"structure {i}: q")
    qx.set_ylabel("structure displacement q (mm)", color=Q_COLOR)
    qx.legend(fontsize=8, loc="lower right")
    return qx


def _grid_spacing(x: np.ndarray) -> float:
    xs = np.unique(x[:, 0])
    return float(np.min(np.diff(xs))) if len(xs) > 1 else 1.0


def frame_limits(x_real, inds, t, dx, margin=2.0, history=None, around=None) -> tuple[float, float, float, float]:
    """(xmin, xmax, ymin, ymax) (m) of a map at time ``t`` (s): the plate (``x_real`` (N, 2) m)
    and the indenters where they are (``history``: :func:`body_offsets`), with a margin of
    ``margin`` dx; with ``around`` (m), only the ice within that distance of the indenters' boxes."""
    boxes = [np.add(ind.bounds(t), (o[0], o[0], o[1], o[1])) for ind, o in zip(inds, body_offsets(inds, history, t))]
    xmin = min([x_real[:, 0].min()] + [b[0] for b in boxes]) - margin * dx
    xmax = max([x_real[:, 0].max()] + [b[1] for b in boxes]) + margin * dx
    ymin = min([x_real[:, 1].min()] + [b[2] for b in boxes]) - margin * dx
    ymax = max([x_real[:, 1].max()] + [b[3] for b in boxes]) + margin * dx
    # keep the plate in view when a body is much larger than it (a wide flat punch)
    px0, px1 = x_real[:, 0].min() - 0.25 * np.ptp(x_real[:, 0]), x_real[:, 0].max() + 0.25 * np.ptp(x_real[:, 0])
    py0, py1 = x_real[:, 1].min() - 0.25 * np.ptp(x_real[:, 1]), x_real[:, 1].max() + 0.25 * np.ptp(x_real[:, 1])
    lim = [max(xmin, px0), min(xmax, px1), max(ymin, py0), min(ymax, py1)]
    if around is not None and boxes:
        b = np.array(boxes)
        near = (b[:, 0].min() - around, b[:, 1].max() + around, b[:, 2].min() - around, b[:, 3].max() + around)
        lim = [max(lim[0], near[0]), min(lim[1], near[1]), max(lim[2], near[2]), min(lim[3], near[3])]
    return tuple(float(v) for v in lim)


def _frame(ax, x_real, inds, t, dx, scale=1e3, margin=2.0, history=None):
    """Axes limits (mm with ``scale``) of :func:`frame_limits`."""
    xmin, xmax, ymin, ymax = frame_limits(x_real, inds, t, dx, margin, history)
    ax.set_xlim(xmin * scale, xmax * scale)
    ax.set_ylim(ymin * scale, ymax * scale)


def contact_figures(data: dict, out: Path) -> list[Path]:
    """The run figures of a case with indenters (called from :func:`icepd.figures.run.plot_arrays`)."""
    return [plot_contact_history(data, Path(out) / "contact.png")]


def plot_width_pressure(widths, pressures, path: Path, thickness: float, label: str = "icepd (2D)") -> Path:
    """Global pressure (MPa) against structure width w (m), beside the ISO 19906 size effect
    p ∝ w^-0.16 drawn through the geometric mean of the points (trend only: C_R is not fitted)."""
    from icepd.figures.draw import _plt

    plt = _plt()
    w, p = np.asarray(widths, dtype=float), np.asarray(pressures, dtype=float)
    fig, ax = plt.subplots(figsize=(5.5, 4), constrained_layout=True)
    ax.loglog(w * 1e3, p / 1e6, "o-", label=label)
    ww = np.geomspace(w.min() * 0.8, w.max() * 1.25, 50)
    anchor = np.exp(np.mean(np.log(p))) * (ww / np.exp(np.mean(np.log(w)))) ** -0.16
    ax.loglog(ww * 1e3, anchor / 1e6, "k--", lw=1.0, label="ISO 19906 trend (w/h)^-0.16")
    slope = np.polyfit(np.log(w), np.log(p), 1)[0] if len(w) > 1 else float("nan")
    ax.set_xlabel("structure width w (mm)")
    ax.set_ylabel("global pressure F_peak / (w h) (MPa)")
    ax.set_title(f"h = {thickness * 1e3:.3g} mm; fitted exponent {slope:.2f}", fontsize=9)
    ax.legend(fontsize=8)
    path = Path(path)
    fig.savefig(path, dpi=130)
    plt.close(fig)
    return path


def contact_data_from_result(result) -> dict:
    """The entries :func:`icepd.figures.run.plot_arrays` needs for the contact figures, from a
    :class:`~icepd.output.result.Result` (empty without indenters)."""
    if result.model.contact is None:
        return {}
    from icepd.output.result import node_arrays

    snaps = [
        {"time": s["time"], "u": node_arrays(result.model, s["u"]), "damage": node_arrays(result.model, s["damage"])}
        for s in result.snapshots
    ]
    return {
        "indenters": result.model.contact.indenters,
        "snapshots": snaps,
        "region": result.region,
        "summary": result.summary,
    }


def contact_data_from_run(run_dir: Path, data: dict) -> dict:
    """The same from a run directory (``data``: its :func:`icepd.output.run_dir.load_run` arrays)."""
    inds = indenters_from_toml(data["case_toml"])
    if not inds:
        return {}
    return {"indenters": inds, "snapshots": load_snapshots(run_dir)}


def sweep_pressure_plot(rows: list[dict], path: Path) -> Path | None:
    """:func:`plot_width_pressure` of a sweep's finished rows (``indenter_width``,
    ``global_pressure``, ``peak_force``); None when fewer than two have a pressure."""
    done = [r for r in rows if r.get("status") in ("done", "cached") and r.get("global_pressure")]
    if len(done) < 2:
        return None
    done.sort(key=lambda r: float(r["indenter_width"]))
    w = np.array([float(r["indenter_width"]) for r in done])
    p = np.array([float(r["global_pressure"]) for r in done])
    h = float(done[0]["peak_force"]) / (w[0] * p[0])
    return plot_width_pressure(w, p, path, thickness=h)
