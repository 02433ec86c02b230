"""Hypothesis strategies for whole scenarios (issue 25): short reachable paths through singular
regions (lines past the wrist and shoulder singularities, tool rotations and spins, twists,
circles), tightened position limits about the start, obstacles near the path with avoidance on
or off, and control rates down to 25 Hz. Each draw is a scenario document (what a TOML file
parses to) for `scenario.parse`; `build` gives the Scenario in a timing and with a solver.

The starts are the bundled singular scenarios' (their joint angles, by closed-form IK, so that
limits can be tightened about them) and UR's home pose.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from hypothesis import strategies as st

from controller import kinematics, scenario
from controller.rotations import rpy_to_matrix
from controller.scenario import fields
from controller.sim.config import Scenario

PI = math.pi


def _ik(position: list[float], rpy: list[float], branch: kinematics.Branch) -> list[float]:
    T = np.eye(4)
    T[:3, :3] = rpy_to_matrix(np.asarray(rpy))
    T[:3, 3] = position
    q = kinematics.ik(T, branch, q_ref=np.zeros(6))
    assert q is not None
    return [float(x) for x in q]


def wrist_start(tilt: float) -> list[float]:
    """wrist_singularity's start with theta5 about `tilt` [rad] from 0."""
    return _ik([-0.4869, -0.34145, 0.514159], [PI, PI / 2 - tilt, PI / 2], kinematics.Branch("left", "up", "flip"))


def shoulder_start(dy: float) -> list[float]:
    """shoulder_singularity's start moved by dy [m] (its line passes the base axis at dy from
    the shoulder singularity's offset)."""
    return _ik([-0.3, -0.10965 + dy, 0.45], [PI, 0.0, PI / 2], kinematics.Branch("left", "up", "noflip"))


HOME = [0.0, -PI / 2, PI / 2, -PI / 2, -PI / 2, 0.0]
HOLD = {"type": "hold", "duration": 0.1}


KINDS = ("wrist_line", "shoulder_line", "spin", "tool_twist", "circle", "tilt")


@st.composite
def paths(draw: Any, kinds: tuple[str, ...] = KINDS) -> tuple[list[float], dict[str, Any], list[float]]:
    """(start q, the moving segment, a point near its middle [m] as an offset from the start's
    tool position), the segment of one of `kinds` (KINDS)."""
    kind = draw(st.sampled_from(kinds))
    dur = draw(st.sampled_from([0.6, 1.0, 1.5]))
    if kind == "wrist_line":
        q0 = wrist_start(draw(st.sampled_from([0.005, 0.02, 0.08])))
        d = draw(st.sampled_from([0.1, 0.2, 0.3]))
        return q0, {"type": "line", "by": [0.0, d, 0.0], "duration": dur, "profile": "quintic"}, [0.0, d / 2, 0.0]
    if kind == "shoulder_line":
        q0 = shoulder_start(draw(st.sampled_from([-0.003, 0.0005, 0.01])))
        return q0, {"type": "line", "by": [0.4, 0.0, 0.0], "duration": dur, "profile": "quintic"}, [0.2, 0.0, 0.0]
    if kind == "spin":
        angle = draw(st.sampled_from([PI, 2 * PI, 3 * PI]))
        return HOME, {"type": "rotate", "axis": [0.0, 0.0, 1.0], "angle": angle, "frame": "tool", "duration": 2 * dur,
                      "profile": "trapezoidal"}, [0.0, 0.0, 0.0]
    if kind == "tool_twist":
        q0 = wrist_start(0.02)
        w = draw(st.sampled_from([1.0, 2.0]))
        return q0, {"type": "twist", "frame": "tool", "linear": [0.0, 0.0, 0.05], "angular": [0.0, 0.0, w],
                    "duration": dur}, [0.0, 0.0, 0.0]
    if kind == "tilt":
        q0 = wrist_start(0.05)
        return q0, {"type": "rotate", "axis": [0.0, 1.0, 0.0], "angle": draw(st.sampled_from([0.1, -0.1, 0.3])),
                    "frame": "tool", "duration": dur, "profile": "quintic"}, [0.0, 0.0, 0.0]
    r = draw(st.sampled_from([0.05, 0.1]))
    return HOME, {"type": "circle", "center_offset": [r, 0.0, 0.0], "angle": 2 * PI, "duration": 2 * dur,
                  "profile": "quintic"}, [r, 0.0, 0.0]


@st.composite
def documents(draw: Any, kinds: tuple[str, ...] = KINDS) -> dict[str, Any]:
    """A scenario document: a path of one of `kinds`, maybe tightened limits, maybe an obstacle,
    a control rate."""
    q0, seg, mid = draw(paths(kinds))
    doc: dict[str, Any] = {"name": "generated", "start": {"q": q0}, "segments": [HOLD, seg, HOLD],
                           "controller": {"control_rate_hz": draw(st.sampled_from([500.0, 125.0, 25.0]))}}
    if draw(st.booleans()):  # one joint's range tightened about its start
        j = draw(st.integers(0, 5))
        below, above = draw(st.sampled_from([0.3, 1.0])), draw(st.sampled_from([0.3, 1.0, 4.0]))
        lo, hi = [-2 * PI] * 6, [2 * PI] * 6
        lo[j], hi[j] = max(-2 * PI, q0[j] - below), min(2 * PI, q0[j] + above)
        doc["limits"] = {"position_lower": lo, "position_upper": hi}
    if draw(st.booleans()):  # a sphere beside the path's middle (across the path's direction)
        T = kinematics.fk(np.asarray(q0))
        along = np.asarray(seg.get("by", [0.0, 0.0, 0.0]), float)
        sides = [x for x in ([0.0, 0.0, 1.0], [0.0, 0.0, -1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]) if abs(np.dot(x, along)) < 1e-9]
        side = draw(st.sampled_from(sides))
        gap, radius = draw(st.sampled_from([0.06, 0.1])), 0.03
        pos = T[:3, 3] + np.asarray(mid) + (gap + radius) * np.asarray(side)
        doc["obstacles"] = [{"name": "ball", "type": "sphere", "pos": [float(x) for x in pos], "size": [radius]}]
        doc["collision"] = {"avoidance": draw(st.sampled_from(["on", "off"]))}
    return doc


def build(doc: dict[str, Any], timing: str, solver: str) -> Scenario:
    d = {**doc, "controller": {**doc["controller"], "timing": timing, "solver": solver}}
    return scenario.parse(d, fields.Source("generated.toml", ""))
