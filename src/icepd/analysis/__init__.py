"""Stage 3 of the pipeline, beside the solvers: measures of a solution.  Takes a model and a
solver's histories, hands on numbers (the summary's entries) and reference solutions.

- :mod:`~icepd.analysis.metrics`: fracture measures (intergranular fraction, damaged area, crack
  speeds, coalescence), the energy balance;
- :mod:`~icepd.analysis.strength`: a specimen's strength from its peak force;
- :mod:`~icepd.analysis.contact`: an indenter's load history (peak, mean, pressure, frequency);
- :mod:`~icepd.analysis.fem`: the linear plane-stress FEM reference (scikit-fem);
- :mod:`~icepd.analysis.cauchy_born`: the lattice's own local continuum, by nonlinear FEM.
"""
