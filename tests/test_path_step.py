"""Path timing's per-step work (controller/timing/step.py): s_dot within its range and rate on
random inputs, and the arrays it binds checked."""

from __future__ import annotations

import numpy as np
import pytest

from controller.timing import law
from controller.timing import step as path_step

RNG_SEED = 7


def _no_twist(p_d: np.ndarray, conj_q_d: np.ndarray, v_d: np.ndarray, scale: float) -> np.ndarray:
    """The control law's place: the test drives e itself."""
    return v_d


def _plan(rng: np.random.Generator, n: int = 200) -> law.Plan:
    """A random plan: table rows, slopes, a planned s_dot in [S_DOT_MIN, 1] (1 over a stretch),
    fed forward on about two thirds of the grid."""
    table = rng.normal(size=(n, law.WIDTH))
    slope = np.zeros_like(table)
    slope[:-1] = np.diff(table, axis=0)
    sd = rng.uniform(law.S_DOT_MIN, 1.0, n)
    sd[50:80] = 1.0
    feed = (rng.uniform(size=n) < 0.66).astype(float)
    return law.Plan(table, slope, sd, feed, False, float(n) * 0.002, int(1.0 / law.S_DOT_MIN) * n + 10, 0.002)  # s_dot >= S_DOT_MIN: the end in time


def _bound(plan: law.Plan, amax: np.ndarray | None) -> tuple[path_step.PathStep, dict[str, np.ndarray]]:
    arrays = {"q": np.zeros(6), "e": np.zeros(6), "qdot": np.zeros(6)}
    step = path_step.PathStep(plan, np.full(6, np.pi), amax, 10.0, plan.dt, twist=_no_twist, **arrays)
    return step, arrays


def test_s_dot_stays_in_range_and_changes_by_at_most_s_ddot_max_dt():
    rng = np.random.default_rng(RNG_SEED + 1)
    plan = _plan(rng)
    step, arrays = _bound(plan, np.full(6, 10.0))
    done, n = False, 0
    while not done and n < plan.max_steps:
        arrays["e"][...] = rng.normal(size=6) * 2e-3
        arrays["qdot"][...] = rng.normal(size=6) * 5.0
        step.reference()
        done = step.finish()
        n += 1
    assert done
    sd = np.asarray(step.sd_log[:n])
    assert np.all(sd >= law.S_DOT_MIN) and np.all(sd <= 1.0)
    assert np.max(np.abs(np.diff(sd))) <= law.S_DDOT_MAX * plan.dt * (1 + 1e-12)
    assert np.all(np.diff(np.asarray(step.u_log[:n])) > 0) and step.u_log[n - 1] == len(plan.table) - 1


def test_arrays_the_step_cannot_bind_are_refused():
    plan = _plan(np.random.default_rng(0))
    with pytest.raises(ValueError, match="q must be a C-contiguous float64 array"):
        path_step.PathStep(plan, np.full(6, np.pi), None, 10.0, plan.dt, q=np.zeros((2, 6)).T[0], e=np.zeros(6),
                           qdot=np.zeros(6), twist=_no_twist)


class _Rows:
    """The solver's collision rows as the step sees them: only their `active` count."""

    active = 0


def test_the_lead_is_withheld_where_a_position_limit_or_a_collision_pair_holds_the_command():
    """wrist_singularity's plan with the servo: past its start the lead is nonzero where fed; it
    is exactly zero in a step whose status is LIMITED, SLOWED or RELAXED and in one where a
    collision pair is active, and back in the next free step."""
    from controller import scenario
    from controller.sim.control import ControlLaw
    from controller.sim.setup import prepare
    from controller.solvers.base import Status

    st = prepare(scenario.load("wrist_singularity", {"controller.timing": "path"}, solver="dls"))
    m = st.arm.model
    law_ = ControlLaw(10.0, 10.0, np.zeros(3), np.array([1.0, 0.0, 0.0, 0.0]))
    rows = _Rows()
    step = path_step.PathStep(st.plan, st.limits.velocity, st.limits.acceleration, 10.0, st.dt, q=np.zeros(6),
                              e=law_.e, qdot=np.zeros(6), twist=law_.twist_scaled, rows=rows,
                              servo=path_step.Servo(m, m.actuator_gainprm[:6, 0].copy(), m.dof_damping[:6].copy()))
    seen = {"free": 0, "held": 0}
    for k in range(2000):
        prior = step.reference()
        rows.active = 1 if k % 7 == 3 else 0
        status = (Status.LIMITED, Status.SLOWED, Status.RELAXED)[k % 3] if k % 5 == 1 else Status.OK
        step.finish(int(status))
        if prior is None or k < 50:
            continue
        if rows.active or status != Status.OK:
            assert np.all(step.lead == 0.0), (k, status, rows.active)
            seen["held"] += 1
        elif np.any(step.lead != 0.0):
            seen["free"] += 1
    assert seen["held"] > 100 and seen["free"] > 1000, seen
