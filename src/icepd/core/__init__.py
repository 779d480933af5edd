"""Stage 0, beside the kernels: pure functions every stage may use.  No state, no icepd imports above.

- :mod:`~icepd.core.geometry`: shapes (circles, polygons, boxes), clipping, segment tests;
- :mod:`~icepd.core.material`: elastic laws of ice (Gammon et al.'s constants, plane-stress Q,
  rotations) and the bond constants of the paper (Eqs 6-17);
- :mod:`~icepd.core.lazy`: package faces whose names are imported on first use.
"""
