"""Collision geometry, distances and contact reports (controller/collision.py)."""

from __future__ import annotations

import functools
import itertools
from pathlib import Path
from typing import Any

import mujoco
import numpy as np
import pytest

from controller import kinematics, recording, scenario, sim
from controller.errors import ScenarioError
from controller.scenario import resources
from controller.sim import arm, collision
from controller.sim.arm import Arm
from controller.summary import metrics

from .helpers import SCENE

HOME = [0.0, -np.pi / 2, np.pi / 2, -np.pi / 2, -np.pi / 2, 0.0]


OFF = (("collision.avoidance", "off"),)


@functools.cache
def _run(name: str, solver: str = "dls", overrides: tuple[tuple[str, str], ...] = ()) -> tuple[Any, Any, dict[str, Any]]:
    scn = scenario.load(name, dict(overrides), solver=solver)
    info, buf = sim.run(scn)
    return info, buf, metrics.summary(info, buf)


def _random_q(rng: np.random.Generator, n: int) -> np.ndarray:
    return rng.uniform(-np.pi, np.pi, size=(n, 6))


def test_sweep_equals_measuring_every_pair():
    """The clearance and the per-pair distances of `sweep` (closed forms, bounds, then
    mj_geomDistance for the few pairs that can matter) equal mj_geomDistance on every pair."""
    m = Arm(SCENE, obstacles=(collision.Obstacle("box", (-0.5, -0.1, 0.1), (0.2, 0.3, 0.1)),
                       collision.Obstacle("capsule", (0.3, 0.3, 0.4), (0.05, 0.2), (0.9, 0.3, 0.1, 0.0)))).model
    D = collision.Distances(m)
    q = _random_q(np.random.default_rng(1), 300)
    clearance, dist = D.sweep(q)
    for k in range(len(q)):
        ref = D.at(q[k])
        assert clearance[k] == pytest.approx(ref.min(), abs=1e-9)
        got = np.isfinite(dist[k])
        np.testing.assert_allclose(dist[k, got], ref[got], atol=1e-9)
        assert np.all(ref[~got] >= 0.0)  # a pair left out is never in contact
    assert np.isfinite(dist).mean() < 0.9  # some pairs were skipped by the bounds


def test_capsule_distance_against_sampled_points():
    """mj_geomDistance between two link capsules equals the smallest distance between points
    sampled densely on their axes minus the radii (to the sampling's resolution)."""
    arm = Arm(SCENE)
    m, d = arm.model, arm.data
    g1, g2 = m.geom("c_forearm_tube").id, m.geom("c_shoulder").id
    s = np.linspace(-1.0, 1.0, 401)
    rng = np.random.default_rng(2)
    for q in _random_q(rng, 12):
        d.qpos[:6] = q
        mujoco.mj_kinematics(m, d)
        pts = []
        for g in (g1, g2):
            z = d.geom_xmat[g].reshape(3, 3)[:, 2]
            pts.append(d.geom_xpos[g] + np.outer(s * m.geom_size[g][1], z))
        ref = np.min(np.linalg.norm(pts[0][:, None] - pts[1][None], axis=2)) - m.geom_size[g1][0] - m.geom_size[g2][0]
        got = mujoco.mj_geomDistance(m, d, g1, g2, 10.0, None)
        assert got == pytest.approx(ref, abs=1e-3)  # 401 samples over <= 0.31 m: <= 0.8 mm apart


def test_checked_pairs_are_the_pairs_mujoco_collides():
    """At random poses (many inside the floor or the arm itself), every contact MuJoCo makes is
    between a checked pair, and every checked pair at a negative distance is a MuJoCo contact."""
    arm = Arm(SCENE)
    m, d = arm.model, arm.data
    D = collision.Distances(m)
    checked = {tuple(p) for p in D.pairs.tolist()}
    seen = set()
    for q in _random_q(np.random.default_rng(3), 400):
        d.qpos[:6] = q
        mujoco.mj_forward(m, d)
        contacts = {tuple(sorted(int(g) for g in d.contact.geom[i])) for i in range(d.ncon)}
        assert contacts <= checked
        dist = D.at(q)
        inside = {tuple(p) for p, x in zip(D.pairs.tolist(), dist) if x < -1e-6}
        assert inside <= contacts
        seen |= contacts
    assert len(seen) >= 20  # the poses met most of the pairs
    names = {tuple(collision.pair_label(m, *p)) for p in D.pairs}
    assert ("c_upper_arm_shoulder", "c_flange") in names and ("floor", "c_flange") in names
    # adjacent links are never checked
    adjacent = {(m.geom_bodyid[a], m.geom_bodyid[b]) for a, b in D.pairs} & {
        (b, int(m.body_parentid[b])) for b in range(m.nbody)}
    assert not adjacent


