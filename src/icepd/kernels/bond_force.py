"""The force kernels: bond forces, bond breaking and bond energies on plain arrays.

No boundary conditions, no I/O, no dataclasses: arrays in, arrays out.

(One module of ~560 lines on purpose: the pair pass, the gather pass and the
inline helpers they share compile into one loop each, and its float32 /
float64 and linear / nonlinear variants are chosen here; read together they
show the whole hot path.  ``jit.KERNEL_SOURCES`` keys the cache by this file.)

For node ``i = (iy, ix)`` and stencil offset ``k`` the neighbour is
``j = (iy + dj[k], ix + di[k])``, the reference bond ``xi = (di, dj) dx``
and the relative displacement ``eta = u_j - u_i``.  With ``c = c_table[code]``
and ``w = weight_volume[k]`` (neighbour volume times its partial-volume
factor, m^3) the kernels compute

- nonlinear (Eq 5):  ``s = (|xi + eta| - |xi|) / |xi|``,
  ``f_i += c s w (xi + eta) / |xi + eta|`` (Eq 4);
- linear:            ``s = xi . eta / |xi|^2``, ``f_i += c s w xi / |xi|``.

Softening bonds (optional, pair kernel, float64) multiply ``c`` by a factor of
the bond's largest stretch so far (:func:`_softening`).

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
    :mod:`icepd.model.bonds` builds); it reads only the half-stencil copies and,
    when a bond breaks, zeroes both.  One source serves float64 and float32
    (numba compiles one specialisation per argument type; the few operations
    that differ are chosen by type, see "precision helpers" below), and the
    linear and nonlinear bond laws are passed into the loops as functions.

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
(recomputing the bitwise same stretch); likewise crushed bonds (twin codes,
:func:`_twins`), "broken" in the vectorised loop and done in a scalar pass
only for the segments that hold them: the crushed law's branches inside the
loop cost it its vectorisation (docs/crushing.md, "Cost").  No ``fastmath``: results agree with
:mod:`icepd.kernels.reference` to round-off.
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange, types
from numba.extending import overload

from icepd.kernels.jit import helper, kernel, loop_body

#: rows per block of :func:`pair_forces`; must be >= the largest |dj| of the
#: stencil (3 for delta = 3.015 dx).  Fixed, so results do not depend on the
#: number of threads.
BLOCK = 4


def half_stencil(di: np.ndarray, dj: np.ndarray) -> np.ndarray:
    """Indices of the offsets with ``dj > 0 or (dj == 0 and di > 0)`` (int64)."""
    di, dj = np.asarray(di), np.asarray(dj)
    return np.flatnonzero((dj > 0) | ((dj == 0) & (di > 0))).astype(np.int64)


# ---------------------------------------------------------------------------
# precision helpers: the pair kernel is one source for float64 and float32;
# these few operations differ and are chosen by the argument type at compile time

#: |eta| (m) below which a float32 relative displacement is taken as 0.  The
#: wave front's exponentially small tail would otherwise give denormal
#: float32 products (eta^2 < 1.2e-38), which run ~100x slower on x86; 1e-18 m
#: is 1e-5 of float32 resolution of a micrometre displacement.
ETA_MIN_FLOAT32 = 1e-18


def _typed(x, value):
    """``value`` in the precision of ``x`` (compiled only; see the overload)."""
    raise NotImplementedError("compiled-only helper")


def _flush(d):
    """A relative displacement, flushed to 0 below :data:`ETA_MIN_FLOAT32` in float32 (compiled only)."""
    raise NotImplementedError("compiled-only helper")


def _stretch(ex, ey, length, inv_len, etax, etay):
    """Nonlinear stretch and current length ``(s, |xi + eta|)`` (compiled only).

    float64: ``s = (|xi + eta| - |xi|) / |xi|`` (Eq 5, as the reference).
    float32: ``|xi + eta| - |xi|`` would lose about 3 of 7 digits (s ~ 1e-3),
    so ``s = (2 xi.eta + eta.eta) / (|xi| (|xi + eta| + |xi|))``, the same
    quantity without cancellation.
    """
    raise NotImplementedError("compiled-only helper")


def _tally(zero, brk, flag, iy, t):
    """Note whether bond t of row iy broke; returns what to add to the loop's count (compiled only).

    float64: ``brk`` (an int64 sum in the loop keeps its 4 SIMD lanes);
    float32: 0, and ``flag[iy, t] = brk`` (an int64 sum would halve its 8
    lanes), summed after the loop by :func:`_tally_total`.  ``zero`` is a 0
    in the kernel's precision and selects the variant.
    """
    raise NotImplementedError("compiled-only helper")


def _tally_total(zero, flag, iy, n):
    """What to add to the loop's count after it: the float32 flags of :func:`_tally` (compiled only)."""
    raise NotImplementedError("compiled-only helper")


