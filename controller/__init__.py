"""Resolved-rate Cartesian velocity control of a simulated UR5."""

__version__ = "0.1.0"
