"""Stage 5 of the pipeline: a run end to end.  Takes a case (and a run directory), hands on a
:class:`~icepd.output.result.Result` and the written run directory.

- :mod:`~icepd.driver.runner`: :func:`~icepd.driver.runner.run` and
  :func:`~icepd.driver.runner.info` (case -> model -> solver -> measures -> result -> files);
- :mod:`~icepd.driver.solve`: each solver's options from the case;
- :mod:`~icepd.driver.resume`: the ``--resume`` policy (which case a checkpoint may continue);
- :mod:`~icepd.driver.warm_up`: compiling kernels in the background on a cold cache;
- :mod:`~icepd.driver.background`, :mod:`~icepd.driver.process`: the second process that draws
  figures and compiles kernels while a run works.

Empty on purpose: ``python -m icepd.driver.background`` must not load numba through it.
"""
