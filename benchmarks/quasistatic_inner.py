"""One elastic solve of the intact centre-cracked plate three ways (docs/strength.md, 'Why not ADR').

ADR (the fused kernel, linear bonds) to a residual of 1e-6 and 1e-8; the quasi-static solver's
assembly + nested-dissection factorisation + solve; and a CG re-solve preconditioned by that
factorisation after 20 bonds are removed.  Also the critical load factor 1/max(s/s0) from each.

    python benchmarks/quasistatic_inner.py 60 120      # grid.nx values (grid.ny = 2 nx)
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

from icepd.case import load_case
from icepd.model import build_model
from icepd.solvers import solve_static
from icepd.solvers.quasistatic import prescribed_components
from icepd.solvers.stiffness import StiffnessSolver, bond_list

CASE = Path(__file__).resolve().parents[1] / "cases" / "center_crack.toml"


def flat(u):
    return np.stack([u[0].ravel(), u[1].ravel()], 1).ravel()


def main(sizes):
    for n in sizes:
        model = build_model(load_case(CASE, [f"grid.nx={n}", f"grid.ny={2 * n}"]))
        solve_static(model, linear=True, tolerance=1e-3, max_iterations=50, quiet=True)  # compile / load the cache
        t = time.perf_counter()
        adr = solve_static(model, linear=True, tolerance=1e-6, max_iterations=400000, quiet=True)
        t_adr = time.perf_counter() - t
        adr8 = solve_static(model, linear=True, tolerance=1e-8, max_iterations=400000, quiet=True)
        fixed, values = prescribed_components(model)
        bonds = bond_list(model)
        up = flat(values)
        t = time.perf_counter()
        solver = StiffnessSolver(bonds, ~flat(fixed), model.lattice.shape[1], 3)
        alive = np.ones(bonds.count, dtype=bool)
        rhs = -(bonds.B.T @ (bonds.stiffness * (bonds.B @ up)))[solver.dofs]
        x = solver.solve(alive, rhs)
        t_direct = time.perf_counter() - t
        u = up.copy()
        u[solver.dofs] = x
        inv = np.where(np.isfinite(bonds.s0), 1.0 / np.where(np.isfinite(bonds.s0), bonds.s0, 1.0), 0.0) / bonds.length
        lam = 1.0 / ((bonds.B @ u) * inv).max()
        lam6 = 1.0 / ((bonds.B @ flat(adr.u)) * inv).max()
        lam8 = 1.0 / ((bonds.B @ flat(adr8.u)) * inv).max()
        ratio = (bonds.B @ u) * inv
        alive[np.argsort(-ratio)[:20]] = False  # the 20 most stretched bonds (at the crack tips)
        t = time.perf_counter()
        solver.solve(alive, rhs, x)
        t_cg = time.perf_counter() - t
        print(
            f"{n} x {2 * n}: {solver.n} dofs; ADR 1e-6: {adr.iterations} iterations {t_adr:.2f} s; "
            f"assembly + factorisation + solve {t_direct:.2f} s; CG re-solve after 20 bonds: "
            f"{solver.last_iterations} iterations {t_cg:.3f} s; lambda_c direct {lam:.6f}, ADR 1e-6 {lam6:.6f} "
            f"({lam / lam6 - 1:+.1e}), ADR 1e-8 {lam8:.6f} ({lam / lam8 - 1:+.1e}, {adr8.iterations} iterations)"
        )


if __name__ == "__main__":
    main([int(a) for a in sys.argv[1:]] or [60, 120])
