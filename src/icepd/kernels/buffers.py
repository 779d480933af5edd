"""Work arrays for the kernels.

``np.zeros`` of a large array may return untouched copy-on-write zero pages
(calloc maps them lazily).  The vectorised kernels keep rarely used stores as
*masked* stores (the energy scratch on calls without energy, say); a masked
store to a page still mapped to the shared zero page takes a microcode
assist on every call, even with an all-false mask.  Measured at N = 400: a
force evaluation without energy ran 4x slower (15 ms instead of 4 ms) when
its energy scratch had never been written.  So work arrays are written once
when they are made.
"""

from __future__ import annotations

import numpy as np


def work_array(shape, dtype=np.float64) -> np.ndarray:
    """Zeros with every page written (see the module docstring)."""
    out = np.empty(shape, dtype=dtype)
    out.fill(0)
    return out
