"""Finite-element reference solutions (requires the optional ``scikit-fem``)."""

from icepd.fem.reference import DEFAULT_DIVISIONS, FemSolution, refinement_change, solve_plate

__all__ = ["DEFAULT_DIVISIONS", "FemSolution", "refinement_change", "solve_plate"]
