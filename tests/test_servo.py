"""The lead's terms (controller/timing/servo.py) against MuJoCo's own dynamics, and q'' against
a closed form."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from controller.scenario import resources
from controller.timing import servo

RNG_SEED = 11


@pytest.fixture(scope="module")
def model() -> mujoco.MjModel:
    return mujoco.MjModel.from_xml_path(str(resources.scene_path()))


def test_the_lead_is_the_servo_model_inverted_plus_half_the_held_change(model: mujoco.MjModel) -> None:
    """E s_dot'^2 + B s_ddot + C s_dot + R equals (M qdd + D qd + c(q, q' s_dot') + g - gravcomp)
    / kv + qdd dt / 2 with qdd = q'' s_dot'^2 + q' s_ddot, MuJoCo's full forward pass giving M
    (mj_mulM), qfrc_bias and qfrc_gravcomp at (q, q' s_dot'): another route through the
    dynamics than terms' (mj_kinematics, mj_crb, mj_rne)."""
    rng = np.random.default_rng(RNG_SEED)
    kv, damping = model.actuator_gainprm[:6, 0].copy(), model.dof_damping[:6].copy()
    srv = servo.Servo(model, kv, damping)
    n, dt = 20, 0.004
    q = rng.uniform(-2.5, 2.5, (n, 6))
    qp, qpp = rng.uniform(-2.0, 2.0, (n, 6)), rng.uniform(-20.0, 20.0, (n, 6))
    rows = servo.terms(srv, q, qp, qpp, dt)
    d = mujoco.MjData(model)
    mq = np.zeros(model.nv)
    worst = 0.0
    for i in range(n):
        sd, sdn = rng.uniform(0.05, 1.0, 2)
        sdd = (sdn - sd) / dt
        lead = rows[i].reshape(servo.ROWS, 6).T @ np.array([sdn * sdn, sdd, sd, 1.0])
        d.qpos[:6], d.qvel[:6] = q[i], qp[i] * sdn
        mujoco.mj_forward(model, d)
        qdd = qpp[i] * sdn * sdn + qp[i] * sdd
        mujoco.mj_mulM(model, d, mq, qdd)
        ref = (mq[:6] + damping * qp[i] * sd + d.qfrc_bias[:6] - d.qfrc_gravcomp[:6]) / kv + 0.5 * dt * qdd
        worst = max(worst, float(np.max(np.abs(lead - ref) / (1.0 + np.abs(ref)))))
    assert worst <= 1e-9, worst
    # the Coriolis term is really there: q' = 0 leaves the same M q'' rows but another E
    still = servo.terms(srv, q, np.zeros_like(qp), qpp, dt)
    assert np.max(np.abs(still[:, :6] - rows[:, :6])) > 1e-3


def test_second_derivative_matches_the_closed_form_within_each_fed_run() -> None:
    """q' = cos(s) (each joint scaled): np.gradient's q'' is -sin(s) to O(h^2) inside a fed run,
    and 0 where nothing is fed."""
    s = np.linspace(0.0, 2.0, 401)
    scale = np.arange(1.0, 7.0)
    qp = np.cos(s)[:, None] * scale
    fed = np.ones(len(s))
    fed[150:200] = 0.0  # samples 151..199 outside every fed interval
    fed[-1] = 0.0  # the last sample's interval leads nowhere
    got = servo.second_derivative(qp, s, fed)
    want = -np.sin(s)[:, None] * scale
    inside = np.r_[1:149, 202:399]  # interior samples of the two runs (their ends are one-sided)
    h = s[1] - s[0]
    assert np.max(np.abs(got[inside] - want[inside])) <= h * h * 6.0  # |q'''| h^2 / 6 times the scale
    assert np.all(got[151:200] == 0.0)
    ends = np.r_[0, 150, 200, 400]  # one-sided: O(h)
    assert np.max(np.abs(got[ends] - want[ends])) <= h * 6.0
