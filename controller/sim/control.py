"""The resolved-rate law: commanded twist = feed-forward + pose-error feedback.

    v = v_d + K e,   e = [p_d - p;  log(R_d R^T)],   K = diag(k_p I3, k_o I3)

e is in the world frame: the orientation error is the rotation vector taking the current
orientation to the target one, the short way round. With quaternions, log(q_d conj(q)): MuJoCo's
mju_subQuat(res, a, b) solves b exp(res) = a, so with a = conj(q) and b = conj(q_d) it gives
exp(res) = q_d conj(q), the error in the world frame, in one call.
"""

from __future__ import annotations

from collections.abc import Callable

import mujoco
import numpy as np

from ..rotations import Array


class ControlLaw:
    """The law bound to the tool pose it reads: p (3,) [m] and conj(q) (4,) [w x y z], the
    conjugate of the tool orientation (world frame), views that the simulator keeps up to date
    (MjData's sensors).

    `twist(p_d, conj_quat_d, v_d)` (target position (3,), conjugate of the target orientation
    (4,), target twist (6,)) writes the error e (6,) into `out[:6]` and the commanded twist v
    (6,) into `out[6:]`, and returns the view of v; `twist_scaled(p_d, conj_quat_d, v_d, s)`
    takes the target twist as s * v_d. It runs once per control step and allocates nothing; its arrays are bound
    as closure variables, because attribute lookups per call would cost as much as the
    arithmetic.
    """

    def __init__(self, gain_position: float, gain_orientation: float, p: Array, quat_conj: Array,
                 out: Array | None = None) -> None:
        self.K = np.array([gain_position] * 3 + [gain_orientation] * 3)  # diag(K) [1/s]
        self.out = np.zeros(12) if out is None else out
        if self.out.shape != (12,):
            raise ValueError("out must have shape (12,)")
        self.e, self.v = self.out[:6], self.out[6:]
        self.twist, self.twist_scaled = self._bind(p, quat_conj)

    def _bind(self, p: Array, quat_conj: Array) -> tuple[Callable[[Array, Array, Array], Array],
                                                          Callable[[Array, Array, Array, float], Array]]:
        e, v, K = self.e, self.v, self.K
        e_p, e_r = e[:3], e[3:]
        subtract, multiply, add, add_to_scl, sub_quat = np.subtract, np.multiply, np.add, mujoco.mju_addToScl, mujoco.mju_subQuat

        def twist(p_d: Array, conj_quat_d: Array, v_d: Array) -> Array:
            subtract(p_d, p, out=e_p)
            sub_quat(e_r, quat_conj, conj_quat_d)  # conj(q_d) exp(e_r) = conj(q): exp(e_r) = q_d conj(q)
            multiply(e, K, out=v)
            add(v, v_d, out=v)
            return v

        k, add_scl = float(K[0]), mujoco.mju_addScl

        def twist_one_gain(p_d: Array, conj_quat_d: Array, v_d: Array) -> Array:
            """The same where both gains are k: v = v_d + k e, one call less a step."""
            subtract(p_d, p, out=e_p)
            sub_quat(e_r, quat_conj, conj_quat_d)
            add_scl(v, v_d, e, k)
            return v

        def twist_scaled(p_d: Array, conj_quat_d: Array, v_d: Array, scale: float) -> Array:
            """The same with the feed-forward scale * v_d (path timing: v_d per unit s_dot)."""
            subtract(p_d, p, out=e_p)
            sub_quat(e_r, quat_conj, conj_quat_d)
            multiply(e, K, out=v)
            add_to_scl(v, v_d, scale)
            return v

        return (twist_one_gain if bool(np.all(K == K[0])) else twist), twist_scaled
