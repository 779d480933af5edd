"""Stage 3 of the pipeline, beside the solvers: results and run directories.  Takes a solved model,
hands on a :class:`~icepd.output.result.Result` (node arrays in SI units) and the files of a run
directory (``result.h5``, ``fields.vtu``, ``summary.json``, ``case.toml``), written atomically and
never silently replaced (:mod:`~icepd.output.run_dir`, which also reads them back).  Draws nothing:
figures are a callback of the caller.
"""
