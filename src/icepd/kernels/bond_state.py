"""Bond-state kernels: the class factorisation of model building, the damage field.

:func:`first_seen_classes` numbers the distinct ``(c, s0, kind)`` triples of
the bonds in one pass (a hash table; ``np.unique`` sorts 4.5 million bonds
four times and took 2 s at N = 400).

:func:`broken_census` counts broken bonds by class for the fracture observer
(NumPy masks over all bonds took ~3 ms at N = 400, every history step).

Fast damage field for observers and snapshots.

At N = 400 :func:`icepd.bonds.damage` builds (K, NY, NX) float64 temporaries
and takes ~40-80 ms, as long as 10-15 solver steps, at every history step of
the fracture observer.  :func:`damage` reads the uint8 codes once, in
parallel over rows, and gives the same result bit for bit (~4 ms).
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange, types
from numba.typed import Dict, List

_CLASS_KEY = types.Tuple((types.float64, types.float64, types.int64))


@njit(parallel=True, cache=True, boundscheck=False)
def damage_field(code, geometric, weight, out):
    """``out = 1 - sum_k w_k (code_k != 0) / sum_k w_k geometric_k`` per node (0 where no geometric bond).

    ``code`` (K, NY, NX) uint8/uint16, ``geometric`` (K, NY, NX) bool,
    ``weight`` (K,) float64, ``out`` (NY, NX) float64.  Sums run over k in
    order, as :func:`icepd.bonds.damage` does.
    """
    n_off, ny, nx = code.shape
    for iy in prange(ny):
        total = np.zeros(nx)
        intact = np.zeros(nx)
        for k in range(n_off):
            w = weight[k]
            for ix in range(nx):
                total[ix] += w if geometric[k, iy, ix] else 0.0
                intact[ix] += w if code[k, iy, ix] != 0 else 0.0
        for ix in range(nx):
            out[iy, ix] = 1.0 - intact[ix] / total[ix] if total[ix] > 0.0 else 0.0
    return out


@njit(parallel=True, cache=True, boundscheck=False)
def broken_census(code, initial_code, grain_boundary_class, row_broken, row_broken_gb):
    """Count the directed bonds intact at t = 0 and broken now, all and grain-boundary ones.

    ``code, initial_code`` (K, NY, NX) uint8/uint16; ``grain_boundary_class``
    (C,) int32, 1 for the classes of grain-boundary bonds; per row into
    ``row_broken, row_broken_gb`` (NY,) int64.  Returns the two totals
    (each bond pair counts twice, once from each end).
    """
    n_off, ny, nx = code.shape
    for iy in prange(ny):
        acc = np.zeros(nx, dtype=np.int32)  # per column, so the ix loop vectorises
        acc_gb = np.zeros(nx, dtype=np.int32)
        for k in range(n_off):
            for ix in range(nx):
                c0 = initial_code[k, iy, ix]
                lost = np.int32((c0 != 0) & (code[k, iy, ix] == 0))
                acc[ix] += lost
                acc_gb[ix] += lost & grain_boundary_class[c0]
        row_broken[iy] = acc.sum()
        row_broken_gb[iy] = acc_gb.sum()
    total = 0
    total_gb = 0
    for iy in range(ny):
        total += row_broken[iy]
        total_gb += row_broken_gb[iy]
    return total, total_gb


def damage(lattice, bonds, code: np.ndarray | None = None) -> np.ndarray:
    """Drop-in for :func:`icepd.bonds.damage` (same arguments, same result)."""
    code = bonds.code if code is None else code
    out = np.empty(lattice.shape)
    weight = np.ascontiguousarray(lattice.stencil.weight, dtype=np.float64)
    return damage_field(code, bonds.geometric, weight, out)


@njit(cache=True, boundscheck=False)
def first_seen_classes(c, s0, kind, alive, out):
    """Number the distinct ``(c, s0, kind)`` triples of the ``alive`` bonds in first-seen order.

    ``c, s0`` (M,) float64, ``kind`` (M,) int8, ``alive`` (M,) bool, all flat
    views of the (K, NY, NX) bond arrays; ``out`` (M,) int64 receives each
    alive bond's class number (0, 1, ...; -1 where not alive).  Returns the
    classes' ``c``, ``s0`` (float64) and ``kind`` (int64) arrays.
    Neighbouring bonds mostly share a class, so the last class is checked
    before the hash table.
    """
    table = Dict.empty(key_type=_CLASS_KEY, value_type=types.int64)
    cs = List.empty_list(types.float64)
    ss = List.empty_list(types.float64)
    ks = List.empty_list(types.int64)
    last = -1
    last_c, last_s, last_k = 0.0, 0.0, 0
    for m in range(c.shape[0]):
        if not alive[m]:
            out[m] = -1
            continue
        cm, sm, km = c[m], s0[m], np.int64(kind[m])
        if last < 0 or cm != last_c or sm != last_s or km != last_k:
            key = (cm, sm, km)
            last = table.get(key, -1)
            if last < 0:
                last = len(cs)
                table[key] = last
                cs.append(cm)
                ss.append(sm)
                ks.append(km)
            last_c, last_s, last_k = cm, sm, km
        out[m] = last
    n = len(cs)
    c_out, s_out, k_out = np.empty(n), np.empty(n), np.empty(n, dtype=np.int64)
    for i in range(n):
        c_out[i], s_out[i], k_out[i] = cs[i], ss[i], ks[i]
    return c_out, s_out, k_out
