"""icepd: bond-based peridynamics for fracture in polycrystalline ice."""

__version__ = "0.1.0"
