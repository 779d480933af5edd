"""Stage 2 of the pipeline: the model.  Takes a :class:`~icepd.case.Case`, hands on a
:class:`Model` (:func:`build_model`): everything a solver needs, as arrays in SI units.

Built in this order (:mod:`~icepd.model.build`): the lattice and its node mask
(:mod:`~icepd.model.lattice`: real nodes, virtual layers, cut-outs), the grains
(:mod:`~icepd.model.grains`: Voronoi polycrystal, c-axes), the bonds and their class table
(:mod:`~icepd.model.bonds`, :mod:`~icepd.model.crystal_fit`: constants, critical stretches,
grain-boundary bonds), the boundary conditions and loads (:mod:`~icepd.model.bc`), pre-cracks
and no-fail zones, the indenters and contact set-up (:mod:`~icepd.model.rigid`,
:mod:`~icepd.model.contact`), with a memory check first (:mod:`~icepd.model.memory`).

The names are imported on first use, so the figure process can import
:mod:`icepd.model.grains` without loading numba.
"""

from icepd.core.lazy import lazy_face

__all__ = ["Model", "build_model"]

__getattr__, __dir__ = lazy_face(__name__, {"Model": "icepd.model.build", "build_model": "icepd.model.build"})
