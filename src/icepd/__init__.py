"""icepd: bond-based peridynamics for fracture in polycrystalline ice.

Quick use::

    import icepd
    case = icepd.load_case("cases/uniaxial.toml", ["grid.nx=60", "grid.ny=60"])
    result = icepd.run(case, out="runs/uniaxial")
    result.u        # (N, 2) displacements (m)

The pipeline, one package per stage, each importing only from those above it
in this list (the import-linter contract in ``pyproject.toml`` keeps it so):

- :mod:`icepd.kernels` (numba kernels) and :mod:`icepd.core` (pure geometry and material laws);
- :mod:`icepd.case`: a TOML case file to a validated, frozen :class:`Case`;
- :mod:`icepd.model`: a case to a :class:`~icepd.model.Model` (lattice, grains, bonds, loads, contact);
- :mod:`icepd.solvers` (explicit dynamics, ADR statics, quasi-static fracture), :mod:`icepd.analysis`
  (fracture and load measures, FEM references) and :mod:`icepd.output` (results, run directories);
- :mod:`icepd.figures`: pictures and animations from a result or a run directory;
- :mod:`icepd.driver`: a run end to end (:func:`run`, :func:`info`), resuming, the background process;
- :mod:`icepd.studies`: sweeps on Dask, validation against FEM, benchmarks;
- :mod:`icepd.cli`: the ``icepd`` command.

The names below are imported on first use (PEP 562), so ``icepd --help`` or
the figure process does not load numba and the kernels (0.4 s).
"""

from icepd.core.lazy import lazy_face

__version__ = "0.1.0"

__all__ = ["Case", "CaseError", "load_case", "run", "info", "__version__"]

__getattr__, __dir__ = lazy_face(
    __name__,
    {
        "Case": "icepd.case",
        "CaseError": "icepd.case",
        "load_case": "icepd.case",
        "run": "icepd.driver.runner",
        "info": "icepd.driver.runner",
    },
)
