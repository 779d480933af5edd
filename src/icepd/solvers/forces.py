"""The internal force field of a model: the kernel with its work arrays."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..kernels import bond_forces
from ..model import Model


@dataclass
class ForceResult:
    """One force evaluation.  ``force`` is a (2, NY, NX) view into the field's
    buffer (N/m^3), valid until the next call."""

    force: np.ndarray
    elastic_energy: float  # J, intact bonds after this call
    broken_energy: float   # J, stored in the bonds broken in this call
    broken: int            # bonds (pairs) broken in this call


class ForceField:
    """Evaluate internal force densities of ``model`` and break bonds.

    ``linear`` selects linearised kinematics; ``breaking=False`` uses an
    infinite critical stretch for every bond (the model's bond state is then
    never changed).
    """

    def __init__(self, model: Model, linear: bool, breaking: bool):
        lat = model.lattice
        st = lat.stencil
        self.model = model
        self.linear = bool(linear)
        self.code = model.bonds.code
        self.c_table = np.ascontiguousarray(model.bonds.c_table, dtype=np.float64)
        s0 = model.bonds.s0_table if breaking else np.full_like(model.bonds.s0_table, np.inf)
        self.s0_table = np.ascontiguousarray(s0, dtype=np.float64)
        self.di = np.ascontiguousarray(st.di, dtype=np.int64)
        self.dj = np.ascontiguousarray(st.dj, dtype=np.int64)
        self.xi_x = st.di * lat.dx
        self.xi_y = st.dj * lat.dx
        self.xi_len = np.ascontiguousarray(st.length)
        self.weight_volume = st.weight * lat.volume
        self.volume = lat.volume
        ny, nx = lat.shape
        self.force = np.zeros((2, ny, nx))
        self._row_energy = np.zeros(ny)
        self._row_broken_energy = np.zeros(ny)
        self._row_broken = np.zeros(ny, dtype=np.int64)
        self.bond_updates = model.bonds.directed_count

    def __call__(self, u: np.ndarray) -> ForceResult:
        """Force density for displacements ``u`` (2, NY, NX) (m)."""
        bond_forces(u[0], u[1], self.code, self.c_table, self.s0_table, self.di, self.dj,
                    self.xi_x, self.xi_y, self.xi_len, self.weight_volume, self.linear,
                    self.force[0], self.force[1], self._row_energy, self._row_broken_energy, self._row_broken)
        return ForceResult(
            force=self.force,
            elastic_energy=float(self._row_energy.sum()) * self.volume,
            broken_energy=float(self._row_broken_energy.sum()) * self.volume,
            broken=int(self._row_broken.sum()) // 2,
        )
