"""The solver interface: a twist and a Jacobian in, joint velocities and a result record out.

A solver is built once per run (it may precompute and keep warm state) and then called once
per control step through `solve`. It writes into its own preallocated `SolverResult` and
returns it, so the hot loop allocates nothing.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import IntEnum
from typing import Any, Protocol

import numpy as np

from ..rotations import Array


class Status(IntEnum):
    """Per-step outcome, recorded as an integer series."""

    OK = 0
    SINGULAR = 1  # closed-form solve impossible: J numerically singular
    FALLBACK = 2  # the QP failed or was infeasible; the clipped damped solution was used
    SCALED = 3  # solved, then scaled down to respect joint speed limits


@dataclass(frozen=True)
class JointLimits:
    """Per-joint limits, shape (6,) each: positions [rad], speeds [rad/s]."""

    lower: Array
    upper: Array
    velocity: Array


@dataclass
class SolverResult:
    """What one `solve` produced. `qdot` (6,) [rad/s] is the command.

    `ok` is False when the step failed (counted in `solver_failures`); `damping` is the
    lambda actually applied (0 for none); `alpha` the fraction of the twist realised (QP),
    `iterations` the solver's iteration count (0 for closed forms).
    """

    qdot: Array = field(default_factory=lambda: np.zeros(6))
    ok: bool = True
    status: Status = Status.OK
    damping: float = 0.0
    alpha: float = 1.0
    iterations: int = 0


class Solver(Protocol):
    """Maps a commanded twist to joint velocities."""

    def solve(self, J: Array, v: Array, q: Array) -> SolverResult:
        """J (6, 6): world-frame geometric Jacobian of the tool point, rows [linear; angular];
        v (6,): commanded twist [m/s; rad/s], same frame; q (6,): joint positions [rad]."""
        ...


@dataclass(frozen=True)
class Context:
    """What a solver may precompute from: the run's limits and control period [s]."""

    limits: JointLimits
    dt: float


def param(default: Any, unit: str, doc: str, *, minimum: float | None = None, positive: bool = False,
          choices: tuple[str, ...] | None = None) -> Any:
    """A solver parameter: its default, unit and meaning, and the range a scenario may give."""
    meta = {"unit": unit, "doc": doc, "minimum": minimum, "positive": positive, "choices": choices}
    return field(default=default, metadata=meta)
