"""Is the numba on-disk cache warm?  (Used to tell the user about a cold compile.)"""

from __future__ import annotations

import os


def compiled_kernels() -> tuple:
    """The numba dispatchers with an on-disk cache."""
    from .dispatch import all_kernels

    return all_kernels()


def index_path(kernel) -> str | None:
    """Where numba keeps ``kernel``'s cache index (one file per function, closures included), or None."""
    cache_file = getattr(getattr(kernel, "_cache", None), "_cache_file", None)
    return getattr(cache_file, "_index_path", None)


def kernels_cached() -> bool:
    """True when every cached kernel has an index file on disk (some variant of it was compiled before)."""
    for kernel in compiled_kernels():
        path = index_path(kernel)
        if not path or not os.path.isfile(path):
            return False
    return True
