"""Drawing helpers every figure uses: matplotlib (imported lazily, Agg backend), maps, segments.

matplotlib is imported on first use so the core never needs a display; all
drawing works from plain arrays (a run's ``result.h5`` is enough).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


#: Fixed margins (figure fractions) for the figures of every run.  matplotlib's
#: constrained layout measures every text twice and drew each figure twice:
#: half of the 2 s the four run figures took at N = 400.
_RUN_MARGINS = {"left": 0.08, "right": 0.97, "bottom": 0.13, "top": 0.88, "wspace": 0.3}


def _run_figure(plt, ncols: int, figsize, **margins):
    fig, axes = plt.subplots(1, ncols, figsize=figsize)
    fig.subplots_adjust(**{**_RUN_MARGINS, **margins})
    return fig, axes


def grid_image(values: np.ndarray, grid_index: np.ndarray) -> np.ndarray:
    """(N,) node values -> image over the nodes' bounding box, NaN where there is no node."""
    index = grid_index - grid_index.min(axis=0)  # a subset (e.g. real nodes only) keeps its place
    ny, nx = index.max(axis=0) + 1
    img = np.full((ny, nx), np.nan)
    img[index[:, 0], index[:, 1]] = values
    return img


def _extent(x: np.ndarray, grid_index: np.ndarray, scale: float = 1e3):
    dx = _spacing(x)
    return [
        (x[:, 0].min() - dx / 2) * scale,
        (x[:, 0].max() + dx / 2) * scale,
        (x[:, 1].min() - dx / 2) * scale,
        (x[:, 1].max() + dx / 2) * scale,
    ]


def _spacing(x: np.ndarray) -> float:
    xs = np.unique(x[:, 0])
    return float(np.min(np.diff(xs))) if len(xs) > 1 else 1.0


def draw_field(ax, x, grid_index, values, title, cmap="viridis", vmin=None, vmax=None, label=""):
    img = ax.imshow(
        grid_image(values, grid_index),
        origin="lower",
        extent=_extent(x, grid_index),
        cmap=cmap,
        vmin=vmin,
        vmax=vmax,
        interpolation="nearest",
    )
    ax.set_title(title)
    ax.set_xlabel("x (mm)")
    ax.set_ylabel("y (mm)")
    ax.set_aspect("equal")
    ax.figure.colorbar(img, ax=ax, label=label, shrink=0.85)
    return img


def draw_segments(ax, segments, color="white", lw=0.6):
    from matplotlib.collections import LineCollection

    if segments is not None and len(segments):
        ax.add_collection(LineCollection(np.asarray(segments) * 1e3, colors=color, linewidths=lw))


def boundary_segments_from(data: dict, lx: float, ly: float):
    if "grain_seeds" not in data:
        return None
    from icepd.model.grains import polycrystal_from_arrays

    segments = polycrystal_from_arrays(data["grain_seeds"], data["grain_theta"]).boundary_segments(lx, ly)
    if data.get("cutouts"):  # grains are clipped with the shape
        from icepd.core.geometry import clip_outside

        segments = clip_outside(segments, data["cutouts"])
    return segments


def _legend_or_note(ax, note: str) -> None:
    """A legend when the panel has labelled lines, else ``note`` in its middle (no empty legend)."""
    if ax.get_legend_handles_labels()[0]:
        ax.legend()
    else:
        ax.text(0.5, 0.5, note, transform=ax.transAxes, ha="center", va="center", color="0.4")


def check_figure_path(path: Path, flag: str) -> None:
    """:class:`CaseError` unless a figure can be written to ``path`` (format, folder)."""
    from matplotlib.backend_bases import FigureCanvasBase

    from icepd.case import CaseError

    formats = FigureCanvasBase.get_supported_filetypes()
    if path.suffix.lstrip(".").lower() not in formats:
        raise CaseError(
            f"{flag} {path}: unknown figure format {path.suffix or '(none)'!r}; "
            f"use one of {', '.join('.' + f for f in sorted(formats))}"
        )
    if path.is_dir():
        raise CaseError(f"{flag} {path}: is a directory; give a file name, e.g. setup.png")
    if not path.absolute().parent.is_dir():
        raise CaseError(f"{flag} {path}: the folder {path.absolute().parent} does not exist")
