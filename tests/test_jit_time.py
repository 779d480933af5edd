"""compile_seconds: numba's compile time in a window, counted once."""

import threading
import time

import numba
import numpy as np

from icepd.kernels.jit_time import compiled_kernels, jit_seconds, start_recording


def test_a_compile_inside_the_window_is_counted_once():
    start_recording()
    t0 = time.perf_counter()

    @numba.njit(cache=False)
    def inner(x):
        return x * 3.0

    @numba.njit(cache=False)
    def outer(x):  # compiling outer compiles inner inside it: nested, counted once
        return inner(x).sum()

    outer(np.ones(4))
    t1 = time.perf_counter()
    outer(np.ones(4))  # already compiled: no more compile time
    t2 = time.perf_counter()
    seconds = jit_seconds(t0, t1)
    assert 0 < seconds <= t1 - t0
    assert compiled_kernels(t0, t1) == 1
    assert jit_seconds(t1, t2) == 0.0 and compiled_kernels(t1, t2) == 0


def test_a_compile_in_another_thread_counts():
    start_recording()
    t0 = time.perf_counter()

    @numba.njit(cache=False)
    def f(x):
        return x + 1

    worker = threading.Thread(target=f, args=(1.0,))
    worker.start()
    worker.join()
    assert jit_seconds(t0) > 0 and compiled_kernels(t0) == 1