def _breaks(s, s0_table, cd, k, iy, ix):
    """Breaking rule of bond (k, iy, ix) (compiled only): ``s > s0_table[cd]``; never when ``s0_table``
    is None (static solves), and the compiler then drops the test, the s0
    lookup and the break count from the loops.  ``s0_table`` may also be the
    pair ``(s0_table, sc_table)``: bonds then also break in compression, at
    ``s < sc_table[cd]`` (``sc`` < 0, -inf where a class never fails;
    ``material.compressive_strength``); or ``(s0_table, sc_table, sr_table,
    plastic)``: a bond that fails in compression is crushed, not broken
    (:func:`_fail`), and a crushed bond fails no more (its twin code, :func:`_twins`, has
    ``s0 = -inf``: the rule reads no plastic stretch; it is "broken" in the vectorised loop,
    which so leaves it to :func:`_crushed_row`, and the break pass skips it)."""
    raise NotImplementedError("compiled-only helper")


def _crushed(s, s0_table, cd, k, iy, ix):
    """(force factor, energy factor) of bond (k, iy, ix) for crushed ice (compiled only; only
    :func:`_crushed_row` calls it, for the bonds with a twin code).

    1, 1 unless ``s0_table`` is the 4-tuple of :func:`_breaks` and the bond is
    crushed (its plastic stretch ``p = plastic[k, iy, ix] < 0``): then it is
    elastic-perfectly plastic in compression with no tension,
    ``e = s - p`` its elastic stretch, the force that of ``min(e, 0)`` and
    never beyond ``-sr = -sr_table[cd]`` (the plastic stretch follows:
    ``p = s + sr``, stored back); factors ``e / s`` and ``(e / s)^2`` on the
    force and energy the bond law computed for ``s``."""
    raise NotImplementedError("compiled-only helper")


def _softening(s, soft, cd, k, iy, ix):
    """Factor on the force and energy of bond (k, iy, ix) for the softening law (compiled only).

    ``soft`` None (brittle bonds): the constant 1, which the compiler folds
    away.  ``soft = (a1, b1, a2, b2, work, stretch_max)``: the softening law
    of :mod:`icepd.core.softening` as a secant on the bond's largest stretch
    so far ``h = max(stretch_max, s)`` (stored back),
    ``min(1, max(a1 / h - b1, a2 / h - b2))`` in tension, clamped at 0, and 1 in
    compression (a softened bond still carries compression).
    """
    raise NotImplementedError("compiled-only helper")


def _break_energy(qe, c, s, soft, cd, k, iy, ix):
    """Energy of bond pair (k, iy, ix) broken at stretch ``s`` per node volume (compiled only):
    ``qe c s^2`` (brittle: the elastic energy it held), or, for softening bonds, ``qe c
    work_table[cd]`` when it broke in tension (the whole area under its force-stretch curve, all
    of it dissipated) and ``qe c (s^2 + 2 D(h))`` when it broke in compression (the elastic energy
    it held plus what it had dissipated in tension so far, :func:`partial_dissipation` of its
    largest stretch ``h``)."""
    raise NotImplementedError("compiled-only helper")


def _fail(code, s0_table, s, qc, cd, k, iy, ix, kk, jy, jx):
    """A bond pair (k, iy, ix) / (kk, jy, jx) that passed a limit at stretch ``s`` (compiled only):
    broken (both codes 0; returns 0), or, with the crushing 4-tuple of :func:`_breaks` and
    ``s < 0``, crushed: both copies get the twin code ``cd + n`` (:func:`_twins`), the plastic
    stretch ``s + sr`` goes to both copies (the half-stencil copy's evolves, the other keeps the
    value at crushing, for the plastic work), and it returns the energy ``qc sr^2`` (``qc = qe
    c``) the crushed bond still holds."""
    raise NotImplementedError("compiled-only helper")


