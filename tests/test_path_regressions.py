"""Issue 25's generated failures (tests/test_generated.py), kept as scenarios in tests/scenarios/
(generated_*.toml, each file says what went wrong): the fixed ones hold the invariants that
caught them; the two left open are strict xfails with the measured figures, and their runs
still say what happened (the verdicts)."""

from __future__ import annotations

import functools
import re
from pathlib import Path
from typing import Any

import pytest

from controller import scenario, sim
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


@pytest.mark.xfail(strict=True, reason="at 25 Hz inverse's forearm comes within 2.4 mm of the floor (10 mm kept at "
                   "500 Hz); not analysed")
def test_avoidance_at_25_hz_keeps_the_safety_distance() -> None:
    info, buf, _ = _run("generated_damper_25hz", "clock")
    assert buf.clearance[: buf.n].min() >= 0.01 - 1e-3


def test_avoidance_at_25_hz_says_how_near_it_came() -> None:
    _, buf, s = _run("generated_damper_25hz", "clock")
    (w,) = [w for w in s["warnings"] if w["kind"] == "near_contact"]
    # which arm geom comes nearest the floor depends on the wheels (MuJoCo 4.2: the forearm's
    # elbow capsule; 3.11: the upper arm's), the run being past what avoidance holds at 25 Hz;
    # the warning names the pair and the smallest clearance the buffers hold, to 3 digits
    assert re.search(r"near contact: floor and c_\w+, ", w["message"]), w["message"]
    assert f"{buf.clearance[: buf.n].min() * 1e3:.3g} mm" in w["message"]


@pytest.mark.xfail(strict=True, reason="the closed forms' position box brakes at 0.8 a_max against the plan's 0.95: 2.12 s "
                   "against an envelope of 1.75 s; not fixed")
def test_path_timing_toward_a_tightened_limit_is_within_the_envelope() -> None:
    _, _, s = _run("generated_shoulder_limit", "path")
    assert s["duration_s"] <= _envelope("generated_shoulder_limit")


def test_path_timing_toward_a_tightened_limit_keeps_it_and_says_it_left_the_path() -> None:
    _, _, s = _run("generated_shoulder_limit", "path")
    assert s["position_limit_violation_rad"] == 0.0
    kinds = {w["kind"] for w in s["warnings"]}
    assert "position_limit_crossed" not in kinds
    assert ("off_path" in kinds) == (s["path_deviation_max_m"] > 0.01)


@pytest.mark.xfail(strict=True, reason="at 125 Hz an acceleration-bound circle takes 2.39 s against an envelope of 1.97 s "
                   "(1.77 s at 500 Hz); not fixed")
def test_an_acceleration_bound_circle_at_125_hz_is_within_the_envelope() -> None:
    info, _, s = _run("generated_fast_circle_125hz", "path")
    assert s["duration_s"] <= _envelope("generated_fast_circle_125hz") + 1.0 / info.control_rate_hz


@pytest.mark.xfail(strict=True, reason="at 25 Hz the grid ends half a step past the plan's last sample (s_dot S_DOT_MIN "
                   "there): path timing crawls it, 4.72 s against an envelope of 1.94 s; not fixed")
def test_a_path_ending_between_two_control_steps_is_within_the_envelope() -> None:
    info, _, s = _run("generated_twist_end_25hz", "path")
    assert s["duration_s"] <= _envelope("generated_twist_end_25hz") + 1.0 / info.control_rate_hz


def test_a_path_ending_between_two_control_steps_crawls_only_past_its_end() -> None:
    """What the generator excuses (test_generated._end_crawl_s): the time over the envelope is
    all spent at S_DOT_MIN past the path's nominal end, and the path is followed (0.5 mm)."""
    from controller.timing import law

    info, buf, s = _run("generated_twist_end_25hz", "path")
    dt = 1.0 / info.control_rate_hz
    nominal = plan.report(scenario.load(SCENARIOS / "generated_twist_end_25hz.toml")).nominal_duration_s
    n = buf.n
    crawl = (buf.s_dot[:n] <= law.S_DOT_MIN * (1 + 1e-9)) & (buf.s[:n] >= nominal - dt)
    assert crawl.any()
    assert s["duration_s"] - crawl.sum() * dt <= _envelope("generated_twist_end_25hz") + dt
    assert s["path_deviation_max_m"] <= 0.5e-3
