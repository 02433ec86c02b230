"""The solver interface: a twist and a Jacobian in, joint velocities and a result record out.

A solver is built once per run (it may precompute and keep warm state) and then called once
per control step through `solve`. It writes into its own preallocated `SolverResult` and
returns it, so the hot loop allocates nothing.
"""

from __future__ import annotations

from collections.abc import Callable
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
    SCALED = 3  # solved, then scaled down uniformly to respect the joint speed limits
    SLOWED = 4  # approach scaling slowed the part of the twist that drives toward a singularity
    DAMPED = 5  # direction-preserving QP: alpha ~ 0, the damped solution inside the bounds was used
    ACCEL = 6  # the change of qdot since the last command was scaled down to the acceleration limits
    RELAXED = 7  # QP: no command met the acceleration window and the limit rows (collision) at once; solved without the window
    LIMITED = 8  # closed forms: a joint's command clipped to its position-limit box (margin and braking)


@dataclass(frozen=True)
class JointLimits:
    """Per-joint limits, shape (6,) each: positions [rad], speeds [rad/s], accelerations
    [rad/s^2] (None: no acceleration limit)."""

    lower: Array
    upper: Array
    velocity: Array
    acceleration: Array | None = None


@dataclass
class SolverResult:
    """What one `solve` produced. `qdot` (6,) [rad/s] is the command.

    `ok` is False when the step failed (counted in `solver_failures`); `damping` is the
    lambda actually applied [m] (0 for none; for per-direction methods the largest of
    `damping_dir`); `damping_dir` (6,) [m] the damping per singular direction, ordered by
    descending singular value (a uniform lambda repeats in all six); `alpha` the fraction of
    the twist realised (QP direction mode, approach scaling, uniform scaling: 1 when none);
    `iterations` the backend's iteration count (0 for closed forms); `box_clear` True when the
    solver found q where its position box holds +-vmax (it cannot cut a command within the
    speed limits; True without a box), False when it did not look or q is nearer a limit.
    """

    qdot: Array = field(default_factory=lambda: np.zeros(6))
    ok: bool = True
    status: Status = Status.OK
    damping: float = 0.0
    damping_dir: Array = field(default_factory=lambda: np.zeros(6))
    alpha: float = 1.0
    iterations: int = 0
    box_clear: bool = True

    def set_damping(self, lam: float) -> None:
        """Record one uniform damping lambda [m]."""
        self.damping = lam
        self.damping_dir.fill(lam)


class Solver(Protocol):
    """Maps a commanded twist to joint velocities. `solve` returns the step's SolverResult,
    valid until the next call (a solver reuses one record, so that a step allocates nothing).

    The prior (path timing, docs/path-timing.md): `prior` (6,) [rad/s] is the planned joint
    velocity, the solver's preferred answer. The command it returns is the *total* command, and
    every limit the solver enforces (speed, acceleration window, position limits, collision
    rows) holds on that total, exactly as without a prior: a planned motion never overrides a
    limit. The damped family returns prior + DLS(v - J prior) before its limit steps (with
    J prior = v the prior is returned as it is); qp minimises |J qdot - v|^2 + lambda^2
    |qdot - prior|^2 under all of its limits. prior = None is the plain solve (prior 0 for the
    closed forms, bit for bit).

    Optional, read once by the loop: `damping_fixed` True when the result's damping and
    damping_dir never change after construction (they are then copied into the run's rows once,
    not every step); `keeps_speed_and_acceleration` (closed_form.py)."""

    def solve(self, J: Array, v: Array, q: Array, prior: Array | None = None) -> SolverResult:
        """J (6, 6): world-frame geometric Jacobian of the tool point, rows [linear; angular];
        v (6,): commanded twist [m/s; rad/s], same frame; q (6,): joint positions [rad];
        prior (6,) or None: the planned joint velocity [rad/s] (see the class docstring)."""
        ...

    def add_limit(self, limit: Any) -> None:
        """Rows G qdot <= h (collision avoidance, solvers/collision_limit.py) that every later
        command holds: the QP as constraints, the closed forms by slowing what breaks them."""
        ...


@dataclass(frozen=True)
class Context:
    """What a solver may precompute from: the run's limits and control period [s]."""

    limits: JointLimits
    dt: float


def param(default: Any, unit: str, doc: str, *, minimum: float | None = None, positive: bool = False,
          choices: tuple[str, ...] | Callable[[], tuple[str, ...]] | None = None,
          search: tuple[float, float, str] | None = None) -> Any:
    """A solver parameter: its default, unit and meaning, and the range a scenario may give.

    search: (low, high, "log" or "linear"), the range `rrc tune` searches by default; only
    the parameters worth tuning have one."""
    meta = {"unit": unit, "doc": doc, "minimum": minimum, "positive": positive, "choices": choices, "search": search}
    return field(default=default, metadata=meta)
