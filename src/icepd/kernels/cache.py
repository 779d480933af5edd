"""Is the numba on-disk cache warm?  (Used to tell the user about a cold compile.)"""

from __future__ import annotations

import os


def compiled_kernels() -> tuple:
    """The numba dispatchers with an on-disk cache."""
    from icepd.kernels.dispatch import all_kernels

    return all_kernels()


def index_path(kernel) -> str | None:
    """Where numba keeps ``kernel``'s cache index (one file per function, closures included), or None."""
    cache_file = getattr(getattr(kernel, "_cache", None), "_cache_file", None)
    return getattr(cache_file, "_index_path", None)


def has_current_entry(kernel) -> bool:
    """Whether ``kernel``'s cache index holds an entry compiled from the present kernel sources
    (keys end with :data:`icepd.kernels.jit.SOURCE_DIGEST`; numba drops an index whose source
    file changed)."""
    from icepd.kernels.jit import SOURCE_DIGEST

    path = index_path(kernel)
    if not path or not os.path.isfile(path):
        return False
    try:
        index = kernel._cache._cache_file._load_index()
    except Exception:  # unreadable or another numba's format: it will be recompiled
        return False
    return any(isinstance(key, tuple) and key and key[-1] == SOURCE_DIGEST for key in index)


def kernels_cached() -> bool:
    """True when every cached kernel has an entry from the present sources on disk (some variant
    of it was compiled before): then a run loads, rather than compiles, what it uses (usually)."""
    return all(has_current_entry(kernel) for kernel in compiled_kernels())
