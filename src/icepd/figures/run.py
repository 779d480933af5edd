"""The figures of a run: displacement maps, damage with grain boundaries, histories, set-up; the dispatcher.

matplotlib is imported lazily (Agg backend) so the core never needs a display.
All plotting works from plain arrays, so ``icepd plot RUN_DIR`` can redraw a
run from its ``result.h5`` alone.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from icepd.figures.draw import (
    _extent,
    _legend_or_note,
    _plt,
    _run_figure,
    boundary_segments_from,
    draw_field,
    draw_segments,
    grid_image,
)
from icepd.output.run_dir import load_run


def plot_arrays(data: dict, out: Path, lx: float, ly: float, title: str = "") -> list[Path]:
    """Write displacement, damage and history figures from run arrays; return the paths."""
    plt = _plt()
    out = Path(out)
    x, gi = data["x"], data["grid_index"]
    paths = []
    fig, axes = _run_figure(plt, 2, (11, 4.5), left=0.06, right=0.98, wspace=0.25)
    for ax, comp, name in zip(axes, (0, 1), ("u_x", "u_y")):
        draw_field(ax, x, gi, data["u"][:, comp] * 1e6, f"{name} (µm)", cmap="RdBu_r", label="µm")
    fig.suptitle(title)
    paths.append(out / "displacement.png")
    fig.savefig(paths[-1], dpi=130)
    plt.close(fig)

    fig, ax = _run_figure(plt, 1, (6, 5.2), left=0.1, right=0.98, bottom=0.1, top=0.92)
    draw_field(ax, x, gi, data["damage"], "damage φ", cmap="inferno", vmin=0.0, vmax=1.0)
    draw_segments(ax, boundary_segments_from(data, lx, ly), color="cyan", lw=0.5)
    if data.get("indenters"):  # the bodies where they are at the end of the run
        from icepd.figures.contact import draw_indenters

        hist = data["history"]
        draw_indenters(ax, data["indenters"], float(hist["time"][-1]), history=hist)
    ax.set_title(f"damage φ {title}")
    paths.append(out / "damage.png")
    fig.savefig(paths[-1], dpi=150)
    plt.close(fig)

    hist = data["history"]
    if "time" in hist:
        fig, ax = _run_figure(plt, 1, (6.5, 4), left=0.13, top=0.92)
        t = hist["time"] * 1e6
        for key in ("kinetic_energy", "elastic_energy", "dissipated_energy", "external_work"):
            if key in hist:
                ax.plot(t, hist[key], label=key.replace("_", " "))
        ax.set_xlabel("time (µs)")
        ax.set_ylabel("energy (J)")
        ax.legend()
        ax.set_title("energy history")
        paths.append(out / "history.png")
        fig.savefig(paths[-1], dpi=130)
        plt.close(fig)
        if "broken_grain_boundary" in hist:
            paths.append(plot_fracture_history(hist, out / "fracture_history.png"))
        if data.get("indenters"):
            from icepd.figures.contact import contact_figures

            paths += contact_figures(data, out)
    elif "residual" in hist and len(hist["residual"]):
        fig, ax = _run_figure(plt, 1, (6.5, 4), left=0.13, top=0.92)
        ax.semilogy(hist["iteration"], hist["residual"])
        ax.set_xlabel("ADR iteration")
        ax.set_ylabel("||F_int + b|| / ||b||")
        ax.set_title("static convergence")
        paths.append(out / "convergence.png")
        fig.savefig(paths[-1], dpi=130)
        plt.close(fig)
    if "path_force" in hist:  # quasi-static strength test
        from icepd.figures.strength import plot_force_displacement

        paths.append(plot_force_displacement(data, out / "force_displacement.png", lx, ly, title))
    return paths


def plot_fracture_history(hist: dict, path: Path) -> Path:
    """Broken bonds by class, reaction forces and crack extension over time."""
    plt = _plt()
    t = hist["time"] * 1e6
    fig, axes = _run_figure(plt, 3, (15, 4), left=0.06, right=0.99, top=0.92, wspace=0.27)
    ax = axes[0]
    ax.plot(t, hist["broken_grain_boundary"], label="grain boundary")
    ax.plot(t, hist["broken_interior"], label="grain interior")
    ax.set_ylabel("broken bonds")
    ax.set_title("broken bonds by class")
    ax.legend()
    ax = axes[1]
    for key in sorted(k for k in hist if k.startswith("reaction_") and k.endswith("_x")):
        ax.plot(t, hist[key], label=key.replace("reaction_", "").replace("_", " "))
    ax.set_ylabel("force on the layer (N)")
    ax.set_title("reaction forces")
    _legend_or_note(ax, "no fixed or moving layers")
    ax = axes[2]
    for key in sorted(k for k in hist if k.startswith("crack_extension_")):
        ax.plot(t, np.asarray(hist[key]) * 1e3, label=f"notch {key.rsplit('_', 1)[1]}")
    ax.set_ylabel("crack extension (mm)")
    ax.set_title("crack extension from each notch tip")
    _legend_or_note(ax, "no pre-cracks")
    for ax in axes:
        ax.set_xlabel("time (µs)")
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return Path(path)


def damage_montage(runs: list[dict], rows: list, cols: list, row_label: str, col_label: str, path: Path) -> Path:
    """Grid of damage maps (as the paper's Fig 16): ``runs`` items carry
    ``row``, ``col`` and ``run_dir``; missing or failed runs stay blank."""
    import tomllib

    plt = _plt()
    fig, axes = plt.subplots(
        len(rows), len(cols), figsize=(3.2 * len(cols), 3.0 * len(rows)), squeeze=False, constrained_layout=True
    )
    for ax in axes.ravel():
        ax.set_xticks([])
        ax.set_yticks([])
    for run in runs:
        if run.get("run_dir") is None or not (Path(run["run_dir"]) / "result.h5").is_file():
            continue
        r, c = rows.index(run["row"]), cols.index(run["col"])
        data = load_run(run["run_dir"])
        case = tomllib.loads(data["case_toml"])
        lx, ly = case["plate"]["lx"], case["plate"]["ly"]
        real = data["region"] == 0
        ax = axes[r, c]
        ax.imshow(
            grid_image(np.where(real, data["damage"], np.nan), data["grid_index"]),
            origin="lower",
            extent=_extent(data["x"], data["grid_index"]),
            cmap="inferno",
            vmin=0,
            vmax=1,
            interpolation="nearest",
        )
        draw_segments(ax, boundary_segments_from(data, lx, ly), color="cyan", lw=0.3)
        if "indenter" in case:  # the bodies where they are at the end of the run
            from icepd.figures.contact import draw_indenters, indenters_from_toml

            hist = data["history"]
            draw_indenters(ax, indenters_from_toml(data["case_toml"]), float(hist["time"][-1]), history=hist)
        ax.set_xlim(0, lx * 1e3)
        ax.set_ylim(0, ly * 1e3)
    for r, value in enumerate(rows):
        axes[r, 0].set_ylabel(f"{row_label} = {value}")
    for c, value in enumerate(cols):
        axes[0, c].set_title(f"{col_label} = {value}")
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return Path(path)


def plot_result(result, out: Path) -> list[Path]:
    """Figures of a :class:`~icepd.output.result.Result` into ``out``."""
    data, lx, ly, title = figure_data(result)
    return plot_arrays(data, out, lx, ly, title=title)


def figure_data(result) -> tuple[dict, float, float, str]:
    """The arguments of :func:`plot_arrays` for a :class:`~icepd.output.result.Result`:
    (arrays and shapes, plate lx (m), plate ly (m), title); plain data that pickles
    (the figure process of :mod:`icepd.driver.background` draws from it)."""
    data = {
        "x": result.x,
        "grid_index": result.grid_index,
        "u": result.u,
        "damage": result.damage,
        "history": result.history,
    }
    if result.kind == "quasistatic":
        from icepd.figures.strength import snapshot_nodes

        data.update(summary=result.summary, region=result.region, snapshots=snapshot_nodes(result))
    if result.model.polycrystal is not None:
        data["grain_seeds"] = result.model.polycrystal.seeds
        data["grain_theta"] = result.model.polycrystal.theta
        data["cutouts"] = result.model.lattice.cutouts
    from icepd.figures.contact import contact_data_from_result

    data.update(contact_data_from_result(result))
    p = result.case.plate
    return data, p.lx, p.ly, result.case.name


def plot_run_dir(run_dir: Path) -> list[Path]:
    """Redraw the figures of a run directory from its ``result.h5``."""
    import tomllib

    from icepd.figures.contact import contact_data_from_run

    data = load_run(run_dir)
    data.update(contact_data_from_run(run_dir, data))
    case = tomllib.loads(data["case_toml"])
    from icepd.core.geometry import cutout_shapes_from_tables

    data["cutouts"] = cutout_shapes_from_tables(case.get("cutout", []), case.get("plate"))
    return plot_arrays(data, Path(run_dir), case["plate"]["lx"], case["plate"]["ly"], title=case.get("name", ""))


def draw_shapes(ax, model) -> list:
    """Outline the cut-outs (solid) and the regions of conditions (dashed, labelled
    with the condition's name) on a set-up plot in mm; returns legend handles."""
    from matplotlib.lines import Line2D

    from icepd.core.geometry import cutout_shapes, region_outline

    handles, limits = [], (ax.get_xlim(), ax.get_ylim())
    for shape in cutout_shapes(model.case):
        xy = shape.outline() * 1e3
        ax.plot(xy[:, 0], xy[:, 1], color="#2ca02c", lw=1.2)
    if model.case.cutout:
        handles.append(Line2D([], [], color="#2ca02c", lw=1.2, label="cut-out"))
    for cond, bc in zip(model.loads.conditions, model.case.bc):
        if bc.region is None:
            continue
        xy = region_outline(bc.region) * 1e3
        ax.plot(xy[:, 0], xy[:, 1], color="k", lw=0.8, ls="--")
        centre = (xy[:-1, 0].mean(), xy[:-1, 1].mean())
        up = centre[1] < 0.5e3 * model.case.plate.ly  # label on the side towards the plate's middle
        ax.annotate(
            cond.name,
            centre,
            textcoords="offset points",
            xytext=(0, 9 if up else -9),
            ha="center",
            va="bottom" if up else "top",
            fontsize=7,
        )
    if any(bc.region is not None for bc in model.case.bc):
        handles.append(Line2D([], [], color="k", lw=0.8, ls="--", label="condition region"))
    ax.set_xlim(*limits[0])  # shapes reaching past the plate do not widen the view
    ax.set_ylim(*limits[1])
    return handles


def plot_setup(model, path: Path) -> Path:
    """The set-up as in the paper's Figs 3 and 12: plate, virtual layers,
    loaded and fixed regions, notches and grains."""
    from matplotlib.colors import ListedColormap
    from matplotlib.patches import Patch

    plt = _plt()
    lat, loads = model.lattice, model.loads
    codes = np.full(lat.shape, np.nan)
    codes[lat.real] = 0
    codes[loads.held.any(axis=0) & lat.exists] = 1
    codes[(loads.driven | loads.displaced).any(axis=0)] = 2
    codes[(loads.body_force != 0).any(axis=0)] = 3
    codes[loads.no_fail & lat.real] = 4
    colors = ["#dfe9f3", "#555555", "#d62728", "#1f77b4", "#ff9f1c"]
    labels = ["plate", "fixed", "prescribed velocity or displacement", "traction or force (body force)", "no-fail zone"]
    x, y = lat.coordinates
    dx = lat.dx
    extent = [(x.min() - dx / 2) * 1e3, (x.max() + dx / 2) * 1e3, (y.min() - dx / 2) * 1e3, (y.max() + dx / 2) * 1e3]
    fig, ax = plt.subplots(figsize=(6.5, 6), constrained_layout=True)
    ax.imshow(
        codes, origin="lower", extent=extent, cmap=ListedColormap(colors), vmin=-0.5, vmax=4.5, interpolation="nearest"
    )
    if model.polycrystal is not None:
        from icepd.core.geometry import clip_outside

        segments = model.polycrystal.boundary_segments(model.case.plate.lx, model.case.plate.ly)
        draw_segments(ax, clip_outside(segments, model.lattice.cutouts), color="k", lw=0.5)
    for pc in model.case.precrack:
        ax.plot([pc.start[0] * 1e3, pc.end[0] * 1e3], [pc.start[1] * 1e3, pc.end[1] * 1e3], color="m", lw=2.5)
    handles = [Patch(color=c, label=lab) for c, lab in zip(colors, labels)]
    if model.case.precrack:
        handles.append(Patch(color="m", label="pre-crack"))
    handles += draw_shapes(ax, model)
    if model.contact is not None:  # the indenters at t = 0 (a structure at its q0)
        from icepd.figures.contact import OUTLINE, draw_indenters

        draw_indenters(ax, model.contact.indenters, 0.0)
        handles.append(Patch(facecolor="#9aa5b1", edgecolor=OUTLINE["color"], label="indenter (rigid)"))
    ax.legend(handles=handles, loc="upper center", bbox_to_anchor=(0.5, -0.08), ncol=3, fontsize=8)
    ax.set_xlabel("x (mm)")
    ax.set_ylabel("y (mm)")
    ax.set_title(f"{model.case.name}: {lat.nx}×{lat.ny} nodes, δ = {lat.stencil.horizon * 1e3:.4g} mm")
    ax.set_aspect("equal")
    path = Path(path)
    fig.savefig(path, dpi=150)
    plt.close(fig)
    return path
