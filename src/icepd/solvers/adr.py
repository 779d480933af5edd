"""Adaptive dynamic relaxation (Kilic & Madenci 2010) for static solutions.

Built on the same force field as the explicit solver, with a fictitious
diagonal density ``lambda_i`` and an adaptive damping coefficient:

    v^{1/2}   = dt F^0 / (2 lambda)
    K_ii      = -(F^n - F^{n-1}) / (lambda dt v^{n-1/2})      (local stiffness)
    c^n       = 2 sqrt(u^T K u / u^T u)
    v^{n+1/2} = ((2 - c^n dt) v^{n-1/2} + 2 dt F^n / lambda) / (2 + c^n dt)
    u^{n+1}   = u^n + dt v^{n+1/2}

with dt = 1 and F = F_int + b.  Departure from the book: lambda_i is the
Gershgorin bound of the node's stiffness row, ``1/4 sum_j |K_ij|``
(times a safety factor), computed from the actual bond constants, rather than
the book's uniform ``1/4 (pi delta^2 b) c / dx * 5``; it is stable for the
same reason and converges several times faster.  Convergence:
``||F_int + b|| / ||b|| < tolerance`` over the free components.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from icepd.kernels import numba_threads
from icepd.kernels.adr_fused import adr_iteration
from icepd.kernels.dispatch import ThreadTuner
from icepd.kernels.integrate import adr_measure, adr_update
from icepd.model import Model
from icepd.solvers.forces import ForceField
from icepd.solvers.progress import progress_bar

SAFETY = 1.2
#: run each iteration as one sweep (:func:`adr_iteration`); False: the separate passes
#: (the tests check that both give the same result bit for bit)
FUSED = True


@dataclass
class StaticResult:
    u: np.ndarray
    converged: bool
    iterations: int
    residual: float
    history: dict
    wall_seconds: float
    bond_updates_per_second: float
    thread_steps: dict = field(default_factory=dict)  # iterations run on each thread count (ThreadTuner)


LAMBDA_BLOCK_VALUES = 1 << 22  # fictitious_density: (K, rows, NX) float64 blocks of 32 MB


def fictitious_density(model: Model) -> np.ndarray:
    """(2, NY, NX) lambda: 1/4 of the absolute row sum of the bond stiffness (dt = 1).

    For node i and component a the row of the stiffness matrix holds
    ``sum_j k_ij n_a n_b`` on the diagonal block and ``-k_ij n_a n_b`` for each
    neighbour, with ``k_ij = c w V / |xi|``; so ``sum |K| = 2 sum_j k_ij (n_a^2 + |n_x n_y|)``.
    """
    lat, st = model.lattice, model.lattice.stencil
    factor = st.weight * lat.volume / st.length
    nx, ny = st.di / np.hypot(st.di, st.dj), st.dj / np.hypot(st.di, st.dj)
    cross = np.abs(nx * ny)
    lam = np.empty((2,) + lat.shape)
    block = max(1, LAMBDA_BLOCK_VALUES // max(1, st.size * lat.shape[1]))  # rows per block
    for r0 in range(0, lat.shape[0], block):  # row blocks: no (K, NY, NX) float64 temporaries
        rows = slice(r0, r0 + block)
        k = model.bonds.c_table[model.bonds.initial_code[:, rows]] * factor[:, None, None]
        for a, n in enumerate((nx, ny)):
            lam[a, rows] = 0.25 * 2.0 * np.tensordot(n * n + cross, k, axes=(0, 0))
    lam *= SAFETY
    return np.where(lam > 0, lam, 1.0)


def solve_static(
    model: Model,
    *,
    linear: bool = True,
    tolerance: float = 1e-6,
    max_iterations: int = 200000,
    check_every: int = 20,
    quiet: bool = False,
    precision: str = "float64",
) -> StaticResult:
    """Relax to static equilibrium under the model's body forces (no bond breaking).

    Each iteration is one force evaluation and two node passes
    (:func:`adr_measure`: local stiffness sums and residual; :func:`adr_update`),
    run as one sweep (:func:`~icepd.kernels.adr_fused.adr_iteration`) with
    the pair kernel: iteration n's update is applied at the start of sweep
    n + 1 (and after the last one), the same arithmetic in the same order.
    ``precision="float32"`` evaluates forces in single precision; the
    residual then stalls near 3e-6 and convergence takes more iterations,
    so it suits only loose tolerances.

    Prescribed displacements (``loads.displaced``) start at their final
    value and stay there (their components are not free); without a body
    force the residual is measured against the out-of-balance force of that
    first state, ``||F_int(u_0)||`` on the free components.  (The damping's
    Rayleigh quotient then also sums ``u^2`` of the prescribed components in
    its denominator, a slightly low damping estimate: about 1% for a plate
    pulled by three layers.)
    """
    loads = model.loads
    free = loads.free
    body = np.ascontiguousarray(np.where(free, loads.body_force, 0.0))
    b_norm = float(np.linalg.norm(body))
    displaced = loads.displaced & ~free if getattr(loads, "displaced", None) is not None else None
    moved = displaced is not None and bool(np.any(loads.displacement[displaced] != 0.0))
    if b_norm == 0.0 and not moved:
        raise ValueError(
            "static solve needs a load: add a traction or force condition, or a prescribed "
            "displacement ([[bc]] type = 'traction', 'force' or 'displacement')"
        )
    lam = fictitious_density(model)
    inv_lam = np.ascontiguousarray(np.where(free, 1.0 / lam, 0.0))  # 0: held component (no ADR update)
    row_has_body = np.ascontiguousarray(np.any(body != 0.0, axis=(0, 2)), dtype=np.uint8)
    field_ = ForceField(model, linear=linear, breaking=False, precision=precision)
    fused = FUSED and field_.kernel == "pair"
    ny = model.lattice.shape[0]
    row_num, row_den, row_res = np.zeros(ny), np.zeros(ny), np.zeros(ny)
    u = np.where(displaced, loads.displacement, 0.0) if moved else np.zeros((2,) + model.lattice.shape)
    v = np.zeros_like(u)
    f_old = np.zeros_like(u)
    if field_.single:
        np.copyto(field_.u_single, u, casting="same_kind")

    def sweep(update: bool, damping: float):
        """The previous iteration's update (if ``update``), the forces, the measure: ``(num, den, res2)``."""
        if fused:  # one sweep over the grid
            return adr_iteration(
                *field_.pair_arguments(u, energy=False),
                u,
                v,
                field_.force,
                body,
                row_has_body,
                inv_lam,
                f_old,
                update,
                damping,
                field_.u_single,
                field_.single,
                row_num,
                row_den,
                row_res,
            )
        if update:
            adr_update(u, v, f_old, inv_lam, damping, field_.u_single, field_.single)
        field_.evaluate(u, energy=False, u_is_current=field_.single)
        return adr_measure(u, v, field_.force, body, row_has_body, inv_lam, f_old, row_num, row_den, row_res)

    with numba_threads(field_.threads):
        sweep(False, 0.0)  # F^0: f_old = F_int + b on the free components (v = 0: no stiffness estimate)
    if b_norm == 0.0:  # displacement control only: relative to the first out-of-balance force
        b_norm = float(np.linalg.norm(f_old))
    v[...] = 0.5 * f_old / lam  # v^(1/2); 0 on held components, where f_old is 0
    u += v
    if field_.single:
        np.copyto(field_.u_single, u, casting="same_kind")
    history = {"iteration": [], "residual": [], "damping": []}
    residual, converged, it = float("inf"), False, 0
    t0 = time.perf_counter()
    bar = progress_bar(max_iterations, "static (ADR)", quiet)
    damping = 0.0
    tuner = ThreadTuner(field_.threads)  # the fastest thread count of its ladder, by timed iterations
    with numba_threads(field_.threads):  # node passes as the force kernel
        for it in range(1, max_iterations + 1):
            field_.threads = tuner.begin()
            # f_old becomes F_int + b on the free components (it is what the update uses)
            num, den, res2 = sweep(it > 1, damping)
            damping = 2.0 * np.sqrt(num / den) if num > 0.0 and den > 0.0 else 0.0
            damping = min(float(damping), 1.99)
            tuner.end(timed=it % check_every != 0)
            if it % check_every == 0:
                residual = float(np.sqrt(res2)) / b_norm
                history["iteration"].append(it)
                history["residual"].append(residual)
                history["damping"].append(damping)
                bar.update(check_every)
                bar.set_postfix(residual=f"{residual:.2e}", refresh=False)
                if residual < tolerance:
                    converged = True
                    break
        adr_update(u, v, f_old, inv_lam, damping, field_.u_single, field_.single)  # the last iteration's update
        bar.close()
    wall = time.perf_counter() - t0
    rate = field_.bond_updates * it / wall if wall > 0 else float("nan")
    return StaticResult(
        u=u,
        converged=converged,
        iterations=it,
        residual=residual,
        history={k: np.asarray(vv) for k, vv in history.items()},
        wall_seconds=wall,
        bond_updates_per_second=rate,
        thread_steps=dict(tuner.counts),
    )