def _twins(s0_table):
    """The first crushed twin code ``n`` (compiled only): half the length of the crushing 4-tuple's
    tables (:meth:`icepd.model.bonds.BondSet.crush_instead`: class ``cd``'s crushed bonds have
    code ``cd + n``); without crushing a code no bond has (the test folds away)."""
    raise NotImplementedError("compiled-only helper")


def _is_single(x):
    return isinstance(x, types.Float) and x.bitwidth == 32


@overload(_typed)
def _typed_impl(x, value):
    if _is_single(x):
        return lambda x, value: np.float32(value)
    return lambda x, value: np.float64(value)


@overload(_flush)
def _flush_impl(d):
    if _is_single(d):
        eta_min = np.float32(ETA_MIN_FLOAT32)
        zero = np.float32(0.0)
        return lambda d: d if abs(d) > eta_min else zero
    return lambda d: d


@overload(_tally)
def _tally_impl(zero, brk, flag, iy, t):
    if _is_single(zero):
        def tally32(zero, brk, flag, iy, t):
            flag[iy, t] = brk
            return 0

        return tally32
    return lambda zero, brk, flag, iy, t: 1 if brk else 0


@overload(_tally_total)
def _tally_total_impl(zero, flag, iy, n):
    if _is_single(zero):
        def total32(zero, flag, iy, n):
            cnt = 0
            for t in range(n):
                cnt += flag[iy, t]
            return cnt

        return total32
    return lambda zero, flag, iy, n: 0


@overload(_breaks)
def _breaks_impl(s, s0_table, cd, k, iy, ix):
    if isinstance(s0_table, types.NoneType):
        return lambda s, s0_table, cd, k, iy, ix: False
    if isinstance(s0_table, types.BaseTuple):  # (tension, compression) limits; crushed twins: -inf, "broken"
        return lambda s, s0_table, cd, k, iy, ix: (s > s0_table[0][cd]) | (s < s0_table[1][cd])
    return lambda s, s0_table, cd, k, iy, ix: s > s0_table[cd]


def _crushing(s0_table):
    return isinstance(s0_table, types.BaseTuple) and len(s0_table) == 4


#: :func:`_twins` without crushing: more codes than a uint16 holds, so no bond is a twin
NO_TWINS = 1 << 30


@overload(_twins)
def _twins_impl(s0_table):
    if _crushing(s0_table):
        return lambda s0_table: s0_table[0].shape[0] >> 1
    return lambda s0_table: NO_TWINS


@overload(_crushed)
def _crushed_impl(s, s0_table, cd, k, iy, ix):
    one = np.float32(1.0) if _is_single(s) else 1.0
    if not _crushing(s0_table):
        return lambda s, s0_table, cd, k, iy, ix: (one, one)

    def crushed(s, s0_table, cd, k, iy, ix):
        plastic = s0_table[3]
        p = plastic[k, iy, ix]
        if p >= 0.0:
            return 1.0, 1.0
        sr = s0_table[2][cd]
        e = s - p
        if e < -sr:  # plastic flow
            plastic[k, iy, ix] = s + sr
            e = -sr
        if e >= 0.0:  # open: no tension
            return 0.0, 0.0
        r = e / s  # s = e + p < 0
        return r, r * r

    return crushed


@overload(_softening)
def _softening_impl(s, soft, cd, k, iy, ix):
    if isinstance(soft, types.NoneType):
        one = np.float32(1.0) if _is_single(s) else 1.0
        return lambda s, soft, cd, k, iy, ix: one

    def soften(s, soft, cd, k, iy, ix):
        a1, b1, a2, b2, work, stretch_max = soft
        h = max(stretch_max[k, iy, ix], s)
        stretch_max[k, iy, ix] = h
        inv_h = 1.0 / max(h, 1e-30)
        fac = max(0.0, min(1.0, max(a1[cd] * inv_h - b1[cd], a2[cd] * inv_h - b2[cd])))
        return 1.0 if s <= 0.0 else fac

    return soften


