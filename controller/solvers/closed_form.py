"""The common frame of the closed-form solvers (inverse and the damped family):

    [prior: v <- v - J prior]  ->  weigh (J_w = W J, v_w = W v)  ->  [approach scaling of v_w]
      ->  core solve  ->  [+ prior]  ->  [collision rows]  ->  [uniform scaling]
      ->  [acceleration limiting]  ->  [position limits  ->  the rows on the joints the box left free]

A solver subclasses `ClosedForm` and implements `_core`, which writes qdot and the damping it
applied into the result. The SVD of J_w is computed at most once per step and shared.

With a prior (path timing's planned joint velocity, see base.Solver) the core solves only the
remainder v - J prior and the prior is added back: the total is prior + core(v - J prior), and
every later step (the collision rows, the speed cap, the acceleration window, the position
limits) acts on that total, as on a plain command in clock timing.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import mujoco
import numpy as np

from ..rotations import Array
from .base import Context, SolverResult, Status, param
from .collision_limit import slow_approach
from .linalg import SVD
from .safety import Safety, SafetyParams
from .weights import WeightedParams, weight_vector

mul_mat_vec = mujoco.mju_mulMatVec  # a plain C loop: numpy's dot of a (6, 6) goes through BLAS
copyto = np.copyto
_OK = Status.OK


@dataclass(frozen=True)
class ClosedFormParams(WeightedParams, SafetyParams):
    """Task-space weights and joint-speed safety options, shared by every closed-form solver."""


@dataclass(frozen=True)
class DampedParams(ClosedFormParams):
    """The damped family's defaults: uniform speed scaling on. No damping law alone keeps the
    commanded joint speed within the limit on boundary_reach without also costing tracking
    accuracy on circle (the pose-error feedback makes v large at full stretch)."""

    speed_scaling: str = param("uniform", "-", "uniform: scale qdot so the fastest joint is at its speed limit",
                               choices=("off", "uniform"))


class ClosedForm:
    def __init__(self, params: ClosedFormParams, context: Context) -> None:
        self.params = params
        self.w = weight_vector(params)
        # Unit weights (the default) leave J and v as they are (1.0 * x is x exactly): then J_w
        # is J itself and the two multiplies are skipped.
        self.unweighted = bool(np.all(self.w == 1.0))
        self._w_rows = np.repeat(self.w[:, None], 6, axis=1)  # w_i along row i: no broadcast per step
        self.safety = Safety(params, context, self.w)
        self.svd = SVD()
        self.result = SolverResult()
        self.Jw = np.zeros((6, 6))
        self.vw = np.zeros(6)
        self._limit: Any = None  # a RowLimit (collision avoidance), with its G and h
        self._G, self._h = np.zeros((0, 6)), np.zeros(0)
        self._jp, self._vr = np.zeros(6), np.zeros(6)  # J prior, v - J prior
        self._pre_box = np.zeros(6)  # the command before the position box (collision rows set)

    @property
    def keeps_speed_and_acceleration(self) -> bool:
        """Every command within the speed limits (uniform scaling) and the acceleration window
        (when the limits have one): path timing's guard then has nothing to do."""
        return self.safety.uniform

    def add_limit(self, limit: Any) -> None:
        """Rows G qdot <= h (solvers/qp.py's RowLimit) that the command is slowed to hold:
        only its component that breaks a row is removed (collision_limit.slow_approach)."""
        if self._limit is not None:
            raise ValueError("a closed-form solver takes one row limit")
        self._limit = limit
        self._G, self._h = np.zeros((limit.rows, 6)), np.full(limit.rows, np.inf)

    def solve(self, J: Array, v: Array, q: Array, prior: Array | None = None) -> SolverResult:
        r = self.result
        r.ok, r.status, r.alpha = True, _OK, 1.0
        svd, safety = self.svd, self.safety
        svd.valid = False  # SVD.reset(), inline: every step
        if prior is not None:  # the core solves what the prior leaves: v - J prior
            jp = self._jp
            mul_mat_vec(jp, J, prior)
            v = np.subtract(v, jp, out=self._vr)
        if self.unweighted:
            Jw, vw = J, v
            if safety.approach:  # it edits v_w in place: work on our copy, never the caller's v
                vw = self.vw
                vw[:] = v
        else:
            Jw, vw = self.Jw, self.vw
            np.multiply(J, self._w_rows, out=Jw)
            np.multiply(v, self.w, out=vw)
        if safety.approach:
            safety.slow(J, Jw, vw, svd, r)
        self._core(Jw, vw, r)
        if prior is not None:
            np.add(r.qdot, prior, out=r.qdot)
        if self._limit is not None:
            self._limit.constraint(q, J, self._G, self._h)
            if self._limit.active and slow_approach(self._G, self._h, r.qdot):
                r.status = Status.SLOWED
        capped = False
        if (safety.uniform or (self._limit is not None and self._limit.active)) and r.ok:
            # with collision rows set, always within the speed limits: the actuators would clip
            # each joint alone, and the clipped command need not hold the rows (scaling does)
            safety.cap(r)
            capped = True
        if safety.accel:
            safety.limit_change(r)
            capped = capped and r.status != Status.ACCEL  # prev + the scaled change: within +-vmax to rounding only
            # the rows win over the acceleration window (as in qp): a change scaled toward the
            # last command may approach an obstacle faster than the damper allows
            if self._limit is not None and self._limit.active and slow_approach(self._G, self._h, r.qdot):
                r.status = Status.RELAXED
                capped = False
        if safety.position:
            rows = self._limit is not None and self._limit.active
            if rows:
                np.copyto(self._pre_box, r.qdot)
            # the cap the last change (no window scaling, no rows after it): within +-vmax exactly
            safety.keep_position(q, r, capped)
            if rows and r.status == Status.LIMITED:
                self._rows_past_the_box(q, r, safety)
        if safety.accel:  # the next window is about the command sent, position clip included
            copyto(safety.prev, r.qdot)  # Safety.remember, inline: every step
        return r

    def _rows_past_the_box(self, q: Array, r: SolverResult, safety: Safety) -> None:
        """The position box (last) cut some joints' command and so may break a collision row the
        command held: the rows again, on the joints the box left free (slow_approach's `fixed`),
        then the speed cap and the box; twice at most (a row that only the fixed joints can serve
        stays as the box left it: the position wins, as in qp's priority)."""
        fixed = r.qdot != self._pre_box
        for _ in range(2):
            if not slow_approach(self._G, self._h, r.qdot, fixed=fixed):
                return
            safety.cap(r)
            np.copyto(self._pre_box, r.qdot)
            safety.keep_position(q, r)
            fixed |= r.qdot != self._pre_box

    def _core(self, Jw: Array, vw: Array, r: SolverResult) -> None:
        raise NotImplementedError
