"""The after-run pass's shortcuts (issue 24, item 5) against brute force kept here: the collision
sweep's candidate rule (a seed pair measured first, then only the pairs whose lower bound is
below the distance known) against every checked pair measured with mj_geomDistance at every
step, on bundled runs with and without contacts and on generated ones; the orientation
deviation's one-sign certificate against both signs measured over every piece."""

from __future__ import annotations

import functools
import itertools
from typing import Any

import mujoco
import numpy as np
import pytest
from hypothesis import HealthCheck, given, reject, settings
from hypothesis import strategies as st

from controller import scenario, sim
from controller.analysis import deviation
from controller.errors import ScenarioError
from controller.rotations import exp_so3, matrix_to_quat
from controller.sim import collision, verdicts
from controller.sim.arm import Arm

from .scenario_gen import build, documents

# Closed forms (the sweep's capsules, spheres and the floor) against MuJoCo's own routines:
# both exact up to rounding of numbers ~1 m, and MuJoCo's convex solver stops at 1e-10 or so.
DIST_ATOL = 1e-9  # [m]


def _brute(m: mujoco.MjModel, q: np.ndarray) -> np.ndarray:
    """(N, P) every checked pair's distance, mj_geomDistance at every step (up to REPORT_RANGE)."""
    d = mujoco.MjData(m)
    pairs = collision.checked_pairs(m)
    out = np.empty((len(q), len(pairs)))
    for k, row in enumerate(q):
        d.qpos[:6] = row
        mujoco.mj_kinematics(m, d)
        for j, (a, b) in enumerate(pairs):
            out[k, j] = mujoco.mj_geomDistance(m, d, int(a), int(b), collision.REPORT_RANGE, None)
    return out


def _check_sweep(m: mujoco.MjModel, t: np.ndarray, q: np.ndarray, safety: float) -> tuple[int, int]:
    """The sweep's clearance, contacts and near contacts equal those of the brute force; returns
    (steps with a contact, pairs left unmeasured that the upper bounds alone would have measured)."""
    D = collision.Distances(m)
    clearance, dist = D.sweep(q)
    ref = _brute(m, q)
    labels = [collision.pair_label(m, a, b) for a, b in D.pairs]
    np.testing.assert_allclose(clearance, np.minimum(ref.min(axis=1), collision.REPORT_RANGE), rtol=0, atol=DIST_ATOL)
    got = np.isfinite(dist)
    np.testing.assert_allclose(dist[got], ref[got], rtol=0, atol=DIST_ATOL)
    assert np.all(ref[~got] >= 0.0)  # a pair left out is never in contact
    nearest = np.argmin(ref, axis=1)
    rows = np.arange(len(q))
    # the nearest pair is measured at every step (unless another is within rounding of it)
    assert np.all(got[rows, nearest] | (ref[rows, nearest] >= clearance - DIST_ATOL))
    c_fast, c_ref = collision.contacts(t, dist, labels), collision.contacts(t, ref, labels)
    assert [(c.geoms, c.t_enter, c.t_exit) for c in c_fast] == [(c.geoms, c.t_enter, c.t_exit) for c in c_ref]
    np.testing.assert_allclose([c.min_distance_m for c in c_fast], [c.min_distance_m for c in c_ref], rtol=0, atol=DIST_ATOL)
    n_fast = verdicts.near_contacts(t, clearance, dist, labels, safety)
    n_ref = verdicts.near_contacts(t, np.minimum(ref.min(axis=1), collision.REPORT_RANGE), ref, labels, safety)
    assert [(c["geoms"], c["step"]) for c in n_fast] == [(c["geoms"], c["step"]) for c in n_ref]
    # what the seed saved: pairs the old rule (lower bound below the smallest upper bound) measured
    xpos, xmat = np.empty((len(q), m.ngeom, 3)), np.empty((len(q), m.ngeom, 9))
    d = mujoco.MjData(m)
    for k, row in enumerate(q):
        d.qpos[:6] = row
        mujoco.mj_kinematics(m, d)
        xpos[k], xmat[k] = d.geom_xpos, d.geom_xmat
    lo, hi = D.bounds(xpos, np.ascontiguousarray(xmat[:, :, 2::3]))
    D._box_bounds(xpos, xmat, lo, hi)
    old_rule = ((lo <= hi.min(axis=1, keepdims=True)) | (lo < 0.0)) & D.closed
    return int((ref.min(axis=1) < 0.0).sum()), int((old_rule & ~got).sum())


def _model(scn: Any) -> mujoco.MjModel:
    """The run's model, as sim/setup.py builds it."""
    return Arm(scn.scene, obstacles=scn.obstacles, margin=scn.collision.detection_distance if scn.collision.on else 0.0).model


@functools.cache
def _run(name: str, overrides: tuple[tuple[str, str], ...] = ()) -> tuple[Any, Any, Any]:
    scn = scenario.load(name, dict(overrides), solver="dls")
    info, buf = sim.run(scn)
    return scn, info, buf


