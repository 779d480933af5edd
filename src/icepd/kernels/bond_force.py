"""The force kernels: bond forces, bond breaking and bond energies on plain arrays.

No boundary conditions, no I/O, no dataclasses: arrays in, arrays out.

For node ``i = (iy, ix)`` and stencil offset ``k`` the neighbour is
``j = (iy + dj[k], ix + di[k])``, the reference bond ``xi = (di, dj) dx``
and the relative displacement ``eta = u_j - u_i``.  With ``c = c_table[code]``
and ``w = weight_volume[k]`` (neighbour volume times its partial-volume
factor, m^3) the kernels compute

- nonlinear (Eq 5):  ``s = (|xi + eta| - |xi|) / |xi|``,
  ``f_i += c s w (xi + eta) / |xi + eta|`` (Eq 4);
- linear:            ``s = xi . eta / |xi|^2``, ``f_i += c s w xi / |xi|``.

``f`` is a force density (N/m^3).  A bond with ``s > s0_table[code]`` breaks
in this call: its code becomes 0 (``c_table[0] = 0``, ``s0_table[0] = inf``)
and it carries no force.  Both kernels also sum, per row, the elastic energy
of the intact bonds, the energy of the bonds broken in this call and the
number of directed bonds broken (each bond is stored and counted twice, once
from each end).  Summing a row output over all rows and multiplying the
energies by the node volume gives the totals (J).

Two kernels with the same physics:

:func:`pair_forces` (the fast one, used by the solvers)
    Newton's third law: each bond pair is computed once, from the end with
    the lower row (or, in the same row, the lower column), over the "half
    stencil" of offsets with ``dj > 0 or (dj == 0 and di > 0)``, and its force
    is added to node i and subtracted from node j.  Rows are processed in
    blocks of :data:`BLOCK` rows; a block writes to its own rows and the
    first ``max dj`` rows of the next block, so even blocks run in parallel
    first, then odd blocks.  The block layout does not depend on the number
    of threads, so the result is bit-for-bit the same for any thread count.
    Requires the two stored copies of every bond to have the same code (what
    :mod:`icepd.bonds` builds); it reads only the half-stencil copies and,
    when a bond breaks, zeroes both.

:func:`gather_forces` (and its wrapper :func:`bond_forces`)
    Every node gathers all its bonds (each pair is computed twice, from both
    ends, with negated inputs, so both copies see the bitwise same stretch and
    break together).  No write conflicts, parallel over rows.  Its per-row
    outputs follow the original definition (energy ``1/4 c s^2 |xi| w`` for
    each directed bond of the row's nodes).

Both inner loops are written for the LLVM loop vectoriser: contiguous
``ix`` loops starting at index 0 (so no negative-index wraparound), no views
of arguments inside the parallel loop (so numba can mark arguments
``noalias``), branch-free selects for breaking, and the rare code update in a
separate scalar pass run only for (row, offset) segments where a bond broke
(recomputing the bitwise same stretch).  No ``fastmath``: results agree with
:mod:`icepd.kernels.reference` to round-off.
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

#: rows per block of :func:`pair_forces`; must be >= the largest |dj| of the
#: stencil (3 for delta = 3.015 dx).  Fixed, so results do not depend on the
#: number of threads.
BLOCK = 4


def half_stencil(di: np.ndarray, dj: np.ndarray) -> np.ndarray:
    """Indices of the offsets with ``dj > 0 or (dj == 0 and di > 0)`` (int64)."""
    di, dj = np.asarray(di), np.asarray(dj)
    return np.flatnonzero((dj > 0) | ((dj == 0) & (di > 0))).astype(np.int64)


# ---------------------------------------------------------------------------
# pair kernel (Newton's third law)


@njit(inline="always", boundscheck=False)
def _pair_row(iy, k, ux, uy, code, c_table, s0_table, off_di, off_dj, xi_x, xi_y, xi_len, weight_volume,
              linear, want_energy, fx, fy, escr, tx, ty):
    """Bond pairs (iy, ix) -> (iy + dj, ix + di) of one half-stencil offset.

    Adds the pair force to both ends, the pair energy to ``escr[iy]``;
    returns the number of pairs stretched past s0 (their force is left out).
    """
    ny = ux.shape[0]
    nx = ux.shape[1]
    di = off_di[k]
    dj = off_dj[k]
    jy = iy + dj
    if jy >= ny:
        return 0
    ix0 = max(0, -di)
    jx0 = max(0, di)
    n = min(nx, nx - di) - ix0
    ex = xi_x[k]
    ey = xi_y[k]
    length = xi_len[k]
    inv_len = 1.0 / length
    wv = weight_volume[k]
    qe = 0.5 * length * wv  # both ends: 2 x 1/4 c s^2 |xi| w
    cnt = 0
    if dj > 0:  # other end in a later row: add to both rows in one pass
        if linear:
            dirx = ex * inv_len
            diry = ey * inv_len
            for t in range(n):
                cd = code[k, iy, ix0 + t]
                c = c_table[cd]
                etax = ux[jy, jx0 + t] - ux[iy, ix0 + t]
                etay = uy[jy, jx0 + t] - uy[iy, ix0 + t]
                s = (ex * etax + ey * etay) * inv_len * inv_len
                brk = s > s0_table[cd]
                cnt += brk
                f = 0.0 if brk else c * s * wv
                gx = f * dirx
                gy = f * diry
                fx[iy, ix0 + t] += gx
                fy[iy, ix0 + t] += gy
                fx[jy, jx0 + t] -= gx
                fy[jy, jx0 + t] -= gy
                if want_energy:
                    escr[iy, ix0 + t] += 0.0 if brk else qe * c * s * s
        else:
            for t in range(n):
                cd = code[k, iy, ix0 + t]
                c = c_table[cd]
                yx = ex + (ux[jy, jx0 + t] - ux[iy, ix0 + t])
                yy = ey + (uy[jy, jx0 + t] - uy[iy, ix0 + t])
                cur = np.sqrt(yx * yx + yy * yy)
                s = (cur - length) * inv_len
                brk = s > s0_table[cd]
                cnt += brk
                g = 0.0 if brk else c * s * wv / cur
                gx = g * yx
                gy = g * yy
                fx[iy, ix0 + t] += gx
                fy[iy, ix0 + t] += gy
                fx[jy, jx0 + t] -= gx
                fy[jy, jx0 + t] -= gy
                if want_energy:
                    escr[iy, ix0 + t] += 0.0 if brk else qe * c * s * s
    else:  # same row, other end di = 1..3 columns on: via a scratch row (no loop-carried dependence)
        if linear:
            dirx = ex * inv_len
            diry = ey * inv_len
            for t in range(n):
                cd = code[k, iy, ix0 + t]
                c = c_table[cd]
                etax = ux[jy, jx0 + t] - ux[iy, ix0 + t]
                etay = uy[jy, jx0 + t] - uy[iy, ix0 + t]
                s = (ex * etax + ey * etay) * inv_len * inv_len
                brk = s > s0_table[cd]
                cnt += brk
                f = 0.0 if brk else c * s * wv
                tx[iy, t] = f * dirx
                ty[iy, t] = f * diry
                if want_energy:
                    escr[iy, ix0 + t] += 0.0 if brk else qe * c * s * s
        else:
            for t in range(n):
                cd = code[k, iy, ix0 + t]
                c = c_table[cd]
                yx = ex + (ux[jy, jx0 + t] - ux[iy, ix0 + t])
                yy = ey + (uy[jy, jx0 + t] - uy[iy, ix0 + t])
                cur = np.sqrt(yx * yx + yy * yy)
                s = (cur - length) * inv_len
                brk = s > s0_table[cd]
                cnt += brk
                g = 0.0 if brk else c * s * wv / cur
                tx[iy, t] = g * yx
                ty[iy, t] = g * yy
                if want_energy:
                    escr[iy, ix0 + t] += 0.0 if brk else qe * c * s * s
        for t in range(n):
            fx[iy, ix0 + t] += tx[iy, t]
            fy[iy, ix0 + t] += ty[iy, t]
        for t in range(n):
            fx[iy, jx0 + t] -= tx[iy, t]
            fy[iy, jx0 + t] -= ty[iy, t]
    return cnt


@njit(inline="always", boundscheck=False)
def _pair_break(iy, k, kk, ux, uy, code, c_table, s0_table, off_di, off_dj, xi_x, xi_y, xi_len, weight_volume, linear):
    """Zero both copies of the bonds of (row iy, offset k) stretched past s0
    (the same stretch, bit for bit, as :func:`_pair_row`); return their energy."""
    nx = ux.shape[1]
    di = off_di[k]
    jy = iy + off_dj[k]
    ix0 = max(0, -di)
    jx0 = max(0, di)
    n = min(nx, nx - di) - ix0
    ex = xi_x[k]
    ey = xi_y[k]
    length = xi_len[k]
    inv_len = 1.0 / length
    qe = 0.5 * length * weight_volume[k]
    energy = 0.0
    for t in range(n):
        cd = code[k, iy, ix0 + t]
        if linear:
            etax = ux[jy, jx0 + t] - ux[iy, ix0 + t]
            etay = uy[jy, jx0 + t] - uy[iy, ix0 + t]
            s = (ex * etax + ey * etay) * inv_len * inv_len
        else:
            yx = ex + (ux[jy, jx0 + t] - ux[iy, ix0 + t])
            yy = ey + (uy[jy, jx0 + t] - uy[iy, ix0 + t])
            s = (np.sqrt(yx * yx + yy * yy) - length) * inv_len
        if s > s0_table[cd]:
            code[k, iy, ix0 + t] = 0
            code[kk, jy, jx0 + t] = 0
            energy += qe * c_table[cd] * s * s
    return energy


@njit(inline="always", boundscheck=False)
def _pair_block(b, first_phase, ux, uy, code, c_table, s0_table, off_di, off_dj, xi_x, xi_y, xi_len, weight_volume,
                half, opposite, linear, want_energy, fx, fy, escr, tx, ty, row_energy, row_broken_energy,
                row_broken_count):
    ny = ux.shape[0]
    nx = ux.shape[1]
    r0 = b * BLOCK
    r1 = min(ny, r0 + BLOCK)
    if first_phase:  # even block: zero its rows and the next (odd) block's, which nobody else touches yet
        for iy in range(r0, min(ny, r0 + 2 * BLOCK)):
            for ix in range(nx):
                fx[iy, ix] = 0.0
                fy[iy, ix] = 0.0
    for iy in range(r0, r1):
        if want_energy:
            for ix in range(nx):
                escr[iy, ix] = 0.0
        broken = 0
        broken_energy = 0.0
        for h in range(half.shape[0]):
            k = half[h]
            cnt = _pair_row(iy, k, ux, uy, code, c_table, s0_table, off_di, off_dj, xi_x, xi_y, xi_len, weight_volume,
                            linear, want_energy, fx, fy, escr, tx, ty)
            if cnt > 0:
                broken += 2 * cnt
                broken_energy += _pair_break(iy, k, opposite[k], ux, uy, code, c_table, s0_table, off_di, off_dj,
                                             xi_x, xi_y, xi_len, weight_volume, linear)
        energy = 0.0
        if want_energy:
            for ix in range(nx):
                energy += escr[iy, ix]
        row_energy[iy] = energy
        row_broken_energy[iy] = broken_energy
        row_broken_count[iy] = broken


@njit(parallel=True, cache=True, boundscheck=False)
def pair_forces(ux, uy, code, c_table, s0_table, off_di, off_dj, xi_x, xi_y, xi_len, weight_volume, half, opposite,
                linear, want_energy, fx, fy, escr, tx, ty, row_energy, row_broken_energy, row_broken_count):
    """Internal force density of every node, each bond pair computed once; break overstretched bonds.

    Arguments as :func:`gather_forces`, plus
        half: (H,) int64 offsets of the half stencil (:func:`half_stencil`)
        opposite: (K,) int64 index of the offset (-di, -dj)
        tx, ty: (NY, NX) scratch
    ``row_energy[iy]`` holds the energy of the pairs owned by row ``iy`` (both
    ends), ``row_broken_count[iy]`` twice the pairs it broke; the totals equal
    those of :func:`gather_forces`.  The largest |dj| must be <= :data:`BLOCK`.
    """
    nblocks = (ux.shape[0] + BLOCK - 1) // BLOCK
    for phase in range(2):  # even blocks, then odd blocks (one inlined copy of the block code)
        for p in prange((nblocks + 1 - phase) // 2):
            _pair_block(2 * p + phase, phase == 0, ux, uy, code, c_table, s0_table, off_di, off_dj, xi_x, xi_y, xi_len,
                        weight_volume, half, opposite, linear, want_energy, fx, fy, escr, tx, ty, row_energy,
                        row_broken_energy, row_broken_count)


# ---------------------------------------------------------------------------
# pair kernel in single precision (``precision = "float32"``)

_F0 = np.float32(0.0)
_F2 = np.float32(2.0)
_FHALF = np.float32(0.5)
#: |eta| (m) below which a float32 relative displacement is taken as 0.  The
#: wave front's exponentially small tail would otherwise give denormal
#: float32 products (eta^2 < 1.2e-38), which run ~100x slower on x86; 1e-18 m
#: is 1e-5 of float32 resolution of a micrometre displacement.
_ETA_MIN = np.float32(1e-18)


@njit(inline="always", boundscheck=False)
def _flush32(d):
    return d if abs(d) > _ETA_MIN else _F0


@njit(inline="always", boundscheck=False)
def _stretch32(ex, ey, l2, length, etax, etay):
    """Nonlinear stretch without cancellation: ``s = (2 xi.eta + eta.eta) / (|xi| (|xi + eta| + |xi|))``."""
    num = _F2 * (ex * etax + ey * etay) + (etax * etax + etay * etay)
    cur = np.sqrt(l2 + num)
    return num / (length * (cur + length)), cur


@njit(inline="always", boundscheck=False)
def _pair_row32(iy, k, ux, uy, code, c_table, s0_table, off_di, off_dj, xi_x, xi_y, xi_len, weight_volume,
                linear, want_energy, fx, fy, escr, tx, ty, flag):
    """:func:`_pair_row` in float32: all arrays but ``code`` and the offsets are float32.

    In float32 ``|xi + eta| - |xi|`` would lose about 3 of 7 digits (s ~ 1e-3),
    so the nonlinear stretch uses the cancellation-free :func:`_stretch32`.
    """
    ny = ux.shape[0]
    nx = ux.shape[1]
    di = off_di[k]
    dj = off_dj[k]
    jy = iy + dj
    if jy >= ny:
        return 0
    ix0 = max(0, -di)
    jx0 = max(0, di)
    n = min(nx, nx - di) - ix0
    ex = xi_x[k]
    ey = xi_y[k]
    length = xi_len[k]
    l2 = length * length
    inv_l2 = np.float32(1.0) / l2
    wv = weight_volume[k]
    wv_len = wv / length
    qe = _FHALF * length * wv
    if dj > 0:
        if linear:
            for t in range(n):
                cd = code[k, iy, ix0 + t]
                c = c_table[cd]
                etax = _flush32(ux[jy, jx0 + t] - ux[iy, ix0 + t])
                etay = _flush32(uy[jy, jx0 + t] - uy[iy, ix0 + t])
                s = (ex * etax + ey * etay) * inv_l2
                brk = s > s0_table[cd]
                flag[iy, t] = brk
                g = _F0 if brk else c * s * wv_len
                gx = g * ex
                gy = g * ey
                fx[iy, ix0 + t] += gx
                fy[iy, ix0 + t] += gy
                fx[jy, jx0 + t] -= gx
                fy[jy, jx0 + t] -= gy
                if want_energy:
                    escr[iy, ix0 + t] += _F0 if brk else qe * c * s * s
        else:
            for t in range(n):
                cd = code[k, iy, ix0 + t]
                c = c_table[cd]
                etax = _flush32(ux[jy, jx0 + t] - ux[iy, ix0 + t])
                etay = _flush32(uy[jy, jx0 + t] - uy[iy, ix0 + t])
                s, cur = _stretch32(ex, ey, l2, length, etax, etay)
                brk = s > s0_table[cd]
                flag[iy, t] = brk
                g = _F0 if brk else c * s * wv / cur
                gx = g * (ex + etax)
                gy = g * (ey + etay)
                fx[iy, ix0 + t] += gx
                fy[iy, ix0 + t] += gy
                fx[jy, jx0 + t] -= gx
                fy[jy, jx0 + t] -= gy
                if want_energy:
                    escr[iy, ix0 + t] += _F0 if brk else qe * c * s * s
    else:
        if linear:
            for t in range(n):
                cd = code[k, iy, ix0 + t]
                c = c_table[cd]
                etax = _flush32(ux[jy, jx0 + t] - ux[iy, ix0 + t])
                etay = _flush32(uy[jy, jx0 + t] - uy[iy, ix0 + t])
                s = (ex * etax + ey * etay) * inv_l2
                brk = s > s0_table[cd]
                flag[iy, t] = brk
                g = _F0 if brk else c * s * wv_len
                tx[iy, t] = g * ex
                ty[iy, t] = g * ey
                if want_energy:
                    escr[iy, ix0 + t] += _F0 if brk else qe * c * s * s
        else:
            for t in range(n):
                cd = code[k, iy, ix0 + t]
                c = c_table[cd]
                etax = _flush32(ux[jy, jx0 + t] - ux[iy, ix0 + t])
                etay = _flush32(uy[jy, jx0 + t] - uy[iy, ix0 + t])
                s, cur = _stretch32(ex, ey, l2, length, etax, etay)
                brk = s > s0_table[cd]
                flag[iy, t] = brk
                g = _F0 if brk else c * s * wv / cur
                tx[iy, t] = g * (ex + etax)
                ty[iy, t] = g * (ey + etay)
                if want_energy:
                    escr[iy, ix0 + t] += _F0 if brk else qe * c * s * s
        for t in range(n):
            fx[iy, ix0 + t] += tx[iy, t]
            fy[iy, ix0 + t] += ty[iy, t]
        for t in range(n):
            fx[iy, jx0 + t] -= tx[iy, t]
            fy[iy, jx0 + t] -= ty[iy, t]
    cnt = 0  # counted from flags, not in the loops: an integer sum there would halve the SIMD width
    for t in range(n):
        cnt += flag[iy, t]
    return cnt


@njit(inline="always", boundscheck=False)
def _pair_break32(iy, k, kk, ux, uy, code, c_table, s0_table, off_di, off_dj, xi_x, xi_y, xi_len, weight_volume,
                  linear):
    nx = ux.shape[1]
    di = off_di[k]
    jy = iy + off_dj[k]
    ix0 = max(0, -di)
    jx0 = max(0, di)
    n = min(nx, nx - di) - ix0
    ex = xi_x[k]
    ey = xi_y[k]
    length = xi_len[k]
    l2 = length * length
    inv_l2 = np.float32(1.0) / l2
    qe = _FHALF * length * weight_volume[k]
    energy = 0.0
    for t in range(n):
        cd = code[k, iy, ix0 + t]
        etax = _flush32(ux[jy, jx0 + t] - ux[iy, ix0 + t])
        etay = _flush32(uy[jy, jx0 + t] - uy[iy, ix0 + t])
        if linear:
            s = (ex * etax + ey * etay) * inv_l2
        else:
            s, cur = _stretch32(ex, ey, l2, length, etax, etay)
        if s > s0_table[cd]:
            code[k, iy, ix0 + t] = 0
            code[kk, jy, jx0 + t] = 0
            energy += float(qe * c_table[cd] * s * s)
    return energy


@njit(inline="always", boundscheck=False)
def _pair_block32(b, first_phase, ux, uy, code, c_table, s0_table, off_di, off_dj, xi_x, xi_y, xi_len, weight_volume,
                  half, opposite, linear, want_energy, fx, fy, escr, tx, ty, flag, row_energy, row_broken_energy,
                  row_broken_count):
    ny = ux.shape[0]
    nx = ux.shape[1]
    r0 = b * BLOCK
    r1 = min(ny, r0 + BLOCK)
    if first_phase:
        for iy in range(r0, min(ny, r0 + 2 * BLOCK)):
            for ix in range(nx):
                fx[iy, ix] = _F0
                fy[iy, ix] = _F0
    for iy in range(r0, r1):
        if want_energy:
            for ix in range(nx):
                escr[iy, ix] = _F0
        broken = 0
        broken_energy = 0.0
        for h in range(half.shape[0]):
            k = half[h]
            cnt = _pair_row32(iy, k, ux, uy, code, c_table, s0_table, off_di, off_dj, xi_x, xi_y, xi_len,
                              weight_volume, linear, want_energy, fx, fy, escr, tx, ty, flag)
            if cnt > 0:
                broken += 2 * cnt
                broken_energy += _pair_break32(iy, k, opposite[k], ux, uy, code, c_table, s0_table, off_di, off_dj,
                                               xi_x, xi_y, xi_len, weight_volume, linear)
        energy = 0.0
        if want_energy:
            for ix in range(nx):
                energy += escr[iy, ix]
        row_energy[iy] = energy
        row_broken_energy[iy] = broken_energy
        row_broken_count[iy] = broken


@njit(parallel=True, cache=True, boundscheck=False)
def pair_forces32(ux, uy, code, c_table, s0_table, off_di, off_dj, xi_x, xi_y, xi_len, weight_volume, half, opposite,
                  linear, want_energy, fx, fy, escr, tx, ty, flag, row_energy, row_broken_energy, row_broken_count):
    """:func:`pair_forces` in float32 (8 SIMD lanes instead of 4).

    ``ux, uy, c_table, s0_table, xi_x, xi_y, xi_len, weight_volume, fx, fy,
    escr, tx, ty`` are float32, ``flag`` (NY, NX) uint8 scratch; the row outputs
    stay float64.  The stretch is
    computed without cancellation (see :func:`_stretch32`), so its relative
    error is a few float32 ulps plus that of ``eta`` rounded to float32.
    """
    nblocks = (ux.shape[0] + BLOCK - 1) // BLOCK
    for phase in range(2):
        for p in prange((nblocks + 1 - phase) // 2):
            _pair_block32(2 * p + phase, phase == 0, ux, uy, code, c_table, s0_table, off_di, off_dj, xi_x, xi_y,
                          xi_len, weight_volume, half, opposite, linear, want_energy, fx, fy, escr, tx, ty, flag,
                          row_energy, row_broken_energy, row_broken_count)


# ---------------------------------------------------------------------------
# gather kernel (every directed bond)


@njit(inline="always", boundscheck=False)
def _gather_row(iy, ux, uy, code, c_table, s0_table, off_di, off_dj, xi_x, xi_y, xi_len, weight_volume, linear,
                want_energy, fx, fy, escr, row_energy, row_broken_energy, row_broken_count):
    n_off = code.shape[0]
    ny = ux.shape[0]
    nx = ux.shape[1]
    for ix in range(nx):
        fx[iy, ix] = 0.0
        fy[iy, ix] = 0.0
        escr[iy, ix] = 0.0
    broken = 0
    broken_energy = 0.0
    for k in range(n_off):
        di = off_di[k]
        jy = iy + off_dj[k]
        if jy < 0 or jy >= ny:
            continue
        ix0 = max(0, -di)
        jx0 = max(0, di)
        n = min(nx, nx - di) - ix0
        ex = xi_x[k]
        ey = xi_y[k]
        length = xi_len[k]
        inv_len = 1.0 / length
        wv = weight_volume[k]
        qe = 0.25 * length * wv
        cnt = 0
        if linear:
            dirx = ex * inv_len
            diry = ey * inv_len
            for t in range(n):
                cd = code[k, iy, ix0 + t]
                c = c_table[cd]
                etax = ux[jy, jx0 + t] - ux[iy, ix0 + t]
                etay = uy[jy, jx0 + t] - uy[iy, ix0 + t]
                s = (ex * etax + ey * etay) * inv_len * inv_len
                brk = s > s0_table[cd]
                cnt += brk
                f = 0.0 if brk else c * s * wv
                fx[iy, ix0 + t] += f * dirx
                fy[iy, ix0 + t] += f * diry
                if want_energy:
                    escr[iy, ix0 + t] += 0.0 if brk else qe * c * s * s
        else:
            for t in range(n):
                cd = code[k, iy, ix0 + t]
                c = c_table[cd]
                yx = ex + (ux[jy, jx0 + t] - ux[iy, ix0 + t])
                yy = ey + (uy[jy, jx0 + t] - uy[iy, ix0 + t])
                cur = np.sqrt(yx * yx + yy * yy)
                s = (cur - length) * inv_len
                brk = s > s0_table[cd]
                cnt += brk
                g = 0.0 if brk else c * s * wv / cur
                fx[iy, ix0 + t] += g * yx
                fy[iy, ix0 + t] += g * yy
                if want_energy:
                    escr[iy, ix0 + t] += 0.0 if brk else qe * c * s * s
        if cnt > 0:  # rare: zero the codes of this segment's broken bonds, same stretch bit for bit
            broken += cnt
            for t in range(n):
                cd = code[k, iy, ix0 + t]
                if linear:
                    etax = ux[jy, jx0 + t] - ux[iy, ix0 + t]
                    etay = uy[jy, jx0 + t] - uy[iy, ix0 + t]
                    s = (ex * etax + ey * etay) * inv_len * inv_len
                else:
                    yx = ex + (ux[jy, jx0 + t] - ux[iy, ix0 + t])
                    yy = ey + (uy[jy, jx0 + t] - uy[iy, ix0 + t])
                    s = (np.sqrt(yx * yx + yy * yy) - length) * inv_len
                if s > s0_table[cd]:
                    code[k, iy, ix0 + t] = 0
                    broken_energy += qe * c_table[cd] * s * s
    energy = 0.0
    if want_energy:
        for ix in range(nx):
            energy += escr[iy, ix]
    row_energy[iy] = energy
    row_broken_energy[iy] = broken_energy
    row_broken_count[iy] = broken


@njit(parallel=True, cache=True, boundscheck=False)
def gather_forces(ux, uy, code, c_table, s0_table, off_di, off_dj, xi_x, xi_y, xi_len, weight_volume, linear,
                  want_energy, fx, fy, escr, row_energy, row_broken_energy, row_broken_count):
    """Gather the internal force density of every node and break overstretched bonds.

    Arguments (shapes; K offsets, grid (NY, NX)):
        ux, uy: (NY, NX) displacements (m)
        code: (K, NY, NX) bond class codes, 0 = no bond; updated in place
        c_table, s0_table: (C,) bond constant (N/m^6) and critical stretch per class
        off_di, off_dj: (K,) int64 stencil offsets (grid units)
        xi_x, xi_y, xi_len: (K,) reference bond vector and length (m)
        weight_volume: (K,) neighbour volume times partial-volume factor (m^3)
        linear: bool, linearised kinematics
        want_energy: bool, compute ``row_energy`` (else it is set to 0)
        fx, fy: (NY, NX) output force density (N/m^3)
        escr: (NY, NX) scratch
        row_energy, row_broken_energy: (NY,) output, sum of 1/4 c s^2 |xi| w (J/m^3)
        row_broken_count: (NY,) output, directed bonds broken in this call
    """
    for iy in prange(ux.shape[0]):
        _gather_row(iy, ux, uy, code, c_table, s0_table, off_di, off_dj, xi_x, xi_y, xi_len, weight_volume, linear,
                    want_energy, fx, fy, escr, row_energy, row_broken_energy, row_broken_count)



def bond_forces(ux, uy, code, c_table, s0_table, off_di, off_dj, xi_x, xi_y, xi_len, weight_volume, linear,
                fx, fy, row_energy, row_broken_energy, row_broken_count):
    """The original kernel interface: :func:`gather_forces` with energies (allocates its scratch).

    Same arguments as :func:`gather_forces` without ``want_energy`` and ``escr``.
    """
    escr = np.empty(fx.shape)
    gather_forces(ux, uy, code, c_table, s0_table, off_di, off_dj, xi_x, xi_y, xi_len, weight_volume, bool(linear),
                  True, fx, fy, escr, row_energy, row_broken_energy, row_broken_count)
