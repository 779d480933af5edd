"""Is the numba on-disk cache warm?  (Used to tell the user about a cold compile.)"""

from __future__ import annotations

import os


def compiled_kernels() -> tuple:
    """The numba dispatchers with an on-disk cache."""
    from .dispatch import all_kernels

    return all_kernels()


def kernels_cached() -> bool:
    """True when every cached kernel has an index file on disk."""
    for kernel in compiled_kernels():
        cache = getattr(kernel, "_cache", None)
        path = getattr(cache, "_cache_path", None)
        if not path or not os.path.isdir(path):
            return False
        stem = kernel.py_func.__module__.rsplit(".", 1)[-1] + "." + kernel.py_func.__name__
        if not any(name.startswith(stem) and name.endswith(".nbi") for name in os.listdir(path)):
            return False
    return True