@njit(inline="always")
def partial_dissipation(h, a1, b1, a2, b2):
    """Energy per unit c (the units of s^2) a softening bond of largest stretch ``h`` has dissipated.

    ``a1, b1, a2, b2`` the two lines ``a - b s`` of its envelope (:func:`_softening`): the
    envelope rises as ``s`` to ``s0 = a1 / (1 + b1)``, follows the first line to the kink where
    the lines cross and the second one after it.  It is piecewise linear, so the trapezoids over
    ``0, s0``, the kink and ``h`` give the work along it exactly, and ``D = work - h g(h) / 2``
    (what the secant would not give back; :func:`icepd.core.softening.dissipated_work` for
    ``h`` below the final stretch).  Callable from Python.
    """
    s0 = a1 / (1.0 + b1)
    if not h > s0:
        return 0.0
    kink = h
    if b1 != b2:
        kink = min(h, max(s0, (a1 - a2) / (b1 - b2)))
    g_kink = max(0.0, max(a1 - b1 * kink, a2 - b2 * kink))
    g_h = max(0.0, max(a1 - b1 * h, a2 - b2 * h))
    work = 0.5 * s0 * s0 + 0.5 * (s0 + g_kink) * (kink - s0) + 0.5 * (g_kink + g_h) * (h - kink)
    return work - 0.5 * h * g_h


@overload(_break_energy)
def _break_energy_impl(qe, c, s, soft, cd, k, iy, ix):
    if isinstance(soft, types.NoneType):
        return lambda qe, c, s, soft, cd, k, iy, ix: float(qe * c * s * s)

    def softened(qe, c, s, soft, cd, k, iy, ix):
        if s > 0.0:  # spent in tension: the whole envelope
            return float(qe * c * soft[4][cd])
        d = partial_dissipation(soft[5][k, iy, ix], soft[0][cd], soft[1][cd], soft[2][cd], soft[3][cd])
        return float(qe * c * (s * s + 2.0 * d))

    return softened


@overload(_fail)
def _fail_impl(code, s0_table, s, qc, cd, k, iy, ix, kk, jy, jx):
    if _crushing(s0_table):

        def fail_or_crush(code, s0_table, s, qc, cd, k, iy, ix, kk, jy, jx):
            if s < 0.0:
                sr = s0_table[2][cd]
                s0_table[3][k, iy, ix] = s + sr
                s0_table[3][kk, jy, jx] = s + sr
                twin = cd + _twins(s0_table)
                code[k, iy, ix] = twin
                code[kk, jy, jx] = twin
                return float(qc * sr * sr)
            code[k, iy, ix] = 0
            code[kk, jy, jx] = 0
            return 0.0

        return fail_or_crush

    def fail(code, s0_table, s, qc, cd, k, iy, ix, kk, jy, jx):
        code[k, iy, ix] = 0
        code[kk, jy, jx] = 0
        return 0.0

    return fail


@overload(_stretch)
def _stretch_impl(ex, ey, length, inv_len, etax, etay):
    if _is_single(length):
        two = np.float32(2.0)

        def stretch32(ex, ey, length, inv_len, etax, etay):
            num = two * (ex * etax + ey * etay) + (etax * etax + etay * etay)
            cur = np.sqrt(length * length + num)
            return num / (length * (cur + length)), cur

        return stretch32

    def stretch64(ex, ey, length, inv_len, etax, etay):
        yx = ex + etax
        yy = ey + etay
        cur = np.sqrt(yx * yx + yy * yy)
        return (cur - length) * inv_len, cur

    return stretch64


# ---------------------------------------------------------------------------
# pair kernel (Newton's third law)


@helper()
def _row_totals(iy, want_energy, escr, broken_energy, broken, row_energy, row_broken_energy, row_broken_count):
    """Store row iy's outputs: the energy summed from ``escr[iy]`` (0 without ``want_energy``) and the breaks."""
    energy = 0.0
    if want_energy:
        for ix in range(escr.shape[1]):
            energy += escr[iy, ix]
    row_energy[iy] = energy
    row_broken_energy[iy] = broken_energy
    row_broken_count[iy] = broken


