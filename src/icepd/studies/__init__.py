"""Stage 6 of the pipeline: many runs and their comparison.  Takes case and sweep files, hands on
tables and figures.

- :mod:`~icepd.studies.sweep`: parameter sweeps on Dask (``icepd sweep``);
- :mod:`~icepd.studies.validate`: PD against FEM on the paper's plates (``icepd validate``);
- :mod:`~icepd.studies.bench`: throughput and memory benchmarks (``icepd bench``).
"""
