"""The QP's fast path test: does the closed-form command x (6,) [rad/s] hold the per-joint box
(solvers/qp_box.py) at this step, decided without making the box?

First by three 2-norms, each a sufficient test with 1e-9 of its bound to spare: |x| below the
smallest speed limit, |x - qdot_prev| below the smallest acceleration window, q (6,) [rad] in a
ball inside the zone where no position limit can bind (qp_limits.PositionLimit.clear_within).
Else, per joint, by one product D z <= 0 with z = [x; qdot_prev; q; 1; x |x|] (25,), one buffer
of which x and qdot_prev are views (x |x| for the braking rows):

    x <= qdot_max,  -x <= qdot_max                              (exact: fl(a - b) <= 0 iff a <= b)
    x - qdot_prev <= da,  qdot_prev - x <= da                   (da less 1e-9 of itself)
    x <= k (q_max - m - q),  -x <= k (q - q_min - m)            (1e-10 to spare)
    x |x| <= a (q_max - m - q),  -x |x| <= a (q - q_min - m)    (braking: |x| <= sqrt(a d); 1e-10)

A point that passes is inside the box exactly (the spares cover the rounding of three-term
sums); one that fails may still be inside (at an edge, or where the box collapsed onto a point,
or moving away past a limit): the caller then asks the box itself.
"""

from __future__ import annotations

from collections.abc import Callable

import mujoco
import numpy as np

from ..rotations import Array
from .qp_box import JointBox


class FastTest:
    """For the box `box` (its limits and acceleration window); `x` and `prev` are the views of
    the buffer that the test reads: the command and the previous command."""

    def __init__(self, box: JointBox) -> None:
        self._z = np.zeros(25)
        self._z[18] = 1.0
        self.x, self.prev, self._q, self._xabsx = self._z[:6], self._z[6:12], self._z[12:18], self._z[19:]
        vmax, pos = box.vmax, box.position
        da = np.minimum(box.da, 1e300) * (1.0 - 1e-9)
        k = pos.gain
        a = pos.brake_a if pos.brake_a is not None else np.zeros(6)
        spare = 1e-10 * (1.0 + float(np.abs(np.concatenate([k * pos.lo, k * pos.hi, a * pos.lo, a * pos.hi])).max()))
        I, Z0 = np.eye(6), np.zeros((6, 6))
        col = lambda c: np.asarray(c, float)[:, None]  # noqa: E731
        self._D = np.block([[I, Z0, Z0, col(-vmax), Z0], [-I, Z0, Z0, col(-vmax), Z0],
                            [I, -I, Z0, col(-da), Z0], [-I, I, Z0, col(-da), Z0],
                            [I, Z0, k * I, col(spare - k * pos.hi), Z0], [-I, Z0, -k * I, col(spare + k * pos.lo), Z0],
                            [Z0, Z0, a * I, col(spare - a * pos.hi), I], [Z0, Z0, -a * I, col(spare + a * pos.lo), -I]])
        if pos.brake_a is None:
            self._D[36:, 18] = -1.0  # no braking bound: rows that always hold
            self._D[36:, 19:] = 0.0
        self._y = np.empty(48)
        self._brake = pos.brake_a is not None
        self.v_ok = float(vmax.min()) * (1.0 - 1e-9)
        self.da_ok = float(box.da.min()) * (1.0 - 1e-9) if box.accel else np.inf
        clear_lo, clear_hi = pos.clear_within(vmax)
        self.centre = 0.5 * (clear_lo + clear_hi)
        self.radius = float(np.min(0.5 * (clear_hi - clear_lo))) * (1.0 - 1e-9)  # < 0: no ball
        self.test = self._bind()

    def _bind(self) -> Callable[[Array], bool]:
        """test(q): whether x holds the box for the joint positions q. A closure: every step.
        Four or five calls on the product's path (y[y.argmax()], not y.max(): a quarter of the
        cost; a NaN is argmax's pick and fails the test)."""
        copyto, dot, subtract, multiply, absolute, norm = (np.copyto, np.dot, np.subtract, np.multiply, np.abs,
                                                           mujoco.mju_norm)
        z, zq, zb, D, y, x, prev = self._z, self._q, self._xabsx, self._D, self._y, self.x, self.prev
        argmax = y.argmax
        d, t = np.empty(6), np.empty(6)
        v_ok, da_ok, centre, radius, brake = self.v_ok, self.da_ok, self.centre, self.radius, self._brake
        no_window = da_ok == np.inf
        centred = bool(np.all(centre == 0.0))  # symmetric limits (the UR5's): |q| itself
        ball = radius >= 0.0  # else no q is clear of every position limit (a narrow band): straight to the product

        def test(q: Array) -> bool:
            if ball and norm(x) <= v_ok and (norm(q) if centred else norm(subtract(q, centre, out=t))) <= radius and (
                    no_window or norm(subtract(x, prev, out=d)) <= da_ok):
                return True
            copyto(zq, q)
            if brake:
                absolute(x, out=t)
                multiply(t, x, out=zb)
            dot(D, z, out=y)
            return bool(y[argmax()] <= 0.0)

        return test
