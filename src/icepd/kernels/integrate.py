"""Node-wise kernels of the time integrators: one fused pass instead of NumPy temporaries.

Arrays ``u, v, f, body, lam, f_old`` are (2, NY, NX) float64; ``free`` is a
(2, NY, NX) uint8 (1 = component integrated by the equation of motion).
Sums are formed per row and reduced in row order, so every result is the
same bit for bit whatever the number of threads.
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange


@njit(parallel=True, cache=True, boundscheck=False)
def kick_drift(u, v, f, body, free, has_body, inv_rho, hdt, dt, kicks, drift):
    """Velocity Verlet node update with acceleration ``a = free (f + body) / rho``.

    ``kicks`` half kicks ``v += hdt a`` (0, 1 or 2), then, with ``drift``,
    ``u += dt v``.  Two kicks and a drift are the end of one step and the
    start of the next (same force); ``body`` is read only with ``has_body``.
    """
    nc, ny, nx = u.shape
    for iy in prange(ny):
        for c in range(nc):
            if has_body:
                for ix in range(nx):
                    a = (f[c, iy, ix] + body[c, iy, ix]) * inv_rho
                    a = a if free[c, iy, ix] != 0 else 0.0
                    vv = v[c, iy, ix]
                    if kicks >= 1:
                        vv = vv + hdt * a
                    if kicks >= 2:
                        vv = vv + hdt * a
                    v[c, iy, ix] = vv
                    if drift:
                        u[c, iy, ix] += dt * vv
            else:
                for ix in range(nx):
                    a = f[c, iy, ix] * inv_rho
                    a = a if free[c, iy, ix] != 0 else 0.0
                    vv = v[c, iy, ix]
                    if kicks >= 1:
                        vv = vv + hdt * a
                    if kicks >= 2:
                        vv = vv + hdt * a
                    v[c, iy, ix] = vv
                    if drift:
                        u[c, iy, ix] += dt * vv


@njit(parallel=True, cache=True, boundscheck=False)
def masked_square_sum(v, free, row_sum):
    """``sum free v^2`` over all components, per row into ``row_sum`` (NY,), then in row order."""
    nc, ny, nx = v.shape
    for iy in prange(ny):
        s = 0.0
        for c in range(nc):
            for ix in range(nx):
                x = v[c, iy, ix]
                s += x * x if free[c, iy, ix] != 0 else 0.0
        row_sum[iy] = s
    total = 0.0
    for iy in range(ny):
        total += row_sum[iy]
    return total


@njit(cache=True, boundscheck=False)
def sparse_dot(flat, index, values):
    """``sum flat[index] * values`` in index order (serial, reproducible)."""
    s = 0.0
    for i in range(index.shape[0]):
        s += flat[index[i]] * values[i]
    return s


@njit(parallel=True, cache=True, boundscheck=False)
def adr_measure(u, v, f, body, free, lam, f_old, row_num, row_den, row_res):
    """First ADR pass over the nodes, after a force evaluation ``f``.

    ``f_new = free (f + body)``; the local stiffness ``k = -(f_new - f_old) /
    (lam v)`` (0 where v = 0); per row ``sum u^2 k``, ``sum u^2`` and
    ``sum f_new^2``; then ``f_old = f_new``.  Returns the three totals.
    """
    nc, ny, nx = u.shape
    for iy in prange(ny):
        num = 0.0
        den = 0.0
        res = 0.0
        for c in range(nc):
            for ix in range(nx):
                fn = (f[c, iy, ix] + body[c, iy, ix]) if free[c, iy, ix] != 0 else 0.0
                vv = v[c, iy, ix]
                k = -(fn - f_old[c, iy, ix]) / (lam[c, iy, ix] * vv) if vv != 0.0 else 0.0
                uu = u[c, iy, ix] * u[c, iy, ix]
                num += uu * k
                den += uu
                res += fn * fn
                f_old[c, iy, ix] = fn
        row_num[iy] = num
        row_den[iy] = den
        row_res[iy] = res
    tn = 0.0
    td = 0.0
    tr = 0.0
    for iy in range(ny):
        tn += row_num[iy]
        td += row_den[iy]
        tr += row_res[iy]
    return tn, td, tr


@njit(parallel=True, cache=True, boundscheck=False)
def adr_update(u, v, f_new, lam, damping):
    """Second ADR pass: ``v = ((2 - c) v + 2 f_new / lam) / (2 + c)``, ``u += v``."""
    nc, ny, nx = u.shape
    a = 2.0 - damping
    b = 2.0 + damping
    for iy in prange(ny):
        for c in range(nc):
            for ix in range(nx):
                vv = (v[c, iy, ix] * a + 2.0 * f_new[c, iy, ix] / lam[c, iy, ix]) / b
                v[c, iy, ix] = vv
                u[c, iy, ix] += vv
