"""How long a run spent on numba's just-in-time compiler.

:func:`start_recording` installs, once per process, listeners on numba's
event API: ``numba:compiler_lock`` events span every compilation and every
load of a compiled kernel from numba's on-disk cache (both happen under
numba's compiler lock); ``numba:compile`` events mark compilations from
source.  :func:`jit_seconds` then says how much of a time window (a run, the
solver's loop) went to them; intervals are merged, so nested or concurrent
compiles (a background thread) count once.  Nothing here changes how or when
kernels compile.  Times are ``time.perf_counter()`` seconds.
"""

from __future__ import annotations

import threading
import time


class _Intervals:
    """(start, end) times of one numba event kind, paired per thread."""

    def __init__(self):
        self.intervals: list[tuple[float, float]] = []
        self._open: dict[int, list[float]] = {}
        self._lock = threading.Lock()

    def on_start(self, event=None):
        with self._lock:
            self._open.setdefault(threading.get_ident(), []).append(time.perf_counter())

    def on_end(self, event=None):
        end = time.perf_counter()
        with self._lock:
            stack = self._open.get(threading.get_ident())
            if stack:
                self.intervals.append((stack.pop(), end))

    def merged(self) -> list[tuple[float, float]]:
        out: list[list[float]] = []
        with self._lock:
            items = sorted(self.intervals)
        for a, b in items:
            if out and a <= out[-1][1]:
                out[-1][1] = max(out[-1][1], b)
            else:
                out.append([a, b])
        return [(a, b) for a, b in out]

    def within(self, start: float, end: float) -> tuple[float, int]:
        """(seconds inside [start, end], number of merged intervals touching it)."""
        total, count = 0.0, 0
        for a, b in self.merged():
            part = min(b, end) - max(a, start)
            if part > 0:
                total += part
                count += 1
        return total, count


_LOCK = _Intervals()      # compiling or loading from cache
_COMPILE = _Intervals()   # compiling from source
_installed = False


def start_recording() -> None:
    """Install the listeners (idempotent; numba is imported here)."""
    global _installed
    if _installed:
        return
    from numba.core import event

    for kind, target in (("numba:compiler_lock", _LOCK), ("numba:compile", _COMPILE)):
        class _Forward(event.Listener):
            def on_start(self, ev, target=target):
                target.on_start(ev)

            def on_end(self, ev, target=target):
                target.on_end(ev)

        event.register(kind, _Forward())
    _installed = True


def jit_seconds(start: float, end: float | None = None) -> float:
    """Seconds within [start, end] (default: now) that numba spent compiling
    kernels or loading them from its cache."""
    return _LOCK.within(start, time.perf_counter() if end is None else end)[0]


def compiled_kernels(start: float, end: float | None = None) -> int:
    """Number of kernel compilations from source (outermost) within [start, end]."""
    return _COMPILE.within(start, time.perf_counter() if end is None else end)[1]
