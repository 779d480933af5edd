"""The :class:`Result` of a run: node arrays in SI units, history and summary."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from icepd.case import Case
from icepd.model import Model


@dataclass
class Result:
    """Arrays over the N existing nodes (real and virtual), row-major grid order.

    Attributes:
        x: (N, 2) reference positions (m)
        u: (N, 2) displacements (m)
        v: (N, 2) velocities (m/s; zero for static runs)
        damage: (N,) damage in [0, 1] (pre-crack bonds count as broken)
        region: (N,) 0 real node, 1-4 virtual layer at left/right/bottom/top
        grid_index: (N, 2) (iy, ix) of each node in the (NY, NX) grid
        grain: (N,) grain id, or None for an isotropic plate
        history: time series (dynamic) or residual history (static)
        summary: scalars written to ``summary.json``
        out: run directory, when written
    """

    case: Case
    model: Model
    kind: str
    x: np.ndarray
    u: np.ndarray
    v: np.ndarray
    damage: np.ndarray
    region: np.ndarray
    grid_index: np.ndarray
    grain: np.ndarray | None
    history: dict
    summary: dict
    snapshots: list = field(default_factory=list)
    out: Path | None = None

    @property
    def real(self) -> np.ndarray:
        """(N,) bool: node belongs to the real plate."""
        return self.region == 0


def node_arrays(model: Model, grid_field: np.ndarray) -> np.ndarray:
    """(2, NY, NX) or (NY, NX) grid field -> (N, 2) or (N,) over existing nodes."""
    mask = model.lattice.exists
    if grid_field.ndim == 3:
        return np.stack([grid_field[0][mask], grid_field[1][mask]], axis=1)
    return grid_field[mask]