@helper()
def _segment(k, off_di, nx):
    """Columns of the bonds of offset k within a row: ``(ix0, jx0, n)``, node i = ix0 + t, j = jx0 + t."""
    di = off_di[k]
    ix0 = max(0, -di)
    return ix0, max(0, di), min(nx, nx - di) - ix0


@helper()
def _offset_constants(k, xi_x, xi_y, xi_len, weight_volume):
    """Per-offset constants of the bond laws, hoisted out of the loops (no division
    there but the nonlinear one by the current length):
    ``(ex, ey, |xi|, 1/|xi|, 1/|xi|^2, w, w/|xi|)``."""
    length = xi_len[k]
    one = _typed(length, 1.0)
    wv = weight_volume[k]
    return xi_x[k], xi_y[k], length, one / length, one / (length * length), wv, wv / length


@helper()
def _bond_linear(c, oc, etax, etay):
    """Linearised bond: ``(s, g, dir_x, dir_y)``, stretch and force ``g (dir_x, dir_y)`` along xi.

    ``c`` the bond constant, ``oc`` the offset's :func:`_offset_constants`,
    (etax, etay) the relative displacement.
    """
    ex, ey, length, inv_len, inv_l2, wv, wv_len = oc
    s = (ex * etax + ey * etay) * inv_l2
    return s, c * s * wv_len, ex, ey


@helper()
def _bond_nonlinear(c, oc, etax, etay):
    """Nonlinear bond (Eqs 4-5): as :func:`_bond_linear`, force along xi + eta (``g`` includes 1/|xi + eta|)."""
    ex, ey, length, inv_len, inv_l2, wv, wv_len = oc
    s, cur = _stretch(ex, ey, length, inv_len, etax, etay)
    return s, c * s * wv / cur, ex + etax, ey + etay


@njit(inline="always", boundscheck=False)
def _eval_bond(bond, c, oc, ux, uy, iy, ix, jy, jx):
    """``bond(c, oc, eta)`` for the bond (iy, ix) -> (jy, jx)."""
    return bond(c, oc, _flush(ux[jy, jx] - ux[iy, ix]), _flush(uy[jy, jx] - uy[iy, ix]))


@njit(inline="always", boundscheck=False)
def _pair_row(iy, k, bond, ux, uy, code, c_table, s0_table, soft, off_di, off_dj, xi_x, xi_y, xi_len,
              weight_volume, want_energy, fx, fy, escr, tx, ty, flag):
    """Bond pairs (iy, ix) -> (iy + dj, ix + di) of one half-stencil offset, bond law ``bond``.

    Adds the pair force to both ends, the pair energy to ``escr[iy]``;
    returns the number of pairs stretched past s0 (their force is left out).
    Crushed bonds (twin codes, ``s0 = -inf``: "broken" in the vectorised loop, so it carries
    nothing for them) get their force from :func:`_crushed_row`, before the same-row scatter,
    so every force and energy sum sees its terms in the same order as without the split.
    """
    jy = iy + off_dj[k]
    if jy >= ux.shape[0]:
        return 0
    ix0, jx0, n = _segment(k, off_di, ux.shape[1])
    oc = _offset_constants(k, xi_x, xi_y, xi_len, weight_volume)
    qe = _typed(oc[5], 0.5) * oc[2] * oc[5]  # both ends: 2 x 1/4 c s^2 |xi| w
    zero = c_table[0]  # code 0 is "no bond": c = 0 in the kernel's precision
    twins = _twins(s0_table)
    cnt = 0
    if jy > iy:  # other end in a later row: add to both rows in one pass
        for t in range(n):
            cd = code[k, iy, ix0 + t]
            c = c_table[cd]
            s, g, dir_x, dir_y = _eval_bond(bond, c, oc, ux, uy, iy, ix0 + t, jy, jx0 + t)
            fac = _softening(s, soft, cd, k, iy, ix0 + t)
            brk = _breaks(s, s0_table, cd, k, iy, ix0 + t)
            cnt += _tally(zero, brk, flag, iy, t)
            g = zero if brk else g * fac
            fx[iy, ix0 + t] += g * dir_x
            fy[iy, ix0 + t] += g * dir_y
            fx[jy, jx0 + t] -= g * dir_x
            fy[jy, jx0 + t] -= g * dir_y
            if want_energy:
                escr[iy, ix0 + t] += zero if brk else qe * c * s * s * fac
        cnt += _tally_total(zero, flag, iy, n)
        if cnt > 0 and twins < NO_TWINS:
            cnt -= _crushed_row(iy, k, jy, ix0, jx0, n, bond, ux, uy, code, c_table, s0_table, soft, oc, qe,
                                want_energy, fx, fy, escr, tx, ty, False)
    else:  # same row, other end di = 1..3 columns on: via a scratch row (no loop-carried dependence)
        for t in range(n):
            cd = code[k, iy, ix0 + t]
            c = c_table[cd]
            s, g, dir_x, dir_y = _eval_bond(bond, c, oc, ux, uy, iy, ix0 + t, jy, jx0 + t)
            fac = _softening(s, soft, cd, k, iy, ix0 + t)
            brk = _breaks(s, s0_table, cd, k, iy, ix0 + t)
            cnt += _tally(zero, brk, flag, iy, t)
            g = zero if brk else g * fac
            tx[iy, t] = g * dir_x
            ty[iy, t] = g * dir_y
            if want_energy:
                escr[iy, ix0 + t] += zero if brk else qe * c * s * s * fac
        cnt += _tally_total(zero, flag, iy, n)
        if cnt > 0 and twins < NO_TWINS:
            cnt -= _crushed_row(iy, k, jy, ix0, jx0, n, bond, ux, uy, code, c_table, s0_table, soft, oc, qe,
                                want_energy, fx, fy, escr, tx, ty, True)
        for t in range(n):
            fx[iy, ix0 + t] += tx[iy, t]
            fy[iy, ix0 + t] += ty[iy, t]
        for t in range(n):
            fx[iy, jx0 + t] -= tx[iy, t]
            fy[iy, jx0 + t] -= ty[iy, t]
    return cnt


