"""icepd: bond-based peridynamics for fracture in polycrystalline ice.

Quick use::

    import icepd
    case = icepd.load_case("cases/uniaxial.toml", ["grid.nx=60", "grid.ny=60"])
    result = icepd.run(case, out="runs/uniaxial")
    result.u        # (N, 2) displacements (m)
"""

__version__ = "0.1.0"

from .case import Case, CaseError, load_case  # noqa: E402
from .runner import info, run  # noqa: E402

__all__ = ["Case", "CaseError", "load_case", "run", "info", "__version__"]
