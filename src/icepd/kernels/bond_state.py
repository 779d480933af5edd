"""Fast damage field for observers and snapshots.

At N = 400 :func:`icepd.bonds.damage` builds (K, NY, NX) float64 temporaries
and takes ~40-80 ms, as long as 10-15 solver steps, at every history step of
the fracture observer.  :func:`damage` reads the uint8 codes once, in
parallel over rows, and gives the same result bit for bit (~4 ms).
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange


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


def damage(lattice, bonds, code: np.ndarray | None = None) -> np.ndarray:
    """Drop-in for :func:`icepd.bonds.damage` (same arguments, same result)."""
    code = bonds.code if code is None else code
    out = np.empty(lattice.shape)
    weight = np.ascontiguousarray(lattice.stencil.weight, dtype=np.float64)
    return damage_field(code, bonds.geometric, weight, out)