@pytest.mark.parametrize("name, overrides", [
    ("circle", ()),
    ("self_collision", (("collision.avoidance", "off"),)),
    ("table_reach", (("collision.avoidance", "off"),)),
    ("table_reach", ()),
])
def test_sweep_equals_every_pair_measured_on_bundled_runs(name: str, overrides: tuple[tuple[str, str], ...]) -> None:
    scn, info, buf = _run(name, overrides)
    n = buf.n
    contact_steps, saved = _check_sweep(_model(scn), buf.t[:n], buf.q[:n], scn.collision.safety_distance)
    assert saved > n  # the seed left out more than a pair a step that the upper bounds kept
    if dict(overrides).get("collision.avoidance") == "off":
        assert contact_steps > 0  # these runs collide: the contacts were compared


def test_sweep_equals_every_pair_measured_on_generated_runs() -> None:
    seen = {"obstacle": 0, "contact": 0}

    @settings(max_examples=12, deadline=None, derandomize=True, database=None,
              suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])
    @given(documents())
    def check(doc: dict[str, Any]) -> None:
        try:
            scn = build(doc, "clock", "dls")
        except ScenarioError as exc:
            assert "contact" in str(exc), exc
            reject()  # an obstacle drawn on the arm: the loader refuses a start in contact
        info, buf = sim.run(scn)
        n = buf.n
        contact_steps, _ = _check_sweep(_model(scn), buf.t[:n], buf.q[:n], scn.collision.safety_distance)
        seen["obstacle"] += bool(scn.obstacles)
        seen["contact"] += contact_steps > 0

    check()
    assert seen["obstacle"] > 0  # some runs had an obstacle beside the path


def _exact(x: np.ndarray, p: np.ndarray) -> np.ndarray:
    """Distance from each row of x to the polyline p over every piece (the projection clipped)."""
    a, ab = p[:-1], p[1:] - p[:-1]
    ab2 = np.maximum(np.einsum("ij,ij->i", ab, ab), 1e-300)
    t = np.clip(np.einsum("nij,ij->ni", x[:, None, :] - a, ab) / ab2, 0.0, 1.0)
    g = x[:, None, :] - (a + t[..., None] * ab)
    return np.sqrt(np.einsum("nij,nij->ni", g, g).min(axis=1))


@settings(max_examples=40, deadline=None, derandomize=True, database=None)
@given(st.floats(0.1, 5.5), st.floats(0.0, 0.5), st.integers(0, 2**31 - 1))
def test_rotation_deviation_is_the_nearer_of_both_signs(turn: float, spread: float, seed: int) -> None:
    """Paths turning by `turn` rad about one axis (past a half turn too: then the certificate
    cannot hold for every tool orientation), tools up to `spread` rad off a path sample and of
    either sign: the angle equals the one from both signs measured over every piece."""
    rng = np.random.default_rng(seed)
    axis = rng.normal(size=3)
    axis /= np.linalg.norm(axis)
    path = matrix_to_quat(exp_so3(np.linspace(0.0, turn, 300)[:, None] * axis))
    off = rng.normal(size=(200, 3)) * spread / np.sqrt(3.0)
    tool = matrix_to_quat(np.array([exp_so3(o) for o in off]) @ np.array([exp_so3(a * axis) for a in rng.uniform(0, turn, 200)]))
    tool *= rng.choice([-1.0, 1.0], (200, 1))
    got = deviation.rotation_deviation(tool, path)
    chain = path * np.cumprod(np.where(np.concatenate([[1.0], np.einsum("ni,ni->n", path[1:], path[:-1])]) < 0.0, -1.0, 1.0))[:, None]
    ref = 4.0 * np.arcsin(np.clip(np.minimum(_exact(tool, chain), _exact(-tool, chain)) / 2.0, 0.0, 1.0))
    # both exact distances to the same pieces: rounding of numbers ~1, through asin's slope
    np.testing.assert_allclose(got, ref, rtol=0, atol=1e-9)


def test_rotation_sign_certificate_takes_each_branch() -> None:
    """_side certifies +1 and -1 on a short turn (tools of both signs) and not at all for a tool
    half way round a path that turns by 1.5 turns (its chain spans both sides of q.x = 0)."""
    axis = np.array([0.0, 0.6, 0.8])
    short = matrix_to_quat(exp_so3(np.linspace(0.0, 0.5, 100)[:, None] * axis))
    tool = matrix_to_quat(exp_so3(np.array([0.2, 0.3])[:, None] * axis))
    assert list(deviation._side(np.concatenate([tool, -tool]), short)) == [1.0, 1.0, -1.0, -1.0]
    long = matrix_to_quat(exp_so3(np.linspace(0.0, 3.0 * np.pi, 900)[:, None] * axis))
    long *= np.cumprod(np.where(np.concatenate([[1.0], np.einsum("ni,ni->n", long[1:], long[:-1])]) < 0.0, -1.0, 1.0))[:, None]
    assert deviation._side(matrix_to_quat(exp_so3(np.array([1.5 * np.pi]) * axis[None])), long)[0] == 0.0