def test_excluded_pairs_never_touch():
    """The pairs the model leaves out on purpose (excludes and bits, see ur5.xml) stay more
    than 1 cm apart over the whole joint space (10 000 random poses)."""
    m = Arm(SCENE).model
    d = mujoco.MjData(m)
    D = collision.Distances(m)
    checked = {tuple(p) for p in D.pairs.tolist()}
    coll = [g for g in range(m.ngeom) if m.geom_group[g] == collision.COLLISION_GROUP]
    left_out = [(a, b) for a, b in itertools.combinations(coll, 2)
                if (a, b) not in checked and m.geom_bodyid[a] != m.geom_bodyid[b]
                and m.body_parentid[m.geom_bodyid[b]] != m.geom_bodyid[a] and (m.geom_bodyid[a], m.geom_bodyid[b]) != (1, 2)]
    assert len(left_out) >= 5
    low = np.inf
    for q in _random_q(np.random.default_rng(4), 10_000):
        d.qpos[:6] = q
        mujoco.mj_kinematics(m, d)
        low = min(low, min(mujoco.mj_geomDistance(m, d, a, b, 1.0, None) for a, b in left_out))
    assert low > 0.01


def test_bundled_scenarios_are_unchanged_by_contacts(monkeypatch):
    """Where nothing touches, the contacts change nothing: circle with contacts disabled in the
    physics gives the same run, bit for bit."""
    _, buf, s = _run("circle")
    assert s["collisions"] == [] and s["min_clearance_m"] > 0.05
    plain = arm.scene_model

    def no_contacts(path: str, obstacles: tuple[collision.Obstacle, ...], margin: float = 0.0, step: float = 0.0,
                    band: float = 0.0) -> mujoco.MjModel:
        m = mujoco.MjModel.from_xml_path(path) if not obstacles else plain(path, obstacles, margin, step, band)
        m.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_CONTACT
        return m

    monkeypatch.setattr("controller.sim.arm.scene_model", no_contacts)
    _, ref = sim.run(scenario.load("circle"))
    assert np.array_equal(buf.state[: buf.n], ref.state[: ref.n])
    assert np.array_equal(buf.control[: buf.n], ref.control[: ref.n])


def _flange_height_above(buf: Any, top: float) -> np.ndarray:
    """The flange sphere's lowest point above z = top [m] at each step, from the recorded joint
    angles by the closed-form kinematics (tool0 frame; the sphere is 6 mm behind it, r = 32 mm)."""
    out = np.empty(buf.n)
    for k in range(buf.n):
        T = kinematics.fk(buf.q[k])
        out[k] = (T[:3, 3] + T[:3, :3] @ [0.0, 0.0, -0.006])[2] - 0.032 - top
    return out


def test_table_reach_without_avoidance_reports_the_collision():
    info, buf, s = _run("table_reach", "dls", OFF)
    assert s["completed"]
    table = [c for c in s["collisions"] if c["geoms"] == ["table", "c_flange"]]
    assert len(table) == 1 and len(s["collisions"]) == 1
    c = table[0]
    # entry: the first step where the flange sphere reaches the table top (0.2 m), from FK
    h = _flange_height_above(buf, 0.2)
    k = int(np.argmax(h < 0.0))
    assert h[k] < 0.0 and c["t_enter"] == pytest.approx(buf.t[k], abs=1e-12)
    # exit: the step after the last one inside (the arm lifts off for good; the chatter as it does,
    # contacts broken for under collision.MERGE_GAP_S, is one contact)
    last = int(np.flatnonzero(h < 0.0)[-1])
    assert c["t_exit"] is not None and c["t_exit"] == pytest.approx(buf.t[last + 1], abs=1e-12)
    assert c["min_distance_m"] == pytest.approx(h.min(), abs=1e-9) and c["min_distance_m"] < 0.0
    assert s["min_clearance_m"] == pytest.approx(c["min_distance_m"], abs=1e-12)
    # the table pushes back: the arm stops at the top (a few mm in), about 3 cm short of the target
    assert -0.005 < c["min_distance_m"] and s["pos_error_max_m"] > 0.02
    # the collision, then (issue 25) the path left: the table holds the tool 3 cm off it
    assert [w["kind"] for w in s["warnings"]] == ["collision", "off_path"] and "table and c_flange" in s["warnings"][0]["message"]
    assert s["warnings"][0]["t"] == c["t_enter"]


