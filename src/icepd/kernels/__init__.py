"""Numba kernels: the only compiled code.  Plain arrays in and out."""

from .bond_force import bond_forces, gather_forces, pair_forces

__all__ = ["bond_forces", "gather_forces", "pair_forces"]
