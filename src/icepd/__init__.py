"""icepd: bond-based peridynamics for fracture in polycrystalline ice.

Quick use::

    import icepd
    case = icepd.load_case("cases/uniaxial.toml", ["grid.nx=60", "grid.ny=60"])
    result = icepd.run(case, out="runs/uniaxial")
    result.u        # (N, 2) displacements (m)

The names below are imported on first use (PEP 562), so ``import icepd.plot``
or ``icepd --help`` does not load numba and the kernels (0.4 s): the figure
process of :mod:`icepd.background` imports the plotting modules only.
"""

__version__ = "0.1.0"

__all__ = ["Case", "CaseError", "load_case", "run", "info", "__version__"]

_LAZY = {"Case": ".case", "CaseError": ".case", "load_case": ".case", "run": ".runner", "info": ".runner"}


def __getattr__(name: str):
    if name in _LAZY:
        from importlib import import_module

        value = getattr(import_module(_LAZY[name], __name__), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'icepd' has no attribute {name!r}")


def __dir__():
    return sorted(set(globals()) | set(__all__))