@njit(inline="always", boundscheck=False)
def _crushed_row(iy, k, jy, ix0, jx0, n, bond, ux, uy, code, c_table, s0_table, soft, oc, qe, want_energy, fx, fy,
                 escr, tx, ty, same_row):
    """The crushed bonds of (row iy, offset k) (twin codes, :func:`_twins`): the force of
    :func:`_crushed` on the stretch :func:`_pair_row` computed, bit for bit, added to both ends
    (``same_row``: into the scratch row ``tx, ty``), and their energy to ``escr``; returns their
    number.  A scalar pass, run only for the segments with crushed (or broken) bonds."""
    twins = _twins(s0_table)
    crushed = 0
    for t in range(n):
        cd = code[k, iy, ix0 + t]
        if cd < twins:
            continue
        crushed += 1
        c = c_table[cd]
        s, g, dir_x, dir_y = _eval_bond(bond, c, oc, ux, uy, iy, ix0 + t, jy, jx0 + t)
        fac = _softening(s, soft, cd, k, iy, ix0 + t)
        cf, ce = _crushed(s, s0_table, cd, k, iy, ix0 + t)
        g = g * fac * cf
        if same_row:
            tx[iy, t] = g * dir_x
            ty[iy, t] = g * dir_y
        else:
            fx[iy, ix0 + t] += g * dir_x
            fy[iy, ix0 + t] += g * dir_y
            fx[jy, jx0 + t] -= g * dir_x
            fy[jy, jx0 + t] -= g * dir_y
        if want_energy:
            escr[iy, ix0 + t] += qe * c * s * s * fac * ce
    return crushed


