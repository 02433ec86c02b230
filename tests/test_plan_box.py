"""Path timing's plan keeps the solvers' position-limit box (timing/law.py, `_position_box`):
the vectorised box (qp_limits.PositionLimit.along) against the per-step one at each sample, and
the planned joint speeds q'(s) s_dot within it along a path that runs toward a tightened limit;
the acceleration margin's formula (`accel_margin`)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from controller import scenario
from controller.sim.setup import prepare
from controller.solvers.qp_limits import BRAKE_FRACTION, PositionLimit
from controller.timing import law

SCENARIOS = Path(__file__).parent / "scenarios"
LOWER, UPPER = np.array([-2.0, -3.0, -0.5, -6.0, -1.0, -6.0]), np.array([2.0, -1.0, 0.5, 6.0, 1.0, 6.0])


@pytest.mark.parametrize("brake", [None, BRAKE_FRACTION * np.array([13.0, 6.0, 19.4, 19.4, 19.4, 19.4])])
def test_the_box_along_a_path_is_the_box_at_each_configuration(brake: np.ndarray | None) -> None:
    lim = PositionLimit(LOWER, UPPER, 20.0, 0.002, brake)
    rng = np.random.default_rng(3)
    q = rng.uniform(LOWER - 0.1, UPPER + 0.1, size=(400, 6))  # past the limits too
    along = lim.along(q)
    for k in range(len(q)):
        np.testing.assert_array_equal(along[k], lim.box(q[k], np.zeros(6)))
    assert np.any(along[:, 0] > 0) and np.any(along[:, 1] < 0)  # configurations past a limit were drawn


def test_the_planned_joint_speeds_keep_the_box_toward_a_tightened_limit() -> None:
    scn = scenario.load(SCENARIOS / "generated_shoulder_limit.toml")
    st = prepare(scn)
    plan = st.plan
    assert plan is not None and plan.profile_joints is not None and plan.profile_sd is not None
    q, qp, sd = plan.profile_joints[:, 6:], plan.profile_joints[:, :6], plan.profile_sd
    rate = qp * sd[:, None]
    a = np.asarray(st.limits.acceleration, float)
    box = law.PLAN_MARGIN * PositionLimit(st.limits.lower, st.limits.upper, 20.0, 0.002, BRAKE_FRACTION * a).along(q)
    floor = law.BOX_FLOOR * np.asarray(st.limits.velocity, float)
    lo, hi = np.minimum(box[:, 0], -floor), np.maximum(box[:, 1], floor)
    fed = plan.profile_feed > 0
    # TOPP-RA keeps the constraint at its gridpoints to its solver's tolerance; q' by central
    # differences differs from the spline's derivative by O(ds^2): 1 % of the speed limit
    tol = 0.01 * np.asarray(st.limits.velocity, float)
    assert np.all(rate[fed] <= hi[fed] + tol) and np.all(rate[fed] >= lo[fed] - tol)
    # the box binds somewhere: the shoulder lift slows for its lower limit (the test can fail)
    near = fed & (box[:, 0, 1] > -0.95 * law.PLAN_MARGIN * st.limits.velocity[1])
    assert np.any(near & (rate[:, 1] < 0.9 * box[:, 0, 1]))


def test_the_acceleration_margin_leaves_the_feedback_gain_dt_over_2() -> None:
    assert law.accel_margin(10.0, 0.002) == pytest.approx(law.PLAN_MARGIN - 0.01, abs=1e-15)
    assert law.accel_margin(10.0, 0.008) == pytest.approx(law.PLAN_MARGIN - 0.04, abs=1e-15)
    assert law.accel_margin(10.0, 0.2) == 0.5  # never below half the limits
