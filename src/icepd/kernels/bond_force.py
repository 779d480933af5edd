"""The force kernel: bond forces, bond breaking and bond energies on plain arrays.

No boundary conditions, no I/O, no dataclasses: arrays in, arrays out.

For node ``i = (iy, ix)`` and stencil offset ``k`` the neighbour is
``j = (iy + dj[k], ix + di[k])``, the reference bond ``xi = (di, dj) dx``
and the relative displacement ``eta = u_j - u_i``.  With ``c = c_table[code]``
and ``w = weight_volume[k]`` (neighbour volume times its partial-volume
factor, m^3) the kernel computes

- nonlinear (Eq 5):  ``s = (|xi + eta| - |xi|) / |xi|``,
  ``f_i += c s w (xi + eta) / |xi + eta|`` (Eq 4);
- linear:            ``s = xi . eta / |xi|^2``, ``f_i += c s w xi / |xi|``.

``f`` is a force density (N/m^3).  A bond with ``s > s0_table[code]`` breaks
in this call: its code becomes 0 (``c_table[0] = 0``, ``s0_table[0] = inf``)
and it carries no force.  Per row it also sums, for the intact bonds, the
energy ``1/4 c s^2 |xi| w`` (each bond is seen from both ends, so summing over
all nodes and multiplying by the node volume gives the elastic energy in J),
the same quantity for bonds broken in this call, and their number.
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange


@njit(parallel=True, cache=True, fastmath=False, boundscheck=False)
def bond_forces(ux, uy, code, c_table, s0_table, off_di, off_dj, xi_x, xi_y, xi_len, weight_volume, linear,
                fx, fy, row_energy, row_broken_energy, row_broken_count):
    """Gather the internal force density of every node and break overstretched bonds.

    Arguments (shapes; K offsets, grid (NY, NX)):
        ux, uy: (NY, NX) displacements (m)
        code: (K, NY, NX) bond class codes, 0 = no bond; updated in place
        c_table, s0_table: (C,) bond constant (N/m^6) and critical stretch per class
        off_di, off_dj: (K,) int64 stencil offsets (grid units)
        xi_x, xi_y, xi_len: (K,) reference bond vector and length (m)
        weight_volume: (K,) neighbour volume times partial-volume factor (m^3)
        linear: bool, linearised kinematics
        fx, fy: (NY, NX) output force density (N/m^3)
        row_energy, row_broken_energy: (NY,) output, sum of 1/4 c s^2 |xi| w (J/m^3)
        row_broken_count: (NY,) output, directed bonds broken in this call
    """
    n_off = code.shape[0]
    ny = ux.shape[0]
    nx = ux.shape[1]
    for iy in prange(ny):
        for ix in range(nx):
            fx[iy, ix] = 0.0
            fy[iy, ix] = 0.0
        energy = 0.0
        broken_energy = 0.0
        broken = 0
        for k in range(n_off):
            di = off_di[k]
            dj = off_dj[k]
            jy = iy + dj
            if jy < 0 or jy >= ny:
                continue
            ix0 = max(0, -di)
            ix1 = min(nx, nx - di)
            ex = xi_x[k]
            ey = xi_y[k]
            length = xi_len[k]
            inv_len = 1.0 / length
            wv = weight_volume[k]
            code_k = code[k, iy]
            for ix in range(ix0, ix1):
                cd = code_k[ix]
                c = c_table[cd]
                etax = ux[jy, ix + di] - ux[iy, ix]
                etay = uy[jy, ix + di] - uy[iy, ix]
                if linear:
                    s = (ex * etax + ey * etay) * inv_len * inv_len
                    dirx = ex * inv_len
                    diry = ey * inv_len
                else:
                    yx = ex + etax
                    yy = ey + etay
                    cur = np.sqrt(yx * yx + yy * yy)
                    s = (cur - length) * inv_len
                    dirx = yx / cur
                    diry = yy / cur
                bond_energy = 0.25 * c * s * s * length * wv
                if s > s0_table[cd]:
                    code_k[ix] = 0
                    broken_energy += bond_energy
                    broken += 1
                else:
                    f = c * s * wv
                    fx[iy, ix] += f * dirx
                    fy[iy, ix] += f * diry
                    energy += bond_energy
        row_energy[iy] = energy
        row_broken_energy[iy] = broken_energy
        row_broken_count[iy] = broken
