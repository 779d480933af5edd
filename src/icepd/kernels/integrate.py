"""Node-wise kernels of the time integrators: one fused pass instead of NumPy temporaries.

Arrays ``u, v, f, body, lam, f_old`` are (2, NY, NX) float64; ``free`` is a
(2, NY, NX) uint8 (1 = component integrated by the equation of motion).
Sums are formed per row and reduced in row order, so every result is the
same bit for bit whatever the number of threads.  Small grids run them on one thread
(:func:`icepd.kernels.dispatch.threads`).
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

from icepd.kernels.jit import kernel, loop_body

# Row sums may be vectorised (reassociated within a row): a fixed order for a
# given build, so still reproducible; never changes more than round-off.
_SUM_MATH = {"reassoc"}


@loop_body()
def kick_drift_row(iy, u, v, f, body, free, has_body, inv_rho, hdt, dt, kicks, drift, u_single, single):
    """Row ``iy`` of :func:`kick_drift`: the kicks, then the drift, as two loops over the row.

    The kick count is a select, not a branch, so LLVM keeps one loop per
    ``has_body`` instead of a copy per combination of the run-time flags
    (which cost compile time, not run time: the row is in L1 for the drift).
    """
    nx = u.shape[2]
    for c in range(u.shape[0]):
        for ix in range(nx):
            # the body force is read only when there is one (loop-invariant branch)
            load = f[c, iy, ix] + body[c, iy, ix] if has_body else f[c, iy, ix]
            a = load * inv_rho
            a = a if free[c, iy, ix] != 0 else 0.0
            v0 = v[c, iy, ix]
            v1 = v0 + hdt * a
            v2 = v1 + hdt * a
            v[c, iy, ix] = v2 if kicks >= 2 else (v1 if kicks == 1 else v0)
    if drift:
        for c in range(u.shape[0]):
            for ix in range(nx):
                uu = u[c, iy, ix] + dt * v[c, iy, ix]
                u[c, iy, ix] = uu
                if single:
                    u_single[c, iy, ix] = uu


@kernel(parallel=True, boundscheck=False)
def kick_drift(u, v, f, body, free, has_body, inv_rho, hdt, dt, kicks, drift, u_single, single):
    """Velocity Verlet node update with acceleration ``a = free (f + body) / rho``.

    ``kicks`` half kicks ``v += hdt a`` (0, 1 or 2), then, with ``drift``,
    ``u += dt v``.  Two kicks and a drift are the end of one step and the
    start of the next (same force); ``body`` is read only with ``has_body``.
    With ``single`` the drift also writes ``u`` into the float32 copy
    ``u_single`` (the float32 force kernel's input); ``f`` may be float32.
    """
    for iy in prange(u.shape[1]):
        kick_drift_row(np.int64(iy), u, v, f, body, free, has_body, inv_rho, hdt, dt, kicks, drift, u_single, single)



@loop_body(fastmath=_SUM_MATH)
def square_row(iy, v, free, row_sum):
    s = 0.0
    for c in range(v.shape[0]):
        for ix in range(v.shape[2]):
            x = v[c, iy, ix]
            s += x * x if free[c, iy, ix] != 0 else 0.0
    row_sum[iy] = s


@kernel(boundscheck=False, fastmath=_SUM_MATH)
def masked_square_sum(v, free, row_sum):
    """``sum free v^2`` over all components, per row into ``row_sum`` (NY,), then in row order.

    Serial: it runs at history steps only (0.3 ms at N = 400), and a parallel
    loop would cost half a second more to compile; the row sums and their
    order are those of a parallel loop, and the total over rows is reassociated as
    before, so the result is the same bit for bit.
    """
    ny = v.shape[1]
    for iy in range(ny):
        square_row(iy, v, free, row_sum)
    total = 0.0
    for iy in range(ny):
        total += row_sum[iy]
    return total



@kernel(boundscheck=False)
def sparse_dot(flat, index, values):
    """``sum flat[index] * values`` in index order (serial, reproducible)."""
    s = 0.0
    for i in range(index.shape[0]):
        s += flat[index[i]] * values[i]
    return s


@loop_body(fastmath=_SUM_MATH)
def adr_measure_row(iy, u, v, f, body, row_has_body, inv_lam, f_old, row_num, row_den, row_res):
    num = 0.0
    den = 0.0
    res = 0.0
    with_body = row_has_body[iy] != 0  # the body force is read only on its few rows
    for c in range(u.shape[0]):
        for ix in range(u.shape[2]):
            il = inv_lam[c, iy, ix]
            load = f[c, iy, ix] + body[c, iy, ix] if with_body else f[c, iy, ix]
            fn = load if il != 0.0 else 0.0
            vv = v[c, iy, ix]
            k = -(fn - f_old[c, iy, ix]) * il / vv if vv != 0.0 else 0.0
            uu = u[c, iy, ix] * u[c, iy, ix]
            num += uu * k
            den += uu
            res += fn * fn
            f_old[c, iy, ix] = fn
    row_num[iy] = num
    row_den[iy] = den
    row_res[iy] = res


@kernel(boundscheck=False)
def _row_totals(row_num, row_den, row_res):
    tn = 0.0
    td = 0.0
    tr = 0.0
    for iy in range(row_num.shape[0]):
        tn += row_num[iy]
        td += row_den[iy]
        tr += row_res[iy]
    return tn, td, tr


@kernel(parallel=True, boundscheck=False, fastmath=_SUM_MATH)
def adr_measure(u, v, f, body, row_has_body, inv_lam, f_old, row_num, row_den, row_res):
    """First ADR pass over the nodes, after a force evaluation ``f``.

    ``inv_lam`` is ``1 / lambda`` on the free components and 0 on the others;
    ``body`` is read only on the rows with ``row_has_body[iy]`` (NY,) uint8.
    ``f_new = (f + body)`` where ``inv_lam != 0``, else 0; the local stiffness
    ``k = -(f_new - f_old) / (lam v)`` (0 where v = 0); per row
    ``sum u^2 k``, ``sum u^2`` and ``sum f_new^2``; then ``f_old = f_new``.
    Returns the three totals.  (Five full arrays per pass: the free mask and
    the body force ride on ``inv_lam`` and the row flags, not arrays of their own.)
    """
    for iy in prange(u.shape[1]):
        adr_measure_row(np.int64(iy), u, v, f, body, row_has_body, inv_lam, f_old, row_num, row_den, row_res)
    return _row_totals(row_num, row_den, row_res)


@loop_body()
def adr_update_row(iy, u, v, f_new, inv_lam, a, b, u_single, single):
    for c in range(u.shape[0]):
        for ix in range(u.shape[2]):
            vv = v[c, iy, ix] * a + f_new[c, iy, ix] * inv_lam[c, iy, ix] * b
            v[c, iy, ix] = vv
            uu = u[c, iy, ix] + vv
            u[c, iy, ix] = uu
            if single:
                u_single[c, iy, ix] = uu


@njit(inline="always")
def adr_update_coefficients(damping):
    """``(a, b) = ((2 - c) / (2 + c), 2 / (2 + c))`` of the ADR velocity update for damping c."""
    return (2.0 - damping) / (2.0 + damping), 2.0 / (2.0 + damping)


@kernel(parallel=True, boundscheck=False)
def adr_update(u, v, f_new, inv_lam, damping, u_single, single):
    """Second ADR pass: ``v = ((2 - c) v + 2 f_new / lam) / (2 + c)``, ``u += v``.

    As ``v = a v + b f_new inv_lam`` with ``a = (2 - c) / (2 + c)``,
    ``b = 2 / (2 + c)``: no division in the loop.
    With ``single`` also writes ``u`` into its float32 copy ``u_single``.
    """
    a, b = adr_update_coefficients(damping)
    for iy in prange(u.shape[1]):
        adr_update_row(np.int64(iy), u, v, f_new, inv_lam, a, b, u_single, single)
