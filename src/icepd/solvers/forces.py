"""The internal force field of a model: the kernel with its work arrays."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from icepd.kernels import numba_threads, threads_for
from icepd.kernels.bond_force import BLOCK, gather_forces, half_stencil, pair_forces
from icepd.kernels.buffers import work_array
from icepd.model import Model
from icepd.model.lattice import neighbour_view

PRECISIONS = ("float64", "float32")
#: a (2, 1, 1) float32 placeholder for the node kernels' ``u_single`` in float64 runs
NO_SINGLE = np.zeros((2, 1, 1), dtype=np.float32)


@dataclass
class ForceResult:
    """One force evaluation.  ``force`` is a (2, NY, NX) view into the field's
    buffer (N/m^3), valid until the next call."""

    force: np.ndarray
    elastic_energy: float  # J, intact bonds after this call (nan when not asked for)
    broken_energy: float  # J, stored in the bonds broken in this call
    broken: int  # bonds (pairs) broken in this call


def codes_symmetric(code: np.ndarray, stencil) -> bool:
    """True when both stored copies of every bond carry the same class code."""
    for k in range(stencil.size):
        kk = int(stencil.opposite[k])
        if kk <= k:
            continue
        src, twin = neighbour_view(code[kk], int(stencil.di[k]), int(stencil.dj[k]))
        if not np.array_equal(code[k][src], twin):
            return False
    return True


class ForceField:
    """Evaluate internal force densities of ``model`` and break bonds.

    ``linear`` selects linearised kinematics; ``breaking=False`` uses an
    infinite critical stretch for every bond (the model's bond state is then
    never changed; the pair kernel runs its loop without the break test).
    The pair kernel (each bond pair once) is used when the two copies of
    every bond agree, the gather kernel otherwise
    (``self.kernel`` says which).  ``threads`` (default: by problem size,
    :func:`~icepd.kernels.threads_for`) is the number of numba threads its
    calls use (``self.threads``; the solvers run their node passes under the
    same setting); results are the same bit for bit for any number.

    ``precision="float32"`` runs the pair kernel in single precision on a
    float32 copy of ``u`` (``self.u_single``; the solvers keep it up to date,
    :meth:`evaluate` otherwise copies ``u`` into it): ``self.force`` is then
    float32.  Displacements, velocities and energies stay float64.
    """

    def __init__(
        self, model: Model, linear: bool, breaking: bool, precision: str = "float64", threads: int | None = None
    ):
        if precision not in PRECISIONS:
            raise ValueError(f"precision must be one of {PRECISIONS}, got {precision!r}")
        lat = model.lattice
        st = lat.stencil
        self.model = model
        self.linear = bool(linear)
        self.breaking = bool(breaking)
        self.precision = precision
        self.code = model.bonds.code
        self.c_table = np.ascontiguousarray(model.bonds.c_table, dtype=np.float64)
        bonds = model.bonds
        s0 = bonds.break_table if breaking else np.full_like(bonds.s0_table, np.inf)
        self.s0_table = np.ascontiguousarray(s0, dtype=np.float64)
        #: the kernel's softening tables (``soft`` of :func:`~icepd.kernels.bond_force.pair_forces`), None
        #: for brittle bonds; without ``breaking`` the bonds stay elastic
        self.soft = None
        if bonds.softening is not None and breaking:
            from icepd.core.softening import kernel_tables

            self.soft = (*kernel_tables(bonds.s0_table, bonds.softening)[1:], bonds.stretch_max)
        #: (C,) compressive break stretch (< 0; -inf: never), None when bonds fail in tension only
        self.sc_table = None
        if bonds.compress_table is not None and breaking:
            self.sc_table = np.ascontiguousarray(bonds.compress_table, dtype=np.float64)
        #: (C,) stretch of a crushed bond's residual strength, None when bonds break in compression
        self.sr_table = None
        #: the kernel's (s0, sc) tables with crushed bonds: -inf on the twin codes, which the
        #: vectorised loop so leaves to the kernel's crushed pass (bond_force._crushed_row)
        self._crush_tables = None
        if bonds.plastic is not None and breaking:
            self.sr_table = np.ascontiguousarray(bonds.residual_table, dtype=np.float64)
            n = bonds.classes
            twin = np.arange(len(self.c_table)) >= n
            self._crush_tables = (np.where(twin, -np.inf, self.s0_table), np.where(twin, -np.inf, self.sc_table))
        self.di = np.ascontiguousarray(st.di, dtype=np.int64)
        self.dj = np.ascontiguousarray(st.dj, dtype=np.int64)
        self.xi_x = np.ascontiguousarray(st.di * lat.dx, dtype=np.float64)
        self.xi_y = np.ascontiguousarray(st.dj * lat.dx, dtype=np.float64)
        self.xi_len = np.ascontiguousarray(st.length, dtype=np.float64)
        self.weight_volume = np.ascontiguousarray(st.weight * lat.volume, dtype=np.float64)
        self.half = half_stencil(st.di, st.dj)
        self.opposite = np.ascontiguousarray(st.opposite, dtype=np.int64)
        self.volume = lat.volume
        ny, nx = lat.shape
        pairwise = int(np.abs(st.dj).max(initial=0)) <= BLOCK and codes_symmetric(self.code, st)
        self.kernel = "pair" if pairwise else "gather"
        single = precision == "float32"
        if self.soft is not None and (single or not pairwise):
            raise ValueError("softening bonds need the pair kernel in float64")
        if self.sc_table is not None and not pairwise:
            raise ValueError("compressive failure needs the pair kernel")
        if self.sr_table is not None and single:
            raise ValueError("crushed bonds need the pair kernel in float64")
        if single and not pairwise:
            raise ValueError(
                "precision 'float32' needs the pair kernel: both copies of every bond must have the same "
                "code and |dj| <= BLOCK"
            )
        fdt = np.float32 if single else np.float64
        self.force = work_array((2, ny, nx), fdt)
        self._escr = work_array((ny, nx), fdt)
        self._tx = work_array((ny, nx), fdt) if pairwise else None
        self._ty = work_array((ny, nx), fdt) if pairwise else None
        self._flag = work_array((ny, nx), np.uint8) if pairwise else None
        self.u_single = work_array((2, ny, nx), np.float32) if single else NO_SINGLE
        if single:
            f32 = lambda a: np.ascontiguousarray(a, dtype=np.float32)  # noqa: E731
            self._tables32 = tuple(
                f32(a) for a in (self.c_table, self.s0_table, self.xi_x, self.xi_y, self.xi_len, self.weight_volume)
            )
            self._sc32 = f32(self.sc_table) if self.sc_table is not None else None
        self._row_energy = np.zeros(ny)
        self._row_broken_energy = np.zeros(ny)
        self._row_broken = np.zeros(ny, dtype=np.int64)
        self.bond_updates = model.bonds.directed_count
        self.threads = threads_for(self.bond_updates) if threads is None else int(threads)

    def nbytes(self) -> int:
        """Bytes of the field's own work arrays."""
        arrays = (
            self.force,
            self._escr,
            self._tx,
            self._ty,
            self._flag,
            self._row_energy,
            self._row_broken_energy,
            self._row_broken,
        ) + ((self.u_single,) if self.precision == "float32" else ())
        return sum(a.nbytes for a in arrays if a is not None)

    @property
    def single(self) -> bool:
        return self.precision == "float32"

    def evaluate(self, u: np.ndarray, energy: bool = True, u_is_current: bool = False) -> tuple[float, float, int]:
        """Fill ``self.force`` for displacements ``u`` (2, NY, NX) (m); break bonds.

        Returns (elastic energy J or nan without ``energy``, energy of the bonds
        broken in this call J, pairs broken in this call).  In float32,
        ``u_is_current`` says that ``self.u_single`` already holds ``u``.
        """
        with numba_threads(self.threads):
            if self.single:
                if not u_is_current:
                    np.copyto(self.u_single, u, casting="same_kind")
            self._kernel(u, energy)
        broken = int(self._row_broken.sum()) // 2
        broken_energy = float(self._row_broken_energy.sum()) * self.volume if broken else 0.0
        elastic = float(self._row_energy.sum()) * self.volume if energy else math.nan
        return elastic, broken_energy, broken

    def pair_arguments(self, u: np.ndarray, energy: bool) -> tuple:
        """The arguments of :func:`~icepd.kernels.bond_force.pair_forces` for displacements ``u``
        (2, NY, NX) (in float32 it reads ``self.u_single`` instead), writing ``self.force``."""
        if self.kernel != "pair":
            raise ValueError("pair_arguments: this field uses the gather kernel")
        if self.single:
            c, s0, xx, xy, xl, wv = self._tables32
            sc = self._sc32
            u = self.u_single
        else:
            c, s0, xx, xy, xl, wv = self.c_table, self.s0_table, self.xi_x, self.xi_y, self.xi_len, self.weight_volume
            sc = self.sc_table
        limits = s0 if sc is None else (s0, sc)  # the kernel's breaking rule (bond_force._breaks)
        if self._crush_tables is not None:  # crushed, not broken, in compression
            s0, sc = self._crush_tables
            limits = (s0, sc, self.sr_table, self.model.bonds.plastic)
        return (
            u[0],
            u[1],
            self.code,
            c,
            limits if self.breaking else None,
            self.soft,
            self.di,
            self.dj,
            xx,
            xy,
            xl,
            wv,
            self.half,
            self.opposite,
            self.linear,
            bool(energy),
            self.force[0],
            self.force[1],
            self._escr,
            self._tx,
            self._ty,
            self._flag,
            self._row_energy,
            self._row_broken_energy,
            self._row_broken,
        )

    def _kernel(self, u: np.ndarray, energy: bool) -> None:
        if self.kernel == "pair":
            pair_forces(*self.pair_arguments(u, energy))
        else:
            gather_forces(
                u[0],
                u[1],
                self.code,
                self.c_table,
                self.s0_table,
                self.di,
                self.dj,
                self.xi_x,
                self.xi_y,
                self.xi_len,
                self.weight_volume,
                self.linear,
                bool(energy),
                self.force[0],
                self.force[1],
                self._escr,
                self._row_energy,
                self._row_broken_energy,
                self._row_broken,
            )

    def __call__(self, u: np.ndarray, energy: bool = True) -> ForceResult:
        """Force density for displacements ``u`` (2, NY, NX) (m)."""
        elastic, broken_energy, broken = self.evaluate(u, energy)
        return ForceResult(force=self.force, elastic_energy=elastic, broken_energy=broken_energy, broken=broken)
