"""The QP's per-joint box l <= qdot <= u [rad/s] at one step: the per-joint limits of
solvers/qp_limits.py intersected in priority order, speed first, then position (with braking),
then the acceleration window:

    l0 = max(-qdot_max, k (q_min + margin - q)),  u0 = min(qdot_max, k (q_max - margin - q))
    with acceleration limits (a_max > 0):  l = max(l0, qdot_prev - a_max dt),  u = min(u0, qdot_prev + a_max dt)

both clipped to [-qdot_max, qdot_max] (a joint far past a limit comes back at qdot_max); a_max
is the tighter of `accel_limit` and the run's joint acceleration limits (per joint). Where a
lower-priority limit does not meet the box so far, the box collapses to the end nearest it:
where the window misses [l0, u0] (the arm was moving too fast toward a position limit), the
position and speed limits win. Under an acceleration limit a joint also brakes before its
position limit, |qdot| <= sqrt(0.8 a_max d) at a distance d (0.8: discrete steps, rounding);
below a / k the linear approach k d takes over, whose deceleration k |qdot| is then within a,
so the box never asks for more than the window allows.
"""

from __future__ import annotations

import numpy as np

from ..rotations import Array
from .base import JointLimits
from .qp_limits import BRAKE_FRACTION, AccelerationWindow, PositionLimit, SpeedLimit


class JointBox:
    """The box for joint limits `lim`, control period dt [s], position-limit gain k [1/s],
    margin [rad] and accel_limit a_max [rad/s^2] (0: only the limits' own accelerations).
    `bounds` writes it into arrays made once; `accel` says whether any acceleration limit is on."""

    def __init__(self, lim: JointLimits, dt: float, limit_gain: float, limit_margin: float, accel_limit: float) -> None:
        self.gain = limit_gain
        self.vmax = np.asarray(lim.velocity, float)
        # a_max dt per joint [rad/s]: the tighter of accel_limit and the limits' accelerations
        da = np.full(6, accel_limit * dt if accel_limit > 0.0 else np.inf)
        if lim.acceleration is not None:
            da = np.minimum(da, np.asarray(lim.acceleration, float) * dt)
        self.accel = bool(np.isfinite(da).any())
        self.da = np.where(np.isfinite(da), da, 1e300)  # "no limit" as a huge window: no inf - inf
        self.speed = SpeedLimit(self.vmax)
        self.position = PositionLimit(lim.lower, lim.upper, limit_gain, limit_margin,
                                      BRAKE_FRACTION * self.da / dt if self.accel else None)
        self.window = AccelerationWindow(self.da)
        self.lo, self.hi = self.position.lo, self.position.hi
        self._box = np.empty((2, 6))
        self._l, self._u = self._box  # views of its rows, made once
        self._t, self._s = np.empty(6), np.empty(6)

    def bounds(self, q: Array, qdot_prev: Array, accel: bool = True) -> tuple[Array, Array]:
        """The box (l, u) (6,) each [rad/s] for joint positions q (with the acceleration window
        about the previous command qdot_prev unless `accel` is False); views of internal arrays."""
        box = self._box
        pos = self.position.box(q, qdot_prev)
        # speed, then position: the position box clipped to [-qdot_max, qdot_max]
        np.maximum(pos, self.speed.box(q, qdot_prev)[0], out=box)
        np.minimum(box, self.vmax, out=box)
        if self.accel and accel:
            self._narrow(self.window.box(q, qdot_prev))
        return self._l, self._u

    def _narrow(self, limit: Array) -> None:
        """The box narrowed in place by a lower-priority limit's (2, 6) box (a, b):
        l = max(l, min(a, u)), u = min(u, max(b, l)), the old l and u on both right-hand sides:
        the intersection, or the end of the box nearest the limit where they do not meet."""
        l, u, t, s = self._l, self._u, self._t, self._s
        np.minimum(limit[0], u, out=t)
        np.maximum(limit[1], l, out=s)
        np.minimum(u, s, out=u)
        np.maximum(l, t, out=l)