def test_reach_bounds_how_far_every_geom_point_moves() -> None:
    """Distances.reach (collision_limit.geom_reach): between two configurations, no point within rbound of a geom's centre
    (its centre, its capsule axis's ends, its box's corners, points on its bounding sphere)
    moves farther than sum_j reach[g, j] |dq_j|; a geom fixed to the world has no reach. Both
    poses from mj_kinematics; steps from 1 mrad to 0.3 rad per joint (the bound is first order
    in the angles only through the straight line's integral, so it holds at any size)."""
    m = Arm(scenario.load("table_reach").scene, obstacles=scenario.load("table_reach").obstacles).model
    D = collision.Distances(m)
    assert D.reach is not None
    fixed = m.body_weldid[m.geom_bodyid] == 0
    assert np.all(D.reach[fixed] == 0.0) and np.all(D.reach[~fixed].sum(axis=1) > 0.0)
    rng = np.random.default_rng(5)
    d = mujoco.MjData(m)
    ratios = []
    # random moves of every joint, and one joint at a time from the stretched arm (q = 0)
    moves = [(rng.uniform(-np.pi, np.pi, 6), rng.uniform(-s, s, 6)) for s in (1e-3, 3e-2, 0.3) for _ in range(60)]
    moves += [(np.zeros(6), 1e-4 * np.eye(6)[j]) for j in range(6)]
    for qa, dq in moves:
        qb = qa + dq
        pts = []
        for qq in (qa, qb):
            d.qpos[:6] = qq
            mujoco.mj_kinematics(m, d)
            R = d.geom_xmat.reshape(-1, 3, 3)
            local = np.concatenate([np.zeros((1, 3)), np.eye(3), -np.eye(3),
                                    np.array(list(itertools.product((-1.0, 1.0), repeat=3))) / np.sqrt(3.0)])
            pts.append(d.geom_xpos[:, None, :] + np.einsum("gij,kj->gki", R, local) * D.rbound[:, None, None])
        moved = np.linalg.norm(pts[1] - pts[0], axis=2).max(axis=1)  # (ngeom,)
        bound = D.reach @ np.abs(qb - qa)
        assert np.all(moved <= bound + 1e-12), (qa, dq, np.max(moved - bound))
        ratios.append((moved[bound > 0.0] / bound[bound > 0.0]).max())
    # tight where it can be: a single joint turning the stretched arm moves some point by its bound
    assert max(ratios) > 0.95


@pytest.mark.parametrize("name", ["circle", "wrist_singularity", "table_reach", "self_collision", "tool_frame"])
def test_sweep_with_motion_pruning_equals_the_sweep_without(name: str) -> None:
    """Distances.needed leaves pairs out (their bounds uncomputed) only where they cannot be a
    candidate: the sweep with it gives the same clearance and measures the same pairs, to the
    bit, as the sweep that bounds every pair at every step (reach None)."""
    scn, info, buf = _run(name)
    m, q = _model(scn), buf.q[:buf.n]
    fast, full = collision.Distances(m), collision.Distances(m)
    full.reach = None
    (c1, d1), (c2, d2) = fast.sweep(q), full.sweep(q)
    np.testing.assert_array_equal(c1, c2)
    np.testing.assert_array_equal(d1, d2)  # NaN where not measured, in both
    d = mujoco.MjData(m)
    xpos, xmat = np.empty((len(q), m.ngeom, 3)), np.empty((len(q), m.ngeom, 9))
    for k, row in enumerate(q):
        d.qpos[:6] = row
        mujoco.mj_kinematics(m, d)
        xpos[k], xmat[k] = d.geom_xpos, d.geom_xmat
    kept = fast.needed(q, xpos, np.ascontiguousarray(xmat[:, :, 2::3]), xmat)
    assert len(kept) < len(fast.pairs)  # some pairs were left out


@pytest.mark.parametrize("speed", [1e-3, 1e-2, 0.1, 1.0])
def test_motion_pruning_on_random_walks_equals_the_sweep_without(speed: float) -> None:
    """Joint-space random walks of `speed` rad a step per joint (slow: pairs pruned; fast: the
    motion bound keeps every pair), the table_reach scene (a box, the base, the floor): the
    pruned sweep equals the full one to the bit."""
    scn = scenario.load("table_reach")
    m = _model(scn)
    rng = np.random.default_rng(int(speed * 1e3))
    q = np.cumsum(rng.uniform(-speed, speed, (400, 6)), axis=0) + _run("table_reach")[2].q[0]
    fast, full = collision.Distances(m), collision.Distances(m)
    full.reach = None
    (c1, d1), (c2, d2) = fast.sweep(q), full.sweep(q)
    np.testing.assert_array_equal(c1, c2)
    np.testing.assert_array_equal(d1, d2)