@njit(inline="always", boundscheck=False)
def _pair_break(iy, k, kk, bond, ux, uy, code, c_table, s0_table, soft, off_di, off_dj, xi_x, xi_y, xi_len, weight_volume):
    """Zero both copies of the bonds of (row iy, offset k) stretched past s0
    (the same stretch, bit for bit, as :func:`_pair_row`); return their energy (float64,
    :func:`_break_energy`)."""
    jy = iy + off_dj[k]
    ix0, jx0, n = _segment(k, off_di, ux.shape[1])
    oc = _offset_constants(k, xi_x, xi_y, xi_len, weight_volume)
    qe = _typed(oc[5], 0.5) * oc[2] * oc[5]
    twins = _twins(s0_table)
    energy = 0.0
    for t in range(n):
        cd = code[k, iy, ix0 + t]
        s = _eval_bond(bond, c_table[cd], oc, ux, uy, iy, ix0 + t, jy, jx0 + t)[0]
        if _breaks(s, s0_table, cd, k, iy, ix0 + t) and cd < twins:  # crushed twins: _crushed_row
            energy += _break_energy(qe, c_table[cd], s, soft, cd, k, iy, ix0 + t)
            energy -= _fail(code, s0_table, s, qe * c_table[cd], cd, k, iy, ix0 + t, kk, jy, jx0 + t)
    return energy


@njit(inline="always", boundscheck=False)
def _pair_block_law(b, first_phase, bond, ux, uy, code, c_table, s0_table, soft, off_di, off_dj, xi_x, xi_y, xi_len,
                    weight_volume, half, opposite, want_energy, fx, fy, escr, tx, ty, flag, row_energy,
                    row_broken_energy, row_broken_count):
    """Rows ``b * BLOCK ...`` of :func:`pair_forces`, bond law ``bond``."""
    ny = ux.shape[0]
    nx = ux.shape[1]
    r0 = b * BLOCK
    r1 = min(ny, r0 + BLOCK)
    zero = c_table[0]
    if first_phase:  # even block: zero its rows and the next (odd) block's, which nobody else touches yet
        for iy in range(r0, min(ny, r0 + 2 * BLOCK)):
            for ix in range(nx):
                fx[iy, ix] = zero
                fy[iy, ix] = zero
    for iy in range(r0, r1):
        if want_energy:
            for ix in range(nx):
                escr[iy, ix] = zero
        broken = 0
        broken_energy = 0.0
        for h in range(half.shape[0]):
            k = half[h]
            cnt = _pair_row(iy, k, bond, ux, uy, code, c_table, s0_table, soft, off_di, off_dj, xi_x, xi_y, xi_len,
                            weight_volume, want_energy, fx, fy, escr, tx, ty, flag)
            if cnt > 0:
                broken += 2 * cnt
                broken_energy += _pair_break(iy, k, opposite[k], bond, ux, uy, code, c_table, s0_table, soft, off_di,
                                             off_dj, xi_x, xi_y, xi_len, weight_volume)
        _row_totals(iy, want_energy, escr, broken_energy, broken, row_energy, row_broken_energy, row_broken_count)


def _block_for(bond):
    """:func:`_pair_block_law` for one bond law, as a :func:`~icepd.kernels.jit.loop_body` (compiled once)."""

    @loop_body()
    def pair_block(b, first_phase, ux, uy, code, c_table, s0_table, soft, off_di, off_dj, xi_x, xi_y, xi_len,
                   weight_volume, half, opposite, want_energy, fx, fy, escr, tx, ty, flag, row_energy,
                   row_broken_energy, row_broken_count):
        _pair_block_law(b, first_phase, bond, ux, uy, code, c_table, s0_table, soft, off_di, off_dj, xi_x, xi_y, xi_len,
                        weight_volume, half, opposite, want_energy, fx, fy, escr, tx, ty, flag, row_energy,
                        row_broken_energy, row_broken_count)

    return pair_block


#: row block ``b`` of the pair kernel (:func:`_pair_block_law`), nonlinear and linear
#: bonds; for parallel loops over blocks (here and in :mod:`icepd.kernels.adr_fused`)
pair_block_nonlinear = _block_for(_bond_nonlinear)
pair_block_linear = _block_for(_bond_linear)


