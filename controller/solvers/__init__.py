"""Interchangeable twist-to-joint-velocity solvers, found by name: see `registry`."""

from .base import Context, JointLimits, Solver, SolverResult, Status
from .registry import REGISTRY, default_params, make, names, params_dict, spec

__all__ = [
    "Context",
    "JointLimits",
    "REGISTRY",
    "Solver",
    "SolverResult",
    "Status",
    "default_params",
    "make",
    "names",
    "params_dict",
    "spec",
]
