"""Issue 25's invariants over generated scenarios (tests/scenario_gen.py), at every control rate
the generator draws (500, 125, 25 Hz), a fixed sequence of draws (hypothesis' seed SEED):

- the limits hold at the actuators (position limits within the tolerance, speeds within the
  servo's overshoot), in both timings and for every solver;
- with avoidance on the clearance stays within 1 mm of the safety distance;
- where the path is within reach and limits (the plan has a bound) and nothing blocks it, path
  timing is never more than 1 mm further off the path than clock timing, and its duration is
  within bound + 0.5 (bound - nominal) + 0.05 s;
- a run further off its path than the tolerance always warns; a contact always warns;
- `rrc plan` never raises.

Runs: one test per path family (scenario_gen.KINDS, 6), EXAMPLES = 40 scenarios each, one
solver per scenario (cycled by the draw's hash: at least 5 of the 7 in every family), both timings: 6 x 40 x 1 x 2 =
480 runs, and 240 plans. The families are separate tests so that pytest-xdist spreads them.

Where a known failure remains, the check is narrowed to exactly that failure's condition, the
excluded branch is counted and what still holds there is asserted (see KNOWN). The one left is
physics: with avoidance off a contact pushes a joint past its limit, and the run warns. A
failure found here becomes a scenario in tests/scenarios/generated_*.toml with its test in
tests/test_path_regressions.py (the 25 Hz wrist swing, once excluded here, is fixed: its
scenario and test stay)."""

from __future__ import annotations

import collections
import json
import zlib
from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, Phase, given, reject, seed, settings

from controller import sim, solvers
from controller.errors import ScenarioError
from controller.sim.config import ChecksConfig
from controller.studies import plan
from controller.summary import metrics

from .scenario_gen import KINDS, build, documents

EXAMPLES = 40  # scenarios per family
SEED = 25  # hypothesis' seed for every family (issue 25)
SPEED_RTOL = 0.05  # the servo overshoots a speed limit by a few per cent (warnings.BOUNDS)
LIMIT_TOL = ChecksConfig().limit_tolerance  # [rad] the solvers keep 0.002 rad inside a position limit
CLEARANCE_TOL = 1e-3  # [m] below the safety distance, with avoidance on
DEV_TOL = 1e-3  # [m] path timing's deviation beyond clock timing's

# The known failures, each excluded only where its own condition holds (KNOWN: counter key ->
# where it is kept). The excluded branch asserts what still holds there.
KNOWN = {
    # avoidance off and the arm meets the obstacle: the contact pushes the joints, past a
    # position limit too; the limits are checked up to the first contact, after it the run
    # must warn of the crossing
    "limit_after_contact": "the contact itself (no scenario: physics, warned of)",
}


def _first_contact(buf: Any) -> int:
    """The first step [-] at which two geoms touch (clearance <= 0), n if none."""
    c = buf.clearance[: buf.n]
    hits = np.flatnonzero(c <= 0.0)
    return int(hits[0]) if hits.size else buf.n


def _check_run(info: Any, buf: Any, s: dict[str, Any], scn: Any, seen: collections.Counter[str], doc: str) -> None:
    """One run's invariants; `doc` (the scenario document, JSON) names it in a failure."""
    n = buf.n
    where = f"{info.timing} timing, {info.solver}: {doc}"
    lo, hi, vmax = (np.asarray(x, float) for x in (info.joint_lower, info.joint_upper, info.velocity_limit))
    q = buf.q[:n]
    kinds = {w["kind"] for w in s["warnings"]}
    seen[f"rate_{scn.controller.control_rate_hz:g}"] += 1
    if info.collisions:  # a contact (avoidance off) throws the arm: warned of as a collision
        seen["collision"] += 1
        assert "collision" in kinds, where
    else:
        assert np.all(np.abs(buf.qd[:n]) <= vmax * (1 + SPEED_RTOL)), where
    if s["path_deviation_max_m"] > ChecksConfig().path_tolerance:
        seen["off_path"] += 1
        assert "off_path" in kinds, where
    # the position limits: up to the first contact always; after it only warned of
    k = _first_contact(buf)
    over = np.maximum(lo - q, q - hi).max(axis=1)  # (n,) [rad] the worst joint's excess
    assert over[:k].max(initial=-np.inf) <= LIMIT_TOL, (where, over[:k].max(), int(np.argmax(over[:k])))
    if k < n and over[k:].max() > LIMIT_TOL:
        seen["limit_after_contact"] += 1
        assert "position_limit_crossed" in kinds, where
    if scn.collision.on:
        seen["avoidance"] += 1
        # at every rate (pairs are listed further out by what one step can close) and beside a
        # tightened limit (the closed forms hold the rows on the joints the position box left free)
        clear, ds = float(buf.clearance[:n].min()), scn.collision.safety_distance
        assert clear >= ds - CLEARANCE_TOL, (where, clear)


