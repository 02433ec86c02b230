"""Issue 25's generated failures (tests/test_generated.py), kept as scenarios in tests/scenarios/
(generated_*.toml, each file says what went wrong): the fixed ones hold the invariants that
caught them; the one left open is a strict xfail with the measured figures, and its run still
says what happened (the verdicts)."""

from __future__ import annotations

import functools
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from controller import scenario, sim
from controller.solvers.base import Status
from controller.studies import plan
from controller.summary import metrics

SCENARIOS = Path(__file__).parent / "scenarios"


@functools.cache
def _run(name: str, timing: str) -> tuple[Any, Any, dict[str, Any]]:
    scn = scenario.load(SCENARIOS / f"{name}.toml", {"controller.timing": timing})
    info, buf = sim.run(scn)
    return info, buf, metrics.summary(info, buf)


def _envelope(name: str) -> float:
    """bound + 0.5 (bound - nominal) + 0.05 s, issue 25's allowed duration."""
    r = plan.report(scenario.load(SCENARIOS / f"{name}.toml"))
    assert r.bound_duration_s is not None
    return r.bound_duration_s + 0.5 * (r.bound_duration_s - r.nominal_duration_s) + 0.05


@pytest.mark.parametrize("name", ["generated_wrist_25hz", "generated_tool_twist"])
def test_fixed_generated_cases_are_within_the_envelope_and_no_further_off_than_clock_timing(name: str) -> None:
    info, _, path = _run(name, "path")
    _, _, clock = _run(name, "clock")
    assert path["completed"], path["stop_reason"]
    # was 3.4 s (wrist, envelope 2.26 s) and 1.19 s (twist, envelope 1.12 s); one control period
    # of rounding: a duration is counted in steps
    assert path["duration_s"] <= _envelope(name) + 1.0 / info.control_rate_hz
    assert path["path_deviation_max_m"] <= clock["path_deviation_max_m"] + 1e-3


def test_avoidance_at_25_hz_keeps_the_safety_distance() -> None:
    """Was 2.40 mm from the floor against 10 mm: at step 23 the floor-elbow pair was 51.9 mm
    apart, outside the 50 mm detection distance (no row), and one 40 ms step at 1 m/s took it to
    10.8 mm. Pairs are now listed, and get rows, out to d_i + max(0, v_g dt - (d_i - d_s))
    (solvers/collision_limit.py `listing_extension`): 14.1 mm, and no near-contact warning."""
    info, buf, s = _run("generated_damper_25hz", "clock")
    assert buf.clearance[: buf.n].min() >= 0.01 - 1e-3
    assert not info.collisions and "near_contact" not in {w["kind"] for w in s["warnings"]}


CLOSED_FORMS = ("inverse", "dls", "dls-manipulability", "dls-sigma", "filtered", "sdls")
ELBOW_BOX = "generated_elbow_box_ball_125hz"


def _run_with(name: str, timing: str, solver: str) -> tuple[Any, Any, dict[str, Any]]:
    scn = scenario.load(SCENARIOS / f"{name}.toml", {"controller.timing": timing, "controller.solver": solver})
    info, buf = sim.run(scn)
    return info, buf, metrics.summary(info, buf)


@pytest.mark.parametrize("solver", CLOSED_FORMS)
def test_avoidance_beside_a_tightened_elbow_limit_keeps_the_safety_distance(solver: str) -> None:
    """Was 1.71-2.02 mm against 10 mm (sdls 1.99 mm): the closed forms apply the collision rows
    before the position box, and with the elbow braking for its tightened limit the box cut the
    elbow's command after the rows held, and wrist 1 closed on the ball. Now the rows are applied
    again on the joints the box left free (closed_form.py, `_rows_past_the_box`): no near contact,
    the elbow limit kept."""
    info, buf, s = _run_with(ELBOW_BOX, "clock", solver)
    assert buf.clearance[: buf.n].min() >= 0.01 - 1e-3
    assert not info.collisions and "near_contact" not in {w["kind"] for w in s["warnings"]}
    assert s["position_limit_violation_rad"] == 0.0
    assert np.any(buf.status[: buf.n] == Status.LIMITED)  # the box bound: the case the test is about


