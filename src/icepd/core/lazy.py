"""Package faces whose names are imported on first use (PEP 562).

``icepd``, ``icepd.model`` and ``icepd.solvers`` name their public objects
in their ``__init__`` but import the modules behind them only when a name is
first used, so ``import icepd`` (or the figure process, which imports
``icepd.model.grains``) does not load numba and the kernels.
"""

from __future__ import annotations

from importlib import import_module


def lazy_face(package: str, names: dict[str, str]):
    """``(__getattr__, __dir__)`` for ``package``'s ``__init__``: ``names`` maps a public name to the
    module (absolute) it comes from; an unknown name raises AttributeError as a module does."""

    def __getattr__(name: str):
        if name in names:
            value = getattr(import_module(names[name]), name)
            setattr(import_module(package), name, value)
            return value
        raise AttributeError(f"module {package!r} has no attribute {name!r}")

    def __dir__():
        return sorted(set(vars(import_module(package))) | set(names))

    return __getattr__, __dir__
