"""Time integration: explicit dynamics and adaptive dynamic relaxation."""

from .adr import StaticResult, solve_static
from .explicit import DynamicResult, solve_dynamic
from .forces import ForceField

__all__ = ["ForceField", "solve_dynamic", "solve_static", "DynamicResult", "StaticResult"]