def test_avoidance_beside_a_tightened_elbow_limit_holds_in_qp_and_in_path_timing() -> None:
    """qp has the rows and the box in one problem: 12.0 mm; path timing slows s_dot where the rows
    bind (every closed form 10.0 mm)."""
    _, buf, _ = _run_with(ELBOW_BOX, "clock", "qp")
    assert buf.clearance[: buf.n].min() >= 0.01 - 1e-3
    for solver in ("qp", "sdls", "dls"):
        _, buf, _ = _run_with(ELBOW_BOX, "path", solver)
        assert buf.clearance[: buf.n].min() >= 0.01 - 1e-3, solver


def test_path_timing_toward_a_tightened_limit_is_within_the_envelope() -> None:
    """Was 2.12 s against 1.75: the plan ran at the limit faster than the solvers' position box
    lets a joint brake; the plan now keeps that box (timing/law.py, `_position_box`): 1.44 s."""
    _, _, s = _run("generated_shoulder_limit", "path")
    assert s["duration_s"] <= _envelope("generated_shoulder_limit")


def test_path_timing_toward_a_tightened_limit_keeps_it_and_says_it_left_the_path() -> None:
    _, _, s = _run("generated_shoulder_limit", "path")
    assert s["position_limit_violation_rad"] == 0.0
    kinds = {w["kind"] for w in s["warnings"]}
    assert "position_limit_crossed" not in kinds
    assert ("off_path" in kinds) == (s["path_deviation_max_m"] > 0.01)


def test_an_acceleration_bound_circle_at_125_hz_is_within_the_envelope() -> None:
    """Was 2.39 s against 1.97 s and 15 mm off: the plan left the feedback 5 % of the acceleration
    window, too little at 8 ms steps; it now leaves gain dt / 2 more (timing/law.py,
    `accel_margin`): 1.80 s, 1.9 mm."""
    info, _, s = _run("generated_fast_circle_125hz", "path")
    _, _, clock = _run("generated_fast_circle_125hz", "clock")
    assert s["duration_s"] <= _envelope("generated_fast_circle_125hz") + 1.0 / info.control_rate_hz
    assert s["path_deviation_max_m"] <= clock["path_deviation_max_m"] + 1e-3


def test_a_path_ending_between_two_control_steps_is_within_the_envelope() -> None:
    """Was 4.72 s against an envelope of 1.94 s: at 25 Hz the grid ends half a step past the plan's
    last sample, whose s_dot is S_DOT_MIN, and path timing crawled that half step; past the last
    sample s_dot now targets 1 (timing/step.py)."""
    from controller.timing import law

    info, buf, s = _run("generated_twist_end_25hz", "path")
    _, _, clock = _run("generated_twist_end_25hz", "clock")
    assert s["duration_s"] <= _envelope("generated_twist_end_25hz") + 1.0 / info.control_rate_hz
    assert s["path_deviation_max_m"] <= clock["path_deviation_max_m"] + 1e-3
    n = buf.n
    nominal = plan.report(scenario.load(SCENARIOS / "generated_twist_end_25hz.toml")).nominal_duration_s
    assert not np.any((buf.s_dot[:n] <= law.S_DOT_MIN * (1 + 1e-9)) & (buf.s[:n] >= nominal))  # no crawl past the end


WRIST_SCALED = "generated_wrist_scaled_25hz"


@pytest.mark.parametrize("solver", ["filtered", "dls", "dls-sigma", "dls-manipulability", "sdls", "qp"])
def test_a_wrist_swing_at_25_hz_is_no_further_off_in_path_timing(solver: str) -> None:
    """Was a strict xfail (2.2-2.5 mm against clock timing's 1.1-1.2 mm): each 40 ms command was
    held at the planned speed of the step's start. The lead now holds the speed of its middle
    (timing/servo.py): 1.77-1.93 mm, qp 0.99 mm (clock 1.11-1.91, qp 1.51), 2026-12-22."""
    _, _, path = _run_with(WRIST_SCALED, "path", solver)
    _, _, clock = _run_with(WRIST_SCALED, "clock", solver)
    assert path["path_deviation_max_m"] <= clock["path_deviation_max_m"] + 1e-3


