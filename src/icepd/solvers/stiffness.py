"""The sparse stiffness of linear bonds and its solver (for the quasi-static solver).

With linearised kinematics a bond between nodes i and j (reference vector
``xi = |xi| n``) has the elongation ``e = n . (u_j - u_i)`` and carries the
force ``k e n``, with the bond stiffness

    k = c w V^2 / |xi|       (N/m)

(``c`` the bond constant, N/m^6; ``w`` the partial-volume factor; ``V`` the
node volume, m^3), the same bond law as the force kernel's ``linear`` branch
times the node volume.  Stacking the elongations of all bonds, ``e = B u``
with a sparse ``(nb, 2 N)`` matrix ``B`` of four entries per row, the
stiffness matrix is ``K = B^T diag(k) B`` and ``K u`` is the force (N) that
the rest of the world must apply to each component to hold the body in
equilibrium (``-f_int V``).  Degrees of freedom are the flattened
``(NY, NX)`` node grid times two components, ``dof = 2 (iy NX + ix) + a``.

:class:`StiffnessSolver` solves ``K_ff u_f = b`` on the free components for
a changing set of intact bonds: a sparse LU factorisation (SuperLU in
symmetric mode, diagonal pivots, on a geometric nested-dissection ordering of
the grid) of the last refactored matrix serves as the preconditioner of a
conjugate-gradient solve on the current matrix.  Breaking ``r`` bonds is a
rank-``r`` change, so CG on the damaged matrix converges in at most
``r + 1`` iterations with that preconditioner, and the iterations grow as
bonds break.  The matrix is refactored when the work done in CG since the
last factorisation exceeds the work that factorisation took (the
"ski-rental" rule: never more than twice the cost of the best schedule in
hindsight), or when CG has not converged in :data:`CG_MAX_ITERATIONS`.
Work is counted, not timed, so the schedule (and with it every bit of the
result) is the same in every run and after a resume: a CG iteration costs
the entries it reads (the factor's ``L + U`` once, ``B_f`` twice), a
factorisation :data:`FACTOR_ENTRY_COST` entries per multiply-add of the
elimination (``sum_k |L_k| |U_k|`` over the factor's columns and rows,
counted on the first factor: breaking bonds only removes fill, 4.5% of it
with a seventh of the bonds gone at 150 x 150).
:meth:`StiffnessSolver.checkpoint_state` holds the schedule and the bonds
the preconditioner was factored for, so a resumed solver refactors the same
matrix (:mod:`icepd.solvers.checkpoint`).  A tiny diagonal
``REGULARIZATION * mean(diag K)`` keeps the matrix definite once pieces come
loose (a node whose bonds all broke, a fragment): the loads of a connected
body are orthogonal to such zero-energy modes, so they pick up no
displacement and no bond stretch from it.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from icepd.kernels.bond_force import half_stencil
from icepd.model.lattice import neighbour_view

#: relative diagonal added to K_ff (see module docstring)
REGULARIZATION = 1e-10
#: precision of the factorisation: it only preconditions CG, which runs in float64 to CG_TOLERANCE,
#: so single precision (half the memory traffic of the factor and of every triangular solve) loses nothing
FACTOR_DTYPE = np.float32
#: relative diagonal of the single-precision factor: a preconditioner need not be exact, and float32
#: elimination errors (~1e-7) would turn the 1e-10 of loose pieces into negative pivots
FACTOR_REGULARIZATION = 1e-6
#: give up on CG (and refactor) after this many iterations
CG_MAX_ITERATIONS = 300
#: CG stops at ||r|| <= CG_TOLERANCE ||b||
CG_TOLERANCE = 1e-8
#: nested dissection: boxes of at most this many nodes are not split further
ND_LEAF = 64
#: the time of one multiply-add of the factorisation over the time of reading one entry in a CG iteration:
#: the refactor schedule compares CG entries read with this times the elimination's multiply-adds
#: (measured by benchmarks/qs_work_units.py on the 2-core development machine; docs/strength.md)
FACTOR_ENTRY_COST = 0.2


@dataclass
class BondList:
    """Every bond once (the half stencil of :func:`~icepd.kernels.bond_force.half_stencil`).

    Attributes (nb bonds intact at t = 0):
        i, j: (nb,) flat node indices ``iy NX + ix`` of the two ends (j = i + offset)
        k, iy, ix: (nb,) stencil offset index and grid position of the copy stored at i
        kk: (nb,) stencil offset index of the copy stored at j
        jy, jx: (nb,) grid position of j
        length: (nb,) |xi| (m)
        stiffness: (nb,) k = c w V^2 / |xi| (N/m)
        s0: (nb,) critical stretch (inf: no-fail)
        kind: (nb,) bond kind (:data:`~icepd.model.bonds.KIND_NAMES`)
        B: (nb, 2 N) CSR matrix of elongations, ``e = B u`` (m)
    """

    i: np.ndarray
    j: np.ndarray
    k: np.ndarray
    iy: np.ndarray
    ix: np.ndarray
    kk: np.ndarray
    jy: np.ndarray
    jx: np.ndarray
    length: np.ndarray
    stiffness: np.ndarray
    s0: np.ndarray
    kind: np.ndarray
    B: object = field(repr=False)

    @property
    def count(self) -> int:
        return len(self.i)


def bond_list(model) -> BondList:
    """The intact bonds of ``model`` (its current ``bonds.code``) as a :class:`BondList`."""
    import scipy.sparse as sp

    lat, b = model.lattice, model.bonds
    st = lat.stencil
    ny, nx = lat.shape
    index = np.arange(ny * nx).reshape(ny, nx)
    rows_y, rows_x = np.indices((ny, nx))
    parts: dict[str, list] = {name: [] for name in ("i", "j", "k", "iy", "ix", "kk", "jy", "jx", "code", "nx", "ny")}
    for k in half_stencil(st.di, st.dj):
        di, dj = int(st.di[k]), int(st.dj[k])
        src, nb_index = neighbour_view(index, di, dj)
        code = b.code[k][src]
        alive = code != 0
        parts["i"].append(index[src][alive])
        parts["j"].append(nb_index[alive])
        parts["k"].append(np.full(np.count_nonzero(alive), k))
        parts["kk"].append(np.full(np.count_nonzero(alive), st.opposite[k]))
        parts["iy"].append(rows_y[src][alive])
        parts["ix"].append(rows_x[src][alive])
        parts["code"].append(code[alive])
    i = np.concatenate(parts["i"]).astype(np.int64)
    j = np.concatenate(parts["j"]).astype(np.int64)
    k = np.concatenate(parts["k"]).astype(np.int64)
    iy, ix = np.concatenate(parts["iy"]), np.concatenate(parts["ix"])
    code = np.concatenate(parts["code"])
    jy, jx = iy + st.dj[k], ix + st.di[k]
    length = st.length[k]
    nvec_x, nvec_y = st.di[k] * lat.dx / length, st.dj[k] * lat.dx / length
    stiffness = b.c_table[code] * st.weight[k] * lat.volume**2 / length
    nb = len(i)
    rows = np.repeat(np.arange(nb), 4)
    cols = np.stack([2 * j, 2 * j + 1, 2 * i, 2 * i + 1], axis=1).ravel()
    vals = np.stack([nvec_x, nvec_y, -nvec_x, -nvec_y], axis=1).ravel()
    B = sp.csr_matrix((vals, (rows, cols)), shape=(nb, 2 * ny * nx))
    return BondList(
        i=i,
        j=j,
        k=k,
        iy=iy,
        ix=ix,
        kk=np.concatenate(parts["kk"]).astype(np.int64),
        jy=jy,
        jx=jx,
        length=length,
        stiffness=stiffness,
        s0=b.s0_table[code],
        kind=b.kind_table[code],
        B=B,
    )


def nested_dissection(iy: np.ndarray, ix: np.ndarray, width: int, leaf: int = ND_LEAF) -> np.ndarray:
    """A fill-reducing order of grid nodes: recursive bisection of their bounding box.

    ``iy, ix`` (n,) grid positions; ``width`` the separator width in nodes
    (the stencil's reach, so no bond crosses it).  Each box is split across
    its longer side into two halves and the ``width`` rows or columns
    between them; the halves are ordered first (recursively), the separator
    last.  Returns (n,) indices into the inputs.
    """
    order: list[np.ndarray] = []
    stack = [(np.arange(len(iy)), False)]
    # iterative post-order: a box is pushed back as "emit" after its halves
    while stack:
        sel, emit = stack.pop()
        if emit:
            order.append(sel)
            continue
        if len(sel) <= leaf:
            order.append(sel)
            continue
        y, x = iy[sel], ix[sel]
        c = x if (x.max() - x.min()) >= (y.max() - y.min()) else y
        mid = (int(c.min()) + int(c.max())) // 2
        lo, sep, hi = sel[c < mid], sel[(c >= mid) & (c < mid + width)], sel[c >= mid + width]
        if len(lo) == 0 or len(hi) == 0:
            order.append(sel)
            continue
        stack.append((sep, True))
        stack.append((hi, False))
        stack.append((lo, False))
    return np.concatenate(order) if order else np.zeros(0, dtype=np.int64)


def bond_stiffness(stiffness: np.ndarray, alive: np.ndarray) -> np.ndarray:
    """(nb,) the bonds' present stiffness (N/m): ``alive`` (nb,) bool selects the intact bonds (brittle
    bonds), or is (nb,) float64, each bond's share of its stiffness (softening bonds on their
    saw-tooth, :func:`icepd.core.softening.saw_tooth`; 0 when broken)."""
    if alive.dtype == bool:
        return np.where(alive, stiffness, 0.0)
    return stiffness * alive


class StiffnessSolver:
    """Solve ``K_ff u_f = b`` for the current intact bonds (see the module docstring).

    ``bonds`` the :class:`BondList`; ``free`` (2 N,) bool, the unknown
    components; ``width`` the stencil reach in nodes.  ``alive`` (nb,) bool
    passed to :meth:`solve` selects the intact bonds (or, float64, gives each
    bond's share of its stiffness: :func:`bond_stiffness`).  Counters:
    ``factorisations``, ``cg_iterations``, ``solves``, ``factor_seconds``,
    ``solve_seconds``; the schedule: ``cg_work`` (entries read by CG since the
    last factorisation) against ``factor_work`` (that factorisation's cost in
    the same unit).  A checkpoint participant (``checkpoint_state`` /
    ``restore_state``) under the name ``stiffness``.
    """

    checkpoint_name = "stiffness"
    #: the counters and the schedule, saved in a checkpoint (the factor itself is rebuilt from the bonds)
    _SAVED = (
        "factorisations",
        "cg_iterations",
        "solves",
        "factor_seconds",
        "solve_seconds",
        "last_iterations",
        "cg_work",
        "factor_work",
        "_refactor_next",
    )

    def __init__(self, bonds: BondList, free: np.ndarray, grid_nx: int, width: int):
        free_dofs = np.flatnonzero(free)
        self.bonds = bonds
        # order the free components by the nested dissection of their nodes (x and y of a node together)
        nodes, inverse = np.unique(free_dofs // 2, return_inverse=True)
        node_order = nested_dissection(nodes // grid_nx, nodes % grid_nx, width)
        rank = np.empty(len(nodes), dtype=np.int64)
        rank[node_order] = np.arange(len(nodes))
        perm = np.argsort(rank[inverse] * 2 + free_dofs % 2, kind="stable")
        self.dofs = free_dofs[perm]  # free dofs in solver order
        self.Bf = bonds.B[:, self.dofs].tocsr()
        self.Bf_t = self.Bf.T.tocsr()
        self.n = len(self.dofs)
        diag = np.asarray(self.Bf_t.multiply(self.Bf_t) @ bonds.stiffness).ravel()  # diag K_ff, intact
        self.eps = REGULARIZATION * (float(diag.mean()) if self.n else 1.0)
        self._factor = None
        self._factor_alive = None
        self._refactor_next = True
        self._iteration_work = 0  # entries one CG iteration reads with the current factor
        self.factorisations = 0
        self.cg_iterations = 0
        self.solves = 0
        self.factor_seconds = 0.0
        self.solve_seconds = 0.0
        self.last_iterations = 0
        self.cg_work = 0
        self.factor_work = 0.0

    def matrix(self, alive: np.ndarray):
        """K_ff (CSC, solver order) for the intact bonds ``alive`` (N/m), with the regularisation."""
        import scipy.sparse as sp

        d = bond_stiffness(self.bonds.stiffness, alive)
        K = self.Bf_t @ sp.diags(d) @ self.Bf
        return (K + sp.identity(self.n, format="csr") * self.eps).tocsc()

    def _factorise(self, alive: np.ndarray) -> None:
        """Factor K_ff of the bonds ``alive`` as the preconditioner, and the work units of the schedule."""
        from scipy.sparse.linalg import splu

        K = self.matrix(alive)
        if FACTOR_DTYPE != np.float64:
            import scipy.sparse as sp

            shift = (FACTOR_REGULARIZATION - REGULARIZATION) / REGULARIZATION * self.eps
            K = (K + sp.identity(self.n, format="csc") * shift).astype(FACTOR_DTYPE).tocsc()
        self._factor = splu(K, permc_spec="NATURAL", diag_pivot_thresh=0.0, options={"SymmetricMode": True})
        self._factor_alive = alive.copy()
        if not self.factor_work:  # the first factor's count serves them all (bonds only ever soften or break)
            self.factor_work = FACTOR_ENTRY_COST * elimination_work(self._factor)
        self._iteration_work = int(self._factor.nnz) + 2 * int(self.Bf.nnz)

    def _refactor(self, alive: np.ndarray) -> None:
        t0 = time.perf_counter()
        self._factorise(alive)
        self.factorisations += 1
        self._refactor_next = False
        self.cg_work = 0
        self.factor_seconds += time.perf_counter() - t0

    def checkpoint_state(self) -> dict:
        """The counters, the schedule and the bonds of the current factor ((nb,) bool, or None)."""
        state = {name.lstrip("_"): getattr(self, name) for name in self._SAVED}
        state["factor_alive"] = self._factor_alive
        return state

    def restore_state(self, state: dict) -> None:
        """Continue from :meth:`checkpoint_state`: the same counters and schedule, and the preconditioner
        factored again for the same bonds (bit for bit the same factor; not counted as a factorisation)."""
        for name in self._SAVED:
            setattr(self, name, state[name.lstrip("_")])
        alive = state["factor_alive"]
        if alive is None:
            self._factor = self._factor_alive = None
            return
        if alive.shape != (self.bonds.count,) or alive.dtype not in (bool, np.float64):
            raise ValueError(
                f"checkpoint: the factor's bonds are {alive.dtype}{list(alive.shape)}, "
                f"this run has {self.bonds.count} bonds"
            )
        self._factorise(alive)

    def apply(self, alive: np.ndarray, x: np.ndarray) -> np.ndarray:
        """K_ff x without forming K: ``B_f^T (k B_f x)`` (plus the regularisation)."""
        return self.Bf_t @ (bond_stiffness(self.bonds.stiffness, alive) * (self.Bf @ x)) + self.eps * x

    def solve(self, alive: np.ndarray, rhs: np.ndarray, x0: np.ndarray | None = None) -> np.ndarray:
        """u_f (free components, solver order) with ``K_ff u_f = rhs`` for the bonds ``alive``."""
        t0 = time.perf_counter()
        self.solves += 1
        if self._factor is None or self._refactor_next:
            self._refactor(alive)
        if FACTOR_DTYPE == np.float64 and np.array_equal(alive, self._factor_alive):
            x = self._factor.solve(rhs)
            self.last_iterations = 0
        else:
            x, its, ok = self._pcg(alive, rhs, x0)
            self.cg_iterations += its
            self.cg_work += its * self._iteration_work
            self.last_iterations = its
            if not ok:
                self._refactor(alive)
                x, its, ok = self._pcg(alive, rhs, None)
                self.cg_iterations += its
                self.cg_work += its * self._iteration_work
                if not ok:
                    raise RuntimeError(f"CG did not converge in {CG_MAX_ITERATIONS} iterations after refactoring")
            elif self.cg_work > self.factor_work:
                self._refactor_next = True
        self.solve_seconds += time.perf_counter() - t0
        return x

    def _precondition(self, r: np.ndarray) -> np.ndarray:
        if FACTOR_DTYPE == np.float64:
            return self._factor.solve(r)
        return self._factor.solve(r.astype(FACTOR_DTYPE)).astype(np.float64)

    def _pcg(self, alive, b, x0):
        """Preconditioned conjugate gradients; returns (x, iterations, converged)."""
        norm_b = float(np.linalg.norm(b))
        x = np.zeros_like(b) if x0 is None else x0.copy()
        if norm_b == 0.0:
            return np.zeros_like(b), 0, True
        r = b - self.apply(alive, x)
        z = self._precondition(r)
        p = z.copy()
        rz = float(r @ z)
        for it in range(1, CG_MAX_ITERATIONS + 1):
            q = self.apply(alive, p)
            alpha = rz / float(p @ q)
            x += alpha * p
            r -= alpha * q
            if float(np.linalg.norm(r)) <= CG_TOLERANCE * norm_b:
                return x, it, True
            z = self._precondition(r)
            rz_new = float(r @ z)
            p = z + (rz_new / rz) * p
            rz = rz_new
        return x, CG_MAX_ITERATIONS, False


def elimination_work(factor) -> float:
    """Multiply-adds of the sparse LU factorisation ``factor`` (a SuperLU object):
    ``sum_k (|L_k| - 1) |U_k|``, with ``|L_k|`` the entries of column k of L (its unit diagonal
    included) and ``|U_k|`` those of row k of U; a count from the factor's structure only."""
    lower, upper = factor.L, factor.U
    column = np.diff(lower.indptr).astype(np.float64)
    row = np.bincount(upper.indices, minlength=upper.shape[0]).astype(np.float64)
    return float(np.sum((column - 1.0) * row))


class LocalRelaxation:
    """Re-equilibrate the neighbourhood of freshly broken bonds, the rest of the body held.

    For the cascade rounds of the quasi-static solver (bonds breaking at a
    fixed displacement): the nodes within ``radius`` grid steps of the broken
    bonds' ends form a window; its free components are solved exactly for
    the current bonds with everything outside held at its current
    displacement.  Near the crack tip, where the next bonds fail, this is the
    equilibrium to within the far field's slow response, which the caller's
    global solve then supplies.
    """

    def __init__(
        self, bonds: BondList, free: np.ndarray, f_ext: np.ndarray, shape: tuple[int, int], radius: int, width: int
    ):
        self.bonds, self.free, self.f_ext, self.width = bonds, free, f_ext, int(width)
        self.shape, self.radius = shape, int(radius)
        self.Bt = bonds.B.T.tocsr()
        self.solves = 0
        self.dofs = 0

    def relax(self, u: np.ndarray, lam: float, i: np.ndarray, j: np.ndarray, alive: np.ndarray) -> None:
        """Update ``u`` (full dofs, m) in place around the nodes ``i``, ``j`` (flat indices)."""
        import scipy.sparse as sp
        from scipy.sparse.linalg import splu

        ny, nx = self.shape
        window = np.zeros((ny, nx), dtype=bool)
        r = self.radius
        for node in np.unique(np.concatenate([i, j])):
            y, x = divmod(int(node), nx)
            window[max(0, y - r) : y + r + 1, max(0, x - r) : x + r + 1] = True
        nodes = np.flatnonzero(window.ravel())
        nodes = nodes[nested_dissection(nodes // nx, nodes % nx, self.width)]
        dofs = np.stack([2 * nodes, 2 * nodes + 1], axis=1).ravel()
        dofs = dofs[self.free[dofs]]
        if len(dofs) == 0:
            return
        k_alive = bond_stiffness(self.bonds.stiffness, alive)
        residual = lam * self.f_ext[dofs] - (self.Bt[dofs] @ (k_alive * (self.bonds.B @ u)))
        rows = np.unique(self.Bt[dofs].indices)  # bonds touching the window's free components
        Bw = self.bonds.B[rows].tocsc()[:, dofs]
        Kw = (Bw.T @ sp.diags(k_alive[rows]) @ Bw).tocsc()
        eps = REGULARIZATION * max(float(Kw.diagonal().mean()), 1e-300)
        Kw = (Kw + sp.identity(len(dofs), format="csc") * eps).tocsc()
        u[dofs] += splu(Kw, permc_spec="NATURAL", diag_pivot_thresh=0.0, options={"SymmetricMode": True}).solve(
            residual
        )
        self.solves += 1
        self.dofs += len(dofs)
