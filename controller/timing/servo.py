"""The lead: what the actuators get on top of the command so that the arm moves as planned
over each control step, from the velocity servo's model and the command's hold.

Two lags, each a fraction of the planned acceleration qdd = q''(s) s_dot^2 + q'(s) s_ddot:
- the servo's. The actuators are velocity servos, M(q) qdd + c(q, qd) = kv (ctrl - qd) - D qd
  + r(q) (r = gravcomp - gravity, 0 when the model's gravity compensation is complete; c the
  Coriolis and centrifugal forces; D the joints' damping): sent ctrl = qd, a servo accelerates
  only once it trails, by M qdd / kv (1-7 ms of the motion on the UR5);
- the hold's. A command is held for the control period dt while the plan moves on: held at the
  planned speed of the step's start it moves the arm less than planned, by qdd dt^2 / 2 per
  step; held at the planned speed of the step's middle, qd + qdd dt / 2, it moves it as planned
  (the midpoint rule).
So the actuators get ctrl = qdot + lead, with

    lead = (M qdd + D qd + c(q, qd) - r(q)) / kv + qdd dt / 2
         = E(s) s_dot'^2 + B(s) s_ddot + C(s) s_dot + R(s),
    E = (M q'' + c(q, q')) / kv + q'' dt / 2,  B = M q' / kv + q' dt / 2,  C = D q' / kv,  R = -r / kv,

c being quadratic in qd. s_dot' is the next step's and s_ddot = (s_dot' - s_dot) / dt: over the
step the planned velocity goes from q'(s) s_dot to about q'(s) s_dot + (q'' s_dot'^2 + q' s_ddot) dt.
The four rows depend only on the path: computed once at the joint path's samples (`terms`),
interpolated by the step with the path, and applied in one matrix-vector product. They are
evaluated at the plan's q(s), q'(s), not the measured state: the lead is a planned quantity (a
computed-torque feed-forward), and the two differ by the tracking error.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from ..rotations import Array

ROWS = 4  # E, B, C, R: the lead's terms per unit s_dot'^2, s_ddot [1/s], s_dot, 1


@dataclass(frozen=True)
class Servo:
    """The velocity servos of the arm's six actuators: `m` the MjModel (its joints 0-5 the
    arm's), kv (6,) [N m s/rad] the servos' gains, damping (6,) [N m s/rad] the joints' own."""

    m: mujoco.MjModel
    kv: Array
    damping: Array


def second_derivative(qp: Array, s: Array, fed: Array) -> Array:
    """q''(s) (M, 6) from q' (M, 6) at samples s (M,) [s], by np.gradient over each run of
    samples joined by fed intervals (`fed` (M,), 1 where the interval to the next sample is
    fed); 0 elsewhere (q' there is not the path's)."""
    out = np.zeros_like(qp)
    f = np.asarray(fed) > 0
    edges = np.flatnonzero(np.diff(np.concatenate([[False], f, [False]]).astype(np.int8)))
    for a, b in zip(edges[::2], edges[1::2]):  # fed intervals a..b-1: samples a..b
        out[a:b + 1] = np.gradient(qp[a:b + 1], s[a:b + 1], axis=0, edge_order=1)
    return out


def terms(servo: Servo, q: Array, qp: Array, qpp: Array, hold: float) -> Array:
    """The lead's rows (M, ROWS * 6) = [E | B | C | R] at the joint path's samples: q (M, 6)
    [rad], q' (M, 6) [rad/s of s] and q'' (M, 6), for commands held `hold` [s] (the control
    period); [rad/s] per unit of their factors (module docstring). On a scratch MjData: the
    run's is not touched."""
    m = servo.m
    d = mujoco.MjData(m)
    kv_inv = 1.0 / np.asarray(servo.kv, float)
    damp = np.asarray(servo.damping, float)
    nv = m.nv
    out = np.zeros((len(q), ROWS * 6))
    a, mq, g, cg = np.zeros(nv), np.zeros(nv), np.zeros(nv), np.zeros(nv)
    for i in range(len(q)):
        d.qpos[:6], d.qvel[:] = q[i], 0.0
        mujoco.mj_kinematics(m, d)
        mujoco.mj_comPos(m, d)
        mujoco.mj_crb(m, d)  # M(q) into qM
        mujoco.mj_comVel(m, d)
        mujoco.mj_rne(m, d, 0, g)  # gravity alone (qd = 0)
        mujoco.mj_passive(m, d)  # the gravcomp forces, qfrc_gravcomp
        r = d.qfrc_gravcomp[:6] - g[:6]
        d.qvel[:6] = qp[i]
        mujoco.mj_comVel(m, d)
        mujoco.mj_rne(m, d, 0, cg)  # c(q, q') + gravity
        a[:6] = qpp[i]
        mujoco.mj_mulM(m, d, mq, a)
        out[i, 0:6] = (mq[:6] + cg[:6] - g[:6]) * kv_inv + 0.5 * hold * qpp[i]
        a[:6] = qp[i]
        mujoco.mj_mulM(m, d, mq, a)
        out[i, 6:12] = mq[:6] * kv_inv + 0.5 * hold * qp[i]
        out[i, 12:18] = damp * qp[i] * kv_inv
        out[i, 18:24] = -r * kv_inv
    return out
