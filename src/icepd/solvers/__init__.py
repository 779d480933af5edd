"""Stage 3 of the pipeline: the solvers.  Take a :class:`~icepd.model.Model`, hand on the
displacement field and its histories (``DynamicResult``, ``StaticResult``, ``QuasiStaticResult``).

- :mod:`~icepd.solvers.forces`: the bond force field (the kernels behind one call);
- :mod:`~icepd.solvers.explicit`: explicit dynamics (velocity Verlet), with its participants:
  contact (:mod:`~icepd.solvers.contact`), observers, checkpoints (:mod:`~icepd.solvers.checkpoint`);
- :mod:`~icepd.solvers.adr`: adaptive dynamic relaxation for statics (Kilic & Madenci 2010);
- :mod:`~icepd.solvers.quasistatic` with :mod:`~icepd.solvers.stiffness`: event-driven
  quasi-static fracture on the sparse linear stiffness (its set-up in
  :mod:`~icepd.solvers.quasistatic_problem`, its state and bookkeeping in
  :mod:`~icepd.solvers.quasistatic_state`);
- :mod:`~icepd.solvers.progress`: the progress bar.

The names are imported on first use (the kernels load numba).
"""

from icepd.core.lazy import lazy_face

__all__ = ["ForceField", "solve_dynamic", "solve_static", "DynamicResult", "StaticResult"]

__getattr__, __dir__ = lazy_face(
    __name__,
    {
        "ForceField": "icepd.solvers.forces",
        "solve_dynamic": "icepd.solvers.explicit",
        "DynamicResult": "icepd.solvers.explicit",
        "solve_static": "icepd.solvers.adr",
        "StaticResult": "icepd.solvers.adr",
    },
)
