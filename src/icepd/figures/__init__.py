"""Stage 4 of the pipeline: pictures.  Takes a result or a run directory's arrays, hands on PNG
files and animations (matplotlib, Agg backend, imported on first use).

- :mod:`~icepd.figures.draw`: the helpers (maps, segments, margins);
- :mod:`~icepd.figures.run`: a run's figures and the dispatcher (``icepd plot``);
- :mod:`~icepd.figures.contact`, :mod:`~icepd.figures.strength`: indenter loads, force-displacement;
- :mod:`~icepd.figures.validation`: PD against FEM;
- :mod:`~icepd.figures.animate`: damage movies from snapshots (``icepd animate``).

Empty on purpose: importing a figure module must not load numba (the figure process).
"""
