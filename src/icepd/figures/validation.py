"""Figures of a validation against FEM: maps of PD, FEM and their difference, centre-line profiles."""

from __future__ import annotations

from pathlib import Path

import numpy as np


def plot_validation(model, x, gi, u_pd, u_fem, sol, out: Path, report: dict, cb=None) -> list[Path]:
    """Maps (PD | FEM | PD - FEM) of u_x and u_y, and centre-line profiles (with the
    Cauchy-Born FEM solution ``cb`` when given); returns the PNG paths."""
    from icepd.figures.draw import _plt, draw_field, draw_segments

    plt = _plt()
    case = model.case
    p = case.plate
    segments = model.polycrystal.boundary_segments(p.lx, p.ly) if model.polycrystal is not None else None
    kin = case.solver.kinematics
    paths = []
    for a, name in enumerate(("u_x", "u_y")):
        pd, fe = u_pd[:, a] * 1e6, u_fem[:, a] * 1e6
        lo, hi = float(min(pd.min(), fe.min())), float(max(pd.max(), fe.max()))
        d = pd - fe
        dm = float(np.abs(d).max()) or 1.0
        wide = p.lx > 1.5 * p.ly
        fig, axes = plt.subplots(1, 3, figsize=(16, 4.2) if wide else (15, 4.6), constrained_layout=True)
        cmap = "RdBu_r" if a == 0 else "viridis"
        draw_field(axes[0], x, gi, pd, f"PD {name} (µm), {kin}", cmap=cmap, vmin=lo, vmax=hi, label="µm")
        draw_field(axes[1], x, gi, fe, f"FEM {name} (µm)", cmap=cmap, vmin=lo, vmax=hi, label="µm")
        draw_field(
            axes[2],
            x,
            gi,
            d,
            f"PD − FEM (µm), rel. L2 {report[name]['rel_l2'] * 100:.2f}%",
            cmap="RdBu_r",
            vmin=-dm,
            vmax=dm,
            label="µm",
        )
        for ax in axes:
            draw_segments(ax, segments, color="k", lw=0.4)
        fig.suptitle(f"{case.name}: {name}, PD ({case.grid.nx}×{case.grid.ny}, δ = {case.horizon * 1e3:.4g} mm) vs FEM")
        paths.append(out / f"maps_{name}.png")
        fig.savefig(paths[-1], dpi=110)
        plt.close(fig)

    # centre lines: the PD node column / row nearest the plate's centre lines
    xs, ys = np.unique(x[:, 0]), np.unique(x[:, 1])
    xc = xs[np.argmin(np.abs(xs - p.lx / 2))]
    yc = ys[np.argmin(np.abs(ys - p.ly / 2))]
    col, row = np.isclose(x[:, 0], xc), np.isclose(x[:, 1], yc)
    fine_y = np.linspace(0.0, p.ly, 401)
    fine_x = np.linspace(0.0, p.lx, 401)
    fem_col = sol.sample(np.column_stack([np.full_like(fine_y, xc), fine_y]))
    fem_row = sol.sample(np.column_stack([fine_x, np.full_like(fine_x, yc)]))
    if cb is not None:
        cb_col = cb.sample(np.column_stack([np.full_like(fine_y, xc), fine_y]))
        cb_row = cb.sample(np.column_stack([fine_x, np.full_like(fine_x, yc)]))
        cb_label = "FEM, lattice Cauchy-Born" + (" (linearised)" if kin == "linear" else " (nonlinear)")
    else:
        cb_label = None
    fig, axes = plt.subplots(2, 2, figsize=(11, 8), constrained_layout=True)
    step = max(1, int(col.sum()) // 50)
    stepr = max(1, int(row.sum()) // 50)
    for a, name in enumerate(("u_x", "u_y")):
        _profile_panel(
            axes[a, 0],
            fine_y,
            fem_col[:, a],
            cb_col[:, a] if cb is not None else None,
            cb_label,
            x[col, 1],
            u_pd[col, a],
            step,
            kin,
            name,
            "y",
            f"{name} along the vertical centre line x = {xc * 1e3:.4g} mm",
        )
        _profile_panel(
            axes[a, 1],
            fine_x,
            fem_row[:, a],
            cb_row[:, a] if cb is not None else None,
            cb_label,
            x[row, 0],
            u_pd[row, a],
            stepr,
            kin,
            name,
            "x",
            f"{name} along the horizontal centre line y = {yc * 1e3:.4g} mm",
        )
    fig.suptitle(f"{case.name}: PD vs FEM along the centre lines")
    paths.append(out / "profiles.png")
    fig.savefig(paths[-1], dpi=110)
    plt.close(fig)
    return paths


def _profile_panel(ax, fine, fem_vals, cb_vals, cb_label, pd_pos, pd_vals, step, kin, name, axis, title):
    """One centre-line profile: FEM (and Cauchy-Born FEM) as lines, every ``step``-th PD node as markers (µm)."""
    order = np.argsort(pd_pos)
    ax.plot(fine * 1e3, fem_vals * 1e6, "k-", lw=1.2, label="FEM (linear)")
    if cb_vals is not None:
        ax.plot(fine * 1e3, cb_vals * 1e6, "C0--", lw=1.2, label=cb_label)
    ax.plot(
        pd_pos[order][::step] * 1e3,
        pd_vals[order][::step] * 1e6,
        "o",
        ms=3.5,
        mfc="none",
        color="C3",
        label=f"PD ({kin})",
    )
    ax.set_xlabel(f"{axis} (mm)")
    ax.set_ylabel(f"{name} (µm)")
    ax.set_title(title)
    ax.legend()
