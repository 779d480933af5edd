"""What the benchmarks share: the machine (CPU, cores, peak memory, threads) and the benchmark models."""

from __future__ import annotations

import dataclasses
import os
import platform
import resource
import sys
import time
from contextlib import contextmanager
from pathlib import Path

import numpy as np

from icepd.case.shipped import data_folder

CASE_PATH = data_folder("case") / "fracture.toml"  # the shipped case: icepd bench runs wherever icepd is installed


EXIT_BAD_INPUT = 2


class BenchError(RuntimeError):
    pass


def case_path() -> Path:
    """The shipped ``fracture`` case (``icepd cases``), the benchmarks' model."""
    if not CASE_PATH.is_file():
        raise BenchError(
            f"benchmark case not found: {CASE_PATH} (the shipped case fracture is missing: an incomplete "
            "install; reinstall icepd)"
        )
    return CASE_PATH


def cpu_name() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def cores() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not Linux
        return os.cpu_count() or 1


def vm_hwm_bytes(status: str) -> int | None:
    """The ``VmHWM`` line (kB) of a Linux ``/proc/PID/status`` text, in bytes; None without one."""
    for line in status.splitlines():
        if line.startswith("VmHWM:"):
            value, unit = line.split()[1:3]
            if unit != "kB":
                raise ValueError(f"VmHWM: unexpected unit {unit!r} in /proc/self/status")
            return int(value) * 1024
    return None


def peak_rss() -> tuple[int, str]:
    """This process's peak resident memory (bytes) and where it was read: ``"VmHWM"`` (Linux,
    ``/proc/self/status``: the peak of this process image) or ``"ru_maxrss"`` elsewhere.

    Not ``ru_maxrss`` where ``VmHWM`` exists: Linux carries ``ru_maxrss`` over an exec from
    the parent's image, so a benchmark started from a large process (a test session)
    would report the parent's peak."""
    try:
        peak = vm_hwm_bytes(Path("/proc/self/status").read_text())
    except OSError:
        peak = None
    if peak is not None:
        return peak, "VmHWM"
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return int(rss if sys.platform == "darwin" else rss * 1024), "ru_maxrss"  # bytes on macOS, kB elsewhere


@contextmanager
def forced_threads(threads: int | None):
    """Run on ``threads`` numba threads, small problems included (None: the solvers' own choice)."""
    from icepd.kernels import dispatch

    if threads is None:
        yield
        return
    old = dispatch.PARALLEL_MIN_BONDS
    dispatch.PARALLEL_MIN_BONDS = 0
    try:
        with dispatch.numba_threads(threads):
            yield
    finally:
        dispatch.PARALLEL_MIN_BONDS = old


def build(n: int):
    from icepd.case import load_case
    from icepd.model import build_model

    case = load_case(case_path(), [f"grid.nx={n}", f"grid.ny={n}"])
    t0 = time.perf_counter()
    model = build_model(case)
    return case, model, time.perf_counter() - t0


def with_traction(model, pressure: float = 1.0e6):
    """A copy of ``model`` (sharing its arrays) with a traction ``pressure`` (Pa) on the top edge."""
    lat = model.lattice
    body = np.array(model.loads.body_force, copy=True)
    body[1][lat.edge_row("top")] += pressure / lat.dx
    return dataclasses.replace(model, loads=dataclasses.replace(model.loads, body_force=body))


def reset_bonds(model) -> None:
    model.bonds.code[...] = model.bonds.initial_code


def _threading_layer() -> str:
    import numba

    try:
        return numba.threading_layer()
    except ValueError:  # no parallel kernel has run yet
        return "unknown"


def time_dynamic(model, dt: float, steps: int, repeats: int, precision: str = "float64"):
    """Best wall time per step (s) of ``solve_dynamic`` with breaking; the last result."""
    from icepd.solvers import solve_dynamic

    best, res = float("inf"), None
    for _ in range(repeats):
        reset_bonds(model)
        res = solve_dynamic(model, dt=dt, steps=steps, breaking=True, history_every=25, quiet=True, precision=precision)
        best = min(best, res.wall_seconds / steps)
    reset_bonds(model)
    return best, res
