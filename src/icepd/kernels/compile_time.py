"""Time spent in numba's compiler, so a run can report it apart from the solver's work.

numba broadcasts events around its work (``numba.core.event``):
``"numba:compile"`` around each compilation (a cache miss; nested for the
functions a kernel calls) and ``"numba:compiler_lock"`` around everything
done under its compiler lock, which also covers loading a kernel from the
on-disk cache.  The listeners here add up the outermost intervals of each
(per thread, so nested events count once), from the moment this module is
imported (:mod:`icepd.kernels` imports it, before any kernel is compiled).

Usage::

    from icepd.kernels.compile_time import compile_stats
    before = compile_stats()
    ...  # build the model, run the solver
    spent = compile_stats() - before   # a CompileStats of this interval
    spent.compile_seconds               # wall seconds compiling (cache misses)
    spent.load_seconds                  # wall seconds loading compiled kernels from the cache

``compile_seconds + load_seconds`` is what a run's first calls cost beyond
the work itself; a solver's ``bond_updates_per_second`` over its loop is
unaffected by either only if its kernels were compiled before the loop's
clock started.  Times are wall clock (a compile holds one core).
"""

from __future__ import annotations

import threading
import time
from dataclasses import dataclass

from numba.core import event


@dataclass(frozen=True)
class CompileStats:
    """Totals since this module was imported (or, as a difference, over an interval)."""

    compile_seconds: float  # wall s inside outermost "numba:compile" events
    compiler_seconds: float  # wall s inside outermost "numba:compiler_lock" events (compiles and cache loads)
    compiles: int  # outermost compilations (kernels compiled, not loaded)

    @property
    def load_seconds(self) -> float:
        """Wall s under the compiler lock outside compilations: loading cached kernels (and typing calls)."""
        return max(0.0, self.compiler_seconds - self.compile_seconds)

    def __sub__(self, other: "CompileStats") -> "CompileStats":
        return CompileStats(self.compile_seconds - other.compile_seconds,
                            self.compiler_seconds - other.compiler_seconds, self.compiles - other.compiles)

    def as_dict(self) -> dict:
        return {"compile_seconds": self.compile_seconds, "cache_load_seconds": self.load_seconds,
                "kernels_compiled": self.compiles}


class _OutermostClock(event.Listener):
    """Adds up the wall time of the outermost interval of one event kind, per thread."""

    def __init__(self):
        self._local = threading.local()
        self._lock = threading.Lock()
        self.seconds = 0.0
        self.count = 0

    def on_start(self, ev):
        depth = getattr(self._local, "depth", 0)
        if depth == 0:
            self._local.t0 = time.perf_counter()
        self._local.depth = depth + 1

    def on_end(self, ev):
        depth = getattr(self._local, "depth", 0) - 1
        self._local.depth = max(depth, 0)
        if depth == 0:
            dt = time.perf_counter() - self._local.t0
            with self._lock:
                self.seconds += dt
                self.count += 1


_COMPILE = _OutermostClock()
_LOCK = _OutermostClock()
event.register("numba:compile", _COMPILE)
event.register("numba:compiler_lock", _LOCK)


def compile_stats() -> CompileStats:
    """Compiler time and compilations in this process since :mod:`icepd.kernels` was imported."""
    return CompileStats(_COMPILE.seconds, _LOCK.seconds, _COMPILE.count)


def compile_seconds() -> float:
    """Wall seconds this process spent compiling numba code (cache misses) so far."""
    return _COMPILE.seconds
