"""Memory a case needs, estimated from the case alone, and the check before a run.

One formula, :func:`estimate_bytes`, serves both :meth:`icepd.model.Model.memory_bytes`
(after the build, with the real bond-code width) and :func:`check_memory`
(before anything is allocated), so the number the user is refused with is
the number ``icepd info`` prints.
"""

from __future__ import annotations

import os

from icepd.case import Case, CaseError

PROCESS_BYTES = 220_000_000  # the interpreter, NumPy, SciPy, numba with its loaded kernels, h5py, meshio
NODE_ARRAYS = 10  # (2, NY, NX) float64 node arrays of model and solver state (u, v, force, loads ...)
BOND_ARRAYS = 2  # per-bond class codes: current and initial
BOND_MASKS = 2  # per-bond one-byte masks: geometric bonds, pre-crack cuts
VTU_NODE_BYTES = 240  # writing fields.vtu at the end of a run (meshio's points, quads and compressed copies)

#: a run estimated above this gets no background process (its model built twice, or its figure
#: arrays copied there, would cost memory the estimate of ``icepd info`` does not count; the
#: seconds saved are small beside such a run)
BUILD_TWICE_MAX_BYTES = 1 << 30


def estimate_bytes(shape: tuple[int, int], stencil_size: int, code_itemsize: int = 1, vtu: bool = True) -> int:
    """Peak resident memory (bytes) of a run on a (NY, NX) grid (virtual layers
    included) with ``stencil_size`` bonds per node: the process with its
    libraries, the per-bond arrays (codes and masks), the node arrays and,
    with ``vtu``, what writing ``fields.vtu`` adds.

    The constants are counted arrays except ``PROCESS_BYTES`` and
    ``VTU_NODE_BYTES``, measured (``python benchmarks/memory.py``); against the
    measured peak of the fracture case from 100^2 to 2000^2 nodes the estimate
    is within 2% with fields.vtu and 10% without (docs/performance.md).  The
    model build peaks below the solver (it builds the bonds offset by offset).
    """
    ny, nx = shape
    nodes = int(ny) * int(nx)
    per_node = NODE_ARRAYS * 2 * 8 + (VTU_NODE_BYTES if vtu else 0)
    return PROCESS_BYTES + (BOND_ARRAYS * code_itemsize + BOND_MASKS) * stencil_size * nodes + per_node * nodes


def grid_shape(case: Case) -> tuple[int, int]:
    """(NY, NX) of the case's grid including virtual layers (nothing allocated)."""
    from icepd.model.bc import required_layers

    layers = required_layers(case)
    return (case.grid.ny + layers["bottom"] + layers["top"], case.grid.nx + layers["left"] + layers["right"])


def case_memory_bytes(case: Case) -> int:
    """:func:`estimate_bytes` for ``case`` before it is built (1-byte bond codes)."""
    from icepd.model.lattice import Stencil

    stencil = Stencil(case.dx, case.horizon, case.grid.partial_volume)
    return estimate_bytes(grid_shape(case), stencil.size, vtu=case.output.vtu)


def available_bytes() -> int | None:
    """Memory available to a new allocation (bytes): psutil if installed, else
    ``MemAvailable`` of /proc/meminfo; None where neither is known."""
    try:
        import psutil

        return int(psutil.virtual_memory().available)
    except Exception:  # not installed, or no support on this system
        pass
    try:
        with open("/proc/meminfo") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    return None


def _fmt(n: float) -> str:
    for unit in ("B", "kB", "MB", "GB", "TB", "PB"):
        if abs(n) < 1000 or unit == "PB":
            return f"{n:.3g} {unit}"
        n /= 1000.0
    return f"{n:.3g} PB"  # pragma: no cover


def check_memory(case: Case, available: int | None = None) -> int:
    """Refuse (:class:`CaseError` naming grid.nx/grid.ny, with the estimate) a case
    whose estimated memory exceeds the available memory.  Returns the estimate.

    ``ICEPD_MEMORY_LIMIT`` (bytes) overrides the available memory, e.g. for a
    job whose memory is capped below what the machine has free.
    """
    need = case_memory_bytes(case)
    limit = os.environ.get("ICEPD_MEMORY_LIMIT")
    if available is None and limit:
        try:
            available = int(float(limit))
        except ValueError:
            raise CaseError(f"ICEPD_MEMORY_LIMIT: expected a number of bytes, got {limit!r}") from None
    if available is None:
        available = available_bytes()
    if available is not None and need > available:
        ny, nx = grid_shape(case)
        raise CaseError(
            f"grid.nx, grid.ny: a {case.grid.nx} x {case.grid.ny} grid ({ny * nx:,} nodes with virtual layers) "
            f"needs about {_fmt(need)} of memory, more than the {_fmt(available)} available; "
            "choose smaller grid.nx and grid.ny"
        )
    return need
