"""Plain vectorised NumPy version of :func:`~icepd.kernels.bond_force.bond_forces`.

The baseline a user would write, used to check the compiled kernel and as the
benchmark's reference.  Same arguments, same results (to round-off).
"""

from __future__ import annotations

import numpy as np


def bond_forces_numpy(ux, uy, code, c_table, s0_table, off_di, off_dj, xi_x, xi_y, xi_len, weight_volume, linear,
                      fx, fy, row_energy, row_broken_energy, row_broken_count):
    """NumPy twin of the numba kernel; see its docstring for the arguments."""
    ny, nx = ux.shape
    fx[...] = 0.0
    fy[...] = 0.0
    row_energy[...] = 0.0
    row_broken_energy[...] = 0.0
    row_broken_count[...] = 0
    for k in range(code.shape[0]):
        di, dj = int(off_di[k]), int(off_dj[k])
        ys, yd = slice(max(0, -dj), min(ny, ny - dj)), slice(max(0, dj), min(ny, ny + dj))
        xs, xd = slice(max(0, -di), min(nx, nx - di)), slice(max(0, di), min(nx, nx + di))
        cd = code[k, ys, xs]
        c = c_table[cd]
        etax = ux[yd, xd] - ux[ys, xs]
        etay = uy[yd, xd] - uy[ys, xs]
        length = xi_len[k]
        if linear:
            s = (xi_x[k] * etax + xi_y[k] * etay) / length**2
            dirx, diry = xi_x[k] / length, xi_y[k] / length
        else:
            yx, yy = xi_x[k] + etax, xi_y[k] + etay
            cur = np.sqrt(yx * yx + yy * yy)
            s = (cur - length) / length
            dirx, diry = yx / cur, yy / cur
        energy = 0.25 * c * s * s * length * weight_volume[k]
        breaks = s > s0_table[cd]
        f = np.where(breaks, 0.0, c * s * weight_volume[k])
        fx[ys, xs] += f * dirx
        fy[ys, xs] += f * diry
        rows = np.arange(ny)[ys]
        row_energy[rows] += np.where(breaks, 0.0, energy).sum(axis=1)
        row_broken_energy[rows] += np.where(breaks, energy, 0.0).sum(axis=1)
        row_broken_count[rows] += breaks.sum(axis=1)
        code[k, ys, xs] = np.where(breaks, 0, cd)
