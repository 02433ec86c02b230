"""Issue 12's path timing: through the singular scenarios on the path, within the limits and
close to the physical bound; identical to clock timing where nothing needs slowing; bounded
where the path leaves the reach; s monotone with a bounded s_ddot."""

from __future__ import annotations

import functools
from typing import Any

import numpy as np
import pytest

from controller import scenario, sim
from controller.studies import plan
from controller.summary import metrics
from controller.timing import law

PATH = {"controller.timing": "path"}
SINGULAR = ("wrist_singularity", "shoulder_singularity")
SOLVERS = ("dls-sigma", "filtered", "qp")


@functools.cache
def _run(name: str, solver: str | None, timing: str = "path", extra: tuple[tuple[str, str], ...] = ()) -> tuple[Any, Any, dict[str, Any]]:
    scn = scenario.load(name, {"controller.timing": timing, **dict(extra)}, solver=solver)
    info, buf = sim.run(scn)
    return info, buf, metrics.summary(info, buf)


@functools.cache
def _bound(name: str) -> plan.PlanReport:
    return plan.report(scenario.load(name))


@pytest.mark.parametrize("solver", SOLVERS)
@pytest.mark.parametrize("name", SINGULAR)
def test_path_timing_stays_on_the_path_within_the_limits_near_the_bound(name, solver):
    info, buf, s = _run(name, solver)
    n = buf.n
    assert s["completed"], s["stop_reason"]
    # issue 25's floors were 0.25 mm and 1 mrad (the lag that left 0.46 mm); the lead (servo's
    # lag and the hold's, timing/servo.py) leaves 0.003-0.013 mm and 0.02-0.04 mrad (2026-12-22)
    assert s["path_deviation_max_m"] <= 0.05e-3
    assert s["path_rot_deviation_max_rad"] <= 0.2e-3
    vmax, amax = np.asarray(info.velocity_limit), np.asarray(info.acceleration_limit)
    assert np.all(np.abs(buf.qdot_cmd[:n]) <= vmax * (1 + 1e-12))
    assert np.all(np.abs(buf.qd[:n]) <= 1.05 * vmax)
    qdd = np.abs(np.diff(np.vstack([np.zeros(6), buf.qdot_cmd[:n]]), axis=0)) * info.control_rate_hz
    assert np.all(qdd <= amax * (1 + 1e-9))
    b = _bound(name)
    nominal, bound = b.nominal_duration_s, b.bound_duration_s
    assert bound is not None and bound > nominal + 0.1  # the scripted timing is infeasible here
    assert s["nominal_duration_s"] == pytest.approx(nominal, abs=1e-12)
    assert nominal < s["duration_s"] <= bound + 0.5 * (bound - nominal) + 0.05
    # the run really slowed down where the path asks for it, and reached the path's end
    assert buf.s_dot[:n].min() < 0.7 and buf.s[n - 1] == pytest.approx(nominal, abs=1e-12)


@pytest.mark.parametrize("name", SINGULAR)
def test_clock_timing_leaves_the_path_where_path_timing_does_not(name):
    """The comparison of the README: the same solver, clock timing misses the floors."""
    _, _, clock = _run(name, "dls-sigma", "clock")
    _, _, path = _run(name, "dls-sigma")
    assert clock["path_deviation_max_m"] > 2 * path["path_deviation_max_m"]
    assert clock["path_deviation_max_m"] > 0.5e-3 or clock["path_rot_deviation_max_rad"] > 2e-3


@pytest.mark.parametrize("name", [*SINGULAR, "boundary_reach"])
def test_s_is_monotone_with_s_dot_in_range_and_bounded_s_ddot(name):
    info, buf, _ = _run(name, "dls-sigma")
    n = buf.n
    dt = 1.0 / info.control_rate_hz
    s, sd = buf.s[:n], buf.s_dot[:n]
    assert s[0] == 0.0 and np.all(np.diff(s) >= 0.0)
    assert np.all((sd >= law.S_DOT_MIN) & (sd <= 1.0))
    assert np.all(np.abs(np.diff(sd)) <= law.S_DDOT_MAX * dt * (1 + 1e-9))
    # s advances by the new s_dot each step (until it reaches the path's end)
    np.testing.assert_allclose(np.diff(s)[:-1], sd[1:-1] * dt, rtol=0, atol=1e-12)


def test_circle_in_path_timing_is_clock_timing():
    """Nothing on circle needs slowing: s_dot = 1 throughout and every summary number equals
    clock timing's (the timing key and the controller time aside)."""
    _, buf, path = _run("circle", None)
    _, cbuf, clock = _run("circle", None, "clock")
    n = buf.n
    assert np.all(buf.s_dot[:n] == 1.0) and n == cbuf.n
    assert path["timing"] == "path" and clock["timing"] == "clock"
    for k, v in clock.items():
        if k in ("timing", *metrics.TIMING_KEYS):
            continue
        if isinstance(v, float):
            assert path[k] == pytest.approx(v, rel=0, abs=1e-9), k
        else:
            assert path[k] == v, k
    np.testing.assert_allclose(buf.qdot_cmd[:n], cbuf.qdot_cmd[:n], rtol=0, atol=1e-9)


def test_boundary_reach_ends_in_bounded_time_and_names_what_it_could_not_follow():
    info, buf, s = _run("boundary_reach", "dls")
    steps_max = law._max_steps(2 * info.nominal_duration_s, 1.0 / info.control_rate_hz)
    assert buf.n < steps_max
    assert s["completed"] and s["path_s_final_s"] == pytest.approx(info.nominal_duration_s)
    off = s["path_not_followed"]
    assert off and max(e["max_deviation_m"] for e in off) > 5e-3
    assert any("segments[0] (line)" in e["segment"] for e in off)
    assert "off the path" in metrics.table(s)
    # the planner names the same stretch as out of reach
    unreachable = _bound("boundary_reach").unreachable
    assert unreachable and unreachable[0]["segment"].startswith("segments[0] (line)")
    assert unreachable[0]["s_from"] <= max(e["s_to"] for e in off)


def test_an_exact_singularity_never_stalls_the_path():
    """The wrist line through theta5 = 0 exactly (pitch pi/2: no tilt): the joint path jumps,
    no timing follows it, and progress goes on at no less than the minimum rate."""
    extra = (("start.rpy", "[3.141592653589793, 1.5707963267948966, 1.5707963267948966]"),)
    info, buf, s = _run("wrist_singularity", "dls-sigma", "path", extra)
    n = buf.n
    assert s["completed"], s["stop_reason"]
    assert buf.s_dot[:n].min() >= law.S_DOT_MIN
    assert s["duration_s"] <= law.MAX_FACTOR * 10 * s["nominal_duration_s"]
    assert np.all(np.abs(buf.qdot_cmd[:n]) <= np.asarray(info.velocity_limit) * (1 + 1e-12))
