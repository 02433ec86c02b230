"""The QP's limits. Each answers "which G qdot <= h do you add at this step?" (as mink's limits do).

A per-joint limit is a box lower <= qdot <= upper [rad/s], that is G = [I; -I], h = [upper;
-lower]: it writes the box as a (2, 6) array, rows (lower, upper), for the joint positions q
(6,) [rad] and the previous command qdot_prev (6,) [rad/s], and `constraint` gives the same as
(G, h). qp_box.JointBox intersects them in priority order. The limits:

- `SpeedLimit`: |qdot| <= qdot_max;
- `PositionLimit`: each joint approaches its limit, less a margin, at rate k [1/s], and under an
  acceleration limit also brakes in time: |qdot| <= sqrt(a d) at a distance d from it;
- `AccelerationWindow`: |qdot - qdot_prev| <= a_max dt;
- `RowLimit`: any other rows G qdot <= h, written in place (collision avoidance,
  solvers/collision_limit.py).
"""

from __future__ import annotations

from typing import Protocol

import numpy as np

from ..rotations import Array

# The braking rows use this fraction of a_max: the steps are discrete and the servo lags (the
# closed forms' box, solvers/safety.py, and path timing's plan, timing/law.py, use it too).
BRAKE_FRACTION = 0.8

_G_BOX = np.vstack([np.eye(6), -np.eye(6)])
_G_BOX.flags.writeable = False


class BoxLimit:
    """A per-joint limit: `box(q, qdot_prev)` (2, 6) [rad/s], rows lower and upper (an array
    of the limit's own, rewritten at each call)."""

    def __init__(self) -> None:
        self._box = np.empty((2, 6))

    def box(self, q: Array, qdot_prev: Array) -> Array:
        raise NotImplementedError

    def constraint(self, q: Array, qdot_prev: Array) -> tuple[Array, Array]:
        """The box as rows G qdot <= h: G (12, 6) = [I; -I], h (12,) = [upper; -lower]."""
        b = self.box(q, qdot_prev)
        return _G_BOX, np.concatenate([b[1], -b[0]])


class SpeedLimit(BoxLimit):
    """-qdot_max <= qdot <= qdot_max, qdot_max (6,) [rad/s]."""

    def __init__(self, vmax: Array) -> None:
        super().__init__()
        self.vmax = np.asarray(vmax, float)
        self._box[0], self._box[1] = -self.vmax, self.vmax

    def box(self, q: Array, qdot_prev: Array) -> Array:
        return self._box


class PositionLimit(BoxLimit):
    """k (q_min + m - q) <= qdot <= k (q_max - m - q) with gain k [1/s] and margin m [rad] (at
    most a quarter of the joint's range, so that the box is never empty); with `brake_a`
    (6,) [rad/s^2] also -sqrt(a (q - q_min - m)) <= qdot <= sqrt(a (q_max - m - q)) (0 past the
    limit), the speed from which a joint stops within the distance at a / 2."""

    def __init__(self, lower: Array, upper: Array, gain: float, margin: float, brake_a: Array | None) -> None:
        super().__init__()
        lower, upper = np.asarray(lower, float), np.asarray(upper, float)
        margin_j = np.minimum(margin, 0.25 * (upper - lower))
        self.lo, self.hi = lower + margin_j, upper - margin_j
        self.gain = gain
        self._ends = np.stack([self.lo, self.hi])
        self._sign = np.stack([-np.ones(6), np.ones(6)])
        self.brake_a = None if brake_a is None else np.asarray(brake_a, float)
        self._brake_a = None if brake_a is None else np.stack([np.asarray(brake_a, float)] * 2)
        self._brake = np.empty((2, 6))

    def box(self, q: Array, qdot_prev: Array) -> Array:
        box = self._box
        np.subtract(self._ends, q, out=box)  # the distances, signed: (q_min + m - q, q_max - m - q)
        if self._brake_a is not None:  # (-sqrt(a d_lo), sqrt(a d_hi)), d the distances (0 past the limit)
            brake = self._brake
            np.multiply(box, self._sign, out=brake)
            np.maximum(brake, 0.0, out=brake)
            brake *= self._brake_a
            np.sqrt(brake, out=brake)
            brake *= self._sign
        box *= self.gain
        if self._brake_a is not None:
            np.maximum(box[0], self._brake[0], out=box[0])
            np.minimum(box[1], self._brake[1], out=box[1])
        return box

    def along(self, q: Array) -> Array:
        """The box at each of M configurations q (M, 6) [rad]: (M, 2, 6) [rad/s], rows lower and
        upper, the same numbers as `box` at each (vectorised, for a plan; it allocates)."""
        d = np.stack([self.lo - q, self.hi - q], axis=1)  # (M, 2, 6) signed distances
        out = d * self.gain
        if self.brake_a is not None:
            brake = np.sqrt(np.maximum(d * self._sign, 0.0) * self.brake_a) * self._sign
            out[:, 0] = np.maximum(out[:, 0], brake[:, 0])
            out[:, 1] = np.minimum(out[:, 1], brake[:, 1])
        return out

    def clear_within(self, vmax: Array) -> tuple[Array, Array]:
        """(q_lo, q_hi) (6,) [rad]: while q_lo <= q <= q_hi this limit's box contains [-vmax,
        vmax] (1 % to spare for rounding), so it cannot bind."""
        d = np.asarray(vmax, float) / self.gain
        if self._brake_a is not None:
            d = np.maximum(d, np.asarray(vmax, float) ** 2 / self._brake_a[0])
        d = 1.01 * d + 1e-12
        return self.lo + d, self.hi - d


class AccelerationWindow(BoxLimit):
    """qdot_prev - da <= qdot <= qdot_prev + da, da (6,) = a_max dt [rad/s]."""

    def __init__(self, da: Array) -> None:
        super().__init__()
        self.da = np.asarray(da, float)

    def box(self, q: Array, qdot_prev: Array) -> Array:
        np.subtract(qdot_prev, self.da, out=self._box[0])
        np.add(qdot_prev, self.da, out=self._box[1])
        return self._box


class RowLimit(Protocol):
    """A limit beyond the per-joint box. It answers "what G qdot <= h do you add at this step?"
    by writing G (rows, 6) [per rad/s] and h (rows,) in place, from the joint positions q (6,)
    [rad] and the world-frame Jacobian J (6, 6) of the step."""

    rows: int
    active: int  # rows set at the last step; 0: all inactive (G = 0, h = inf), so the QP skips them

    def constraint(self, q: Array, J: Array, G: Array, h: Array) -> None: ...