def _solver(doc: dict[str, Any]) -> str:
    """The scenario's solver, cycled over the draws by a hash of the document (deterministic in
    the draw, so that hypothesis replays a failure with the same solver)."""
    names = solvers.names()
    return names[zlib.crc32(json.dumps(doc, sort_keys=True).encode()) % len(names)]


def _check_family(kind: str) -> collections.Counter[str]:
    seen: collections.Counter[str] = collections.Counter()

    @seed(SEED)  # the CI seed: the draws depend on it and the strategies only (not on this code)
    # no shrinking: a failure is reported as drawn (the scenario document in the message)
    @settings(max_examples=EXAMPLES, deadline=None, database=None, phases=(Phase.explicit, Phase.generate),
              suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large, HealthCheck.filter_too_much])
    @given(documents((kind,)))
    def check(doc: dict[str, Any]) -> None:
        solver = _solver(doc)
        where = json.dumps(doc) + f" solver {solver}"
        runs = {}
        for timing in ("clock", "path"):
            try:
                scn = build(doc, timing, solver)
            except ScenarioError as exc:
                assert "contact" in str(exc), exc
                reject()  # an obstacle drawn on the arm: the loader refuses a start in contact
            info, buf = sim.run(scn)
            if buf.clearance[0] < scn.collision.safety_distance:
                reject()  # an obstacle drawn beside the arm, nearer than the safety distance at the start
            s = metrics.summary(info, buf)
            _check_run(info, buf, s, scn, seen, json.dumps(doc))
            runs[timing] = (info, buf, s)
        scn = build(doc, "path", solver)
        rep = plan.report(scn)  # never raises
        seen["planned"] += 1
        seen[f"solver_{solver}"] += 1
        clock, path = runs["clock"][2], runs["path"][2]
        rate = scn.controller.control_rate_hz
        dt = 1.0 / rate
        # avoidance holding the arm off the path (its rows set), or a contact: the path is not
        # followable there, which the plan (it knows no obstacles) cannot say
        blocked = (scn.collision.on and min(runs[t][1].clearance[:runs[t][1].n].min()
                                            for t in runs) < scn.collision.detection_distance) \
            or any(runs[t][0].collisions for t in runs)  # or (avoidance off) the arm met the obstacle
        if rep.bound_duration_s is None:
            seen["no_bound"] += 1
            assert rep.not_followable or rep.not_timed
            return
        if blocked:
            seen["blocked"] += 1
            return
        seen["bound"] += 1
        nominal, bound = rep.nominal_duration_s, rep.bound_duration_s
        if bound > nominal + 1e-6:
            seen["slowed"] += 1
        dev, dev_clock = path["path_deviation_max_m"], clock["path_deviation_max_m"]
        assert dev <= dev_clock + DEV_TOL, (where, dev, dev_clock)
        envelope = bound + 0.5 * (bound - nominal) + 0.05 + dt  # plus one period: a duration counts whole steps
        duration = path["duration_s"]
        assert duration <= envelope, (where, duration, envelope)

    check()
    return seen


# per family, the branches that run on this seed (each of them must: none goes vacuous). The
# KNOWN exclusion is counted, not required: whether a draw meets it depends on the MuJoCo
# version (on .ci/oldest's 3.11 none does); its branch asserts what still holds.
BRANCHES = {
    "wrist_line": ("bound", "slowed", "avoidance", "blocked", "rate_25", "rate_125", "rate_500"),
    "shoulder_line": ("bound", "avoidance", "blocked", "rate_25", "rate_125", "rate_500"),
    "spin": ("bound", "slowed", "no_bound", "off_path", "avoidance", "rate_25", "rate_125", "rate_500"),
    "tool_twist": ("bound", "slowed", "avoidance", "blocked", "rate_25", "rate_125", "rate_500"),
    "circle": ("bound", "slowed", "avoidance", "blocked", "collision", "off_path", "rate_25", "rate_125", "rate_500"),
    "tilt": ("bound", "avoidance", "blocked", "no_bound", "off_path", "rate_25", "rate_125", "rate_500"),
}


@pytest.mark.parametrize("kind", KINDS)
def test_generated_scenarios_keep_every_invariant(kind: str) -> None:
    seen = _check_family(kind)
    assert seen["planned"] >= EXAMPLES, seen  # every draw ran (hypothesis stops when no distinct one is left)
    for key in BRANCHES[kind]:
        assert seen[key] > 0, (kind, key, seen)
    # the solver cycles by the draw's hash: most of the seven run in every family
    assert sum(seen[f"solver_{x}"] > 0 for x in solvers.names()) >= 5, (kind, seen)
    print(kind, dict(sorted(seen.items())))