def test_path_into_the_floor_is_a_floor_collision(tmp_path: Path):
    text = (resources.scenarios_dir() / "circle.toml").read_text().split("[[segments]]")[0]
    f = tmp_path / "floor.toml"
    f.write_text(text + '\n[[segments]]\ntype = "line"\nby = [0.0, 0.0, -0.45]\nduration = 2.0\n')
    info, buf = sim.run(scenario.load(f))
    s = metrics.summary(info, buf)
    assert s["completed"]
    floor = [c for c in s["collisions"] if c["geoms"][0] == "floor"]
    assert floor and floor[0]["geoms"] == ["floor", "c_flange"]
    h = _flange_height_above(buf, 0.0)
    assert floor[0]["t_enter"] == pytest.approx(buf.t[int(np.argmax(h < 0.0))], abs=1e-12)
    assert s["min_clearance_m"] < 0.0


def test_self_collision_without_avoidance_is_reported():
    _, _, s = _run("self_collision", "dls", OFF)
    assert s["completed"]
    assert [c["geoms"] for c in s["collisions"]] == [["c_upper_arm_shoulder", "c_flange"]]
    assert s["min_clearance_m"] < 0.0 and s["warnings"]


def test_recording_keeps_the_clearance_and_collisions(tmp_path: Path):
    info, buf, s = _run("table_reach", "dls", OFF)
    path = recording.write(tmp_path / "t.rrd", info, buf, s)
    info2, buf2, stored = recording.read(path)
    # recorded in mm: back to m within rounding
    np.testing.assert_allclose(buf2.clearance[: buf2.n], buf.clearance[: buf.n], rtol=1e-15, atol=1e-18)
    assert info2.collisions == info.collisions and info2.obstacles == info.obstacles
    again = metrics.summary(info2, buf2)
    assert again["min_clearance_m"] == pytest.approx(s["min_clearance_m"], rel=1e-15) and stored["min_clearance_m"] == s["min_clearance_m"]
    for key in ("collisions", "warnings"):
        assert again[key] == s[key] == stored[key]
    from rerun.chunk import RrdReader

    chunks = list(RrdReader(str(path)).store().stream())
    entities = {ch.entity_path.lstrip("/") for ch in chunks}
    assert "world/obstacles/table" in entities
    assert "world/robot/wrist_3_link/c_flange" in entities  # highlighted while in contact


@pytest.mark.parametrize(("override", "field"), [
    ('[{type = "box", pos = [0, 0, 0], size = [0.1, 0.1]}]', "obstacles[0].size"),
    ('[{type = "cone", pos = [0, 0, 0], size = [0.1]}]', "obstacles[0].type"),
    ('[{type = "sphere", pos = [0, 0], size = [0.1]}]', "obstacles[0].pos"),
    ('[{type = "sphere", pos = [0, 0, 0], size = [-0.1]}]', "obstacles[0].size[0]"),
    ('[{type = "box", pos = [0, 0, 0], size = [0.1, 0.1, 0.1], quat = [0, 0, 0, 0]}]', "obstacles[0].quat"),
    ('[{type = "box", pos = [0, 0, 0], size = [0.1, 0.1, 0.1], colour = 1}]', "obstacles[0].colour"),
    ('{type = "box"}', "obstacles"),
])
def test_bad_obstacles_name_the_field(override: str, field: str):
    with pytest.raises(ScenarioError) as e:
        scenario.load("circle", {"obstacles": override})
    assert e.value.field == field


@pytest.mark.parametrize(("key", "value", "field"), [
    ("collision.avoidance", '"yes"', "collision.avoidance"),
    ("collision.detection_distance", "0.005", "collision.detection_distance"),
    ("collision.safety_distance", "-0.01", "collision.safety_distance"),
    ("collision.gain", "0", "collision.gain"),
    ("collision.margin", "0.1", "collision.margin"),
])
def test_bad_collision_options_name_the_field(key: str, value: str, field: str):
    with pytest.raises(ScenarioError) as e:
        scenario.load("circle", {key: value})
    assert e.value.field == field


def test_obstacle_quat_is_normalised():
    scn = scenario.load("circle", {"obstacles": '[{type = "box", pos = [1, 0, 0], size = [0.1, 0.1, 0.1], quat = [2, 0, 0, 0]}]'})
    assert scn.obstacles[0].quat == (1.0, 0.0, 0.0, 0.0)