def test_a_wrist_swing_at_25_hz_keeps_its_branch_in_path_timing_and_warns_in_clock_timing() -> None:
    """Path timing stays on the start's branch, within 2.5 mm of the path (1.79 mm); clock
    timing's 1.18 mm comes with a branch change, which it reports."""
    _, _, path = _run_with(WRIST_SCALED, "path", "filtered")
    _, _, clock = _run_with(WRIST_SCALED, "clock", "filtered")
    assert path["path_deviation_max_m"] <= 2.5e-3 and "branch_change" not in {w["kind"] for w in path["warnings"]}
    assert "branch_change" in {w["kind"] for w in clock["warnings"]}


CIRCLE_BAND = "generated_circle_band_25hz"


def test_an_unreachable_circle_at_25_hz_keeps_the_elbow_within_its_range_in_path_timing() -> None:
    """Was 5.9 mrad past the limit: the lead went to the actuators beside the box. It is now cut
    to the solver's position box at q (timing/step.py): 1.74 mrad inside."""
    info, buf, _ = _run_with(CIRCLE_BAND, "path", "filtered")
    n = buf.n
    hi = np.asarray(info.joint_upper)
    assert np.max(buf.q[:n] - hi) <= 2e-3


def test_an_unreachable_circle_at_25_hz_warns_of_the_crossing_and_clock_timing_keeps_the_range() -> None:
    """A crossing in path timing would be warned of, clock timing's elbow stays within the
    tolerance, and both say they are off the path (83-88 mm: out of reach in the band)."""
    info, buf, path = _run_with(CIRCLE_BAND, "path", "filtered")
    cinfo, cbuf, clock = _run_with(CIRCLE_BAND, "clock", "filtered")
    hi = np.asarray(info.joint_upper)
    assert np.max(buf.q[:buf.n] - hi) <= 2e-3 or "position_limit_crossed" in {w["kind"] for w in path["warnings"]}
    assert np.max(cbuf.q[:cbuf.n] - hi) <= 2e-3
    assert "off_path" in {w["kind"] for w in path["warnings"]} and "off_path" in {w["kind"] for w in clock["warnings"]}


@pytest.mark.xfail(strict=True, reason="open (found on seed 26): qp in clock timing beside a ball, wrist 1 measured "
                   "at 1.065 x its speed limit (the servo's overshoot; the run warns)")
def test_qp_beside_a_ball_keeps_the_measured_speed_within_the_servos_overshoot() -> None:
    info, buf, s = _run_with("generated_qp_circle_speed", "clock", "qp")
    n = buf.n
    assert not info.collisions
    assert np.max(np.abs(buf.qd[:n]) / np.asarray(info.velocity_limit)) <= 1.05


def test_qp_beside_a_ball_warns_of_the_speed_it_measured() -> None:
    """What holds in the open case: the command within the limit, the overshoot warned of."""
    info, buf, s = _run_with("generated_qp_circle_speed", "clock", "qp")
    n = buf.n
    assert np.all(np.abs(buf.qdot_cmd[:n]) <= np.asarray(info.velocity_limit) * (1 + 1e-12))
    over = np.max(np.abs(buf.qd[:n]) / np.asarray(info.velocity_limit)) > 1.05
    assert not over or "measured_speed_over_limit" in {w["kind"] for w in s["warnings"]}


@pytest.mark.xfail(strict=True, reason="open (found on seed 26): inverse in path timing at 25 Hz takes 2.72 s against "
                   "an envelope of 2.23 s (bound 1.83 s)")
def test_inverse_at_25_hz_ends_within_the_duration_envelope() -> None:
    _, _, s = _run_with("generated_inverse_line_25hz", "path", "inverse")
    rep = plan.report(scenario.load(SCENARIOS / "generated_inverse_line_25hz.toml"))
    assert rep.bound_duration_s is not None
    bound, nominal = rep.bound_duration_s, rep.nominal_duration_s
    assert s["duration_s"] <= bound + 0.5 * (bound - nominal) + 0.05 + 1.0 / 25.0