def _pair_sweep(linear: bool):
    """The parallel pair kernel for one bond law.

    ``linear`` is a constant of the closure, so numba compiles only the branch
    it selects: a run compiles the bond law it uses, not both.  (Closing
    over a bool keeps the on-disk cache usable; a closure over a compiled
    function would get a new cache key in every process.)
    """

    @kernel(variant="linear" if linear else "nonlinear", parallel=True, boundscheck=False)
    def pair_sweep(ux, uy, code, c_table, s0_table, soft, off_di, off_dj, xi_x, xi_y, xi_len, weight_volume, half,
                   opposite, want_energy, fx, fy, escr, tx, ty, flag, row_energy, row_broken_energy,
                   row_broken_count):
        nblocks = (ux.shape[0] + BLOCK - 1) // BLOCK
        for phase in range(2):  # even blocks, then odd blocks
            for p in prange((nblocks + 1 - phase) // 2):
                if linear:
                    pair_block_linear(2 * p + phase, phase == 0, ux, uy, code, c_table, s0_table, soft, off_di, off_dj,
                                      xi_x, xi_y, xi_len, weight_volume, half, opposite, want_energy, fx, fy, escr,
                                      tx, ty, flag, row_energy, row_broken_energy, row_broken_count)
                else:
                    pair_block_nonlinear(2 * p + phase, phase == 0, ux, uy, code, c_table, s0_table, soft, off_di,
                                         off_dj, xi_x, xi_y, xi_len, weight_volume, half, opposite, want_energy, fx,
                                         fy, escr, tx, ty, flag, row_energy, row_broken_energy, row_broken_count)

    return pair_sweep


#: the compiled pair kernels, by ``linear``
PAIR_SWEEPS = {False: _pair_sweep(False), True: _pair_sweep(True)}


def pair_forces(ux, uy, code, c_table, s0_table, soft, off_di, off_dj, xi_x, xi_y, xi_len, weight_volume, half, opposite,
                linear, want_energy, fx, fy, escr, tx, ty, flag, row_energy, row_broken_energy, row_broken_count):
    """Internal force density of every node, each bond pair computed once; break overstretched bonds.

    Arguments as :func:`gather_forces`, plus
        half: (H,) int64 offsets of the half stencil (:func:`half_stencil`)
        opposite: (K,) int64 index of the offset (-di, -dj)
        s0_table: as for :func:`gather_forces`, or None: no bond breaks (a
            separate compiled loop without the test, for static solves); with
            softening bonds, the stretch at which a bond is spent and breaks;
            or the pair ``(s0_table, sc_table)``: bonds also break at ``s <
            sc_table[cd]`` (compressive failure, a compiled loop of its own);
            or ``(s0_table, sc_table, sr_table, plastic)`` (crushed bonds,
            :func:`_crushed`): every table then has ``2 n`` rows, the twin
            ``cd + n`` of class ``cd`` the code of its crushed bonds, its rows
            those of the class but ``s0 = sc = -inf`` (the vectorised loop
            leaves them out, :func:`_crushed_row` does them); ``plastic``
            (K, NY, NX) float64, updated in place
        soft: None (brittle bonds), or ``(a1, b1, a2, b2, work, stretch_max)``
            for softening bonds (:func:`_softening`; (C,) float64 tables and
            the (K, NY, NX) float64 largest stretch of each bond, updated in
            place on the half-stencil copies); float64 only
        tx, ty: (NY, NX) scratch, ``flag`` (NY, NX) uint8 scratch
    ``row_energy[iy]`` holds the energy of the pairs owned by row ``iy`` (both
    ends), ``row_broken_count[iy]`` twice the pairs it broke; the totals equal
    those of :func:`gather_forces`.  The largest |dj| must be <= :data:`BLOCK`.

    One source, two precisions: with ``ux, uy, c_table, s0_table, xi_x, xi_y,
    xi_len, weight_volume, fx, fy, escr, tx, ty`` all float32 it runs in
    single precision (8 SIMD lanes instead of 4), with the cancellation-free
    stretch of :func:`_stretch` and relative displacements below
    :data:`ETA_MIN_FLOAT32` flushed to 0; the row outputs stay float64.

    Each combination of precision, ``linear`` and breaking (``s0_table`` None
    or not) is compiled on its first use only (:data:`PAIR_SWEEPS`).
    """
    PAIR_SWEEPS[bool(linear)](ux, uy, code, c_table, s0_table, soft, off_di, off_dj, xi_x, xi_y, xi_len, weight_volume,
                              half, opposite, want_energy, fx, fy, escr, tx, ty, flag, row_energy, row_broken_energy,
                              row_broken_count)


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
    _row_totals(iy, want_energy, escr, broken_energy, broken, row_energy, row_broken_energy, row_broken_count)


@kernel(parallel=True, boundscheck=False)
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
