"""The velocity-damper rows of solvers/collision_limit.py, one control step at a time (fast: no
run), against references computed here: every checked pair measured with mj_geomDistance (the
pairs within the detection distance, nearest first), the rows' G against central differences of
that distance over the joint angles, h against the damper's formula with the [collision] table
of a scenario, and slow_approach against the projections its docstring defines."""

from __future__ import annotations

import functools
import math
import re
from collections.abc import Iterator
from typing import Any

import mujoco
import numpy as np
import pytest

from controller import scenario
from controller.sim import collision
from controller.sim.arm import Arm
from controller.solvers.collision_limit import MAX_PAIRS, CollisionLimit, geom_speeds, listing_extension, slow_approach

from .helpers import HOME, SCENE

# The self_collision scenario's fold (HOME to its target), 95 % of the way: 16 contacts listed, of
# 14 pairs, two of them twice (floor / wrist 2, shoulder / forearm wrist housing), the flange 12 mm
# inside the upper arm, pairs of two moving links and of a link and the floor or the base.
FOLD = HOME + 0.95 * (np.array([0.0, -np.pi / 2, 2.8, -1.05, -np.pi / 2, 0.0]) - HOME)
FEW = HOME + 0.8 * (np.array([0.0, -np.pi / 2, 2.8, -1.05, -np.pi / 2, 0.0]) - HOME)  # 3 pairs, 4 contacts
FLANGE = np.array([-0.4869, -0.10915, 0.437859])  # c_flange's centre at HOME [m] (radius 32 mm)
# Distances involving a cylinder have no closed form in MuJoCo: its convex solver iterates to
# opt.ccd_tolerance (1e-6 by default), and the witness points, hence a row's normal, are as
# accurate as that and no better (at the fold, row 7, a cylinder and a capsule: G 1.4e-6 to
# 1.7e-6 m/rad off the gradient on an AMD EPYC whatever the difference step, less on another
# CPU). The rows' formula is under test here, not MuJoCo's solver: `exact` asks the models for
# every distance to 1e-12 (MuJoCo 4 resolves them to ~4e-14 m then; 3.11 to ~1e-11 only).
CCD_TOLERANCE = 1e-12  # [m]
# The reference gradient is a central difference with step h, whose error is its truncation
# h^2 |d3| / 6 plus the distance's own error over h, noise / h. d3, the distance's third
# derivative along a joint, is of order L^3 / rho^2 for a distance between curved surfaces whose
# centres of curvature are rho apart, moved by a joint with lever L: L <= 1 m (the arm's reach),
# rho >= 2 cm (two of the 1 cm obstacle spheres, the smallest geoms), so |d3| <= D3 = 2500 m/rad^3
# (520 measured for the pair 1.9e-9 m apart in test_a_pair_touching_has_no_direction). The noise
# is measured (`distance_noise`), h chosen to minimise the sum: h = (3 noise / D3)^(1/3), within
# [1e-5, 1e-3] rad.
D3 = 2500.0  # [m/rad^3]
NOISE_FLOOR = 1e-15  # [m] rounding of a distance between points ~1 m from the origin (5 eps x 1 m)


def exact(arm: Arm) -> Arm:
    """`arm` with its model's convex collision solver run to CCD_TOLERANCE (see above)."""
    arm.model.opt.ccd_tolerance = CCD_TOLERANCE
    arm.model.opt.ccd_iterations = 1000
    return arm


@functools.cache
def config() -> collision.CollisionConfig:
    """A [collision] table with no default values, read from a scenario file."""
    scn = scenario.load("table_reach", {"collision.safety_distance": "0.015", "collision.detection_distance": "0.07",
                                        "collision.gain": "0.3"})
    c = scn.collision
    assert (c.safety_distance, c.detection_distance, c.gain) == (0.015, 0.07, 0.3)
    return c


def spheres(gaps: list[float]) -> tuple[collision.Obstacle, ...]:
    """Spheres of radius 1 cm below the flange at HOME, `gaps` [m] from its sphere."""
    out = []
    for k, g in enumerate(gaps):
        a, b = np.deg2rad(55.0), np.deg2rad(37.0 * k)
        u = np.array([np.sin(a) * np.cos(b), np.sin(a) * np.sin(b), -np.cos(a)])
        out.append(collision.Obstacle("sphere", tuple(FLANGE + u * (0.042 + g)), (0.01,), name=f"s{k}"))
    return tuple(out)


def reference(m: mujoco.MjModel, q: np.ndarray, di: float) -> list[tuple[int, int, float]]:
    """Every checked pair nearer than di at q, nearest first: (geom 1, geom 2, distance [m])."""
    d = mujoco.MjData(m)
    d.qpos[:6] = q
    mujoco.mj_kinematics(m, d)
    out = []
    for g1, g2 in collision.checked_pairs(m):
        x = mujoco.mj_geomDistance(m, d, int(g1), int(g2), 1.0, None)
        if x < di:
            out.append((int(g1), int(g2), float(x)))
    out.sort(key=lambda p: p[2])
    return out


def distance_noise(dist: Any, q: np.ndarray, step: float = 1e-9) -> float:
    """The distance's own error near q [m]: its second differences over steps of 1e-9 rad,
    where the curvature adds ~1e-18 m, are rounding and solver noise alone; |d(q + s) - 2 d(q) +
    d(q - s)| <= 4 x the noise, and the largest of 24 samples is taken as the noise (a margin
    for the samples' maximum), at least NOISE_FLOOR."""
    d0 = [dist(q + k * step * e) for e in np.eye(6) for k in (-2, -1, 0, 1, 2)]
    d = np.array(d0).reshape(6, 5)
    second = d[:, :-2] - 2.0 * d[:, 1:-1] + d[:, 2:]
    return max(float(np.abs(second).max()), NOISE_FLOOR)


def distance_gradient(m: mujoco.MjModel, q: np.ndarray, g1: int, g2: int) -> tuple[np.ndarray, float]:
    """d (distance) / d q (6,) [m/rad] by central differences, and the bound on its error
    [m/rad]: h^2 D3 / 6 + noise / h at the step h that minimises it (see D3)."""
    d = mujoco.MjData(m)

    def dist(x: np.ndarray) -> float:
        d.qpos[:6] = x
        mujoco.mj_kinematics(m, d)
        return float(mujoco.mj_geomDistance(m, d, g1, g2, 1.0, None))

    noise = distance_noise(dist, q)
    h = float(np.clip((3.0 * noise / D3) ** (1.0 / 3.0), 1e-5, 1e-3))
    grad = np.array([(dist(q + h * e) - dist(q - h * e)) / (2 * h) for e in np.eye(6)])
    return grad, h**2 * D3 / 6 + noise / h


def rows_at(arm: Arm, q: np.ndarray, cfg: Any, fill: float = 7.0, step: float = 0.0) -> tuple[CollisionLimit, np.ndarray, np.ndarray]:
    """The limit's rows at q (contacts from mj_forward, as mj_step1 gives them), written over G
    and h filled with `fill` (so that a row left unwritten shows); `step` the control period [s]."""
    arm.reset(q)
    lim = CollisionLimit(arm.model, arm.data, cfg, step=step)
    G, h = np.full((lim.rows, 6), fill), np.full(lim.rows, fill)
    lim.constraint(q, np.zeros((6, 6)), G, h)
    return lim, G, h


def check_rows(arm: Arm, q: np.ndarray, cfg: Any, ref: list[tuple[int, int, float]], G: np.ndarray, h: np.ndarray) -> None:
    """Row r is the r-th nearest pair of `ref`: G_r = -grad d (within its bound), h_r = xi (d -
    d_s) / (d_i - d_s) (1e-12); the rows after them inactive (G = 0, h = inf)."""
    ds, di, xi = cfg.safety_distance, cfg.detection_distance, cfg.gain
    used = min(len(ref), MAX_PAIRS)
    for r, (g1, g2, x) in enumerate(ref[:used]):
        grad, bound = distance_gradient(arm.model, q, g1, g2)
        assert np.linalg.norm(grad) > 0.05  # a real gradient, not a zero row
        assert bound < 1e-5  # the reference resolves the gradient to 1e-4 of the rows' scale (~0.1 m/rad)
        np.testing.assert_allclose(G[r], -grad, rtol=0, atol=bound, err_msg=f"row {r}")
        assert h[r] == pytest.approx(xi * (x - ds) / (di - ds), rel=0, abs=1e-12), r
    assert np.all(G[used:] == 0.0) and np.all(h[used:] == math.inf)


@functools.cache
def fold_arm() -> Arm:
    return exact(Arm(SCENE, margin=config().detection_distance))


def test_rows_at_the_fold_are_the_eight_nearest_pairs():
    """16 contacts of 14 pairs within d_i (some listed twice): the 8 nearest pairs, each once,
    in order; moving pairs of two links, links against the floor and the base, one penetrating."""
    arm, cfg = fold_arm(), config()
    ref = reference(arm.model, FOLD, cfg.detection_distance)
    lim, G, h = rows_at(arm, FOLD, cfg)
    pairs = {tuple(sorted(map(int, g))) for g in arm.data.contact.geom[: arm.data.ncon]}
    assert arm.data.ncon > len(pairs) > MAX_PAIRS  # duplicates, and more pairs than rows
    assert len(ref) == len(pairs)  # MuJoCo lists exactly the pairs within d_i
    assert np.all(np.diff([x for _, _, x in ref[: MAX_PAIRS + 1]]) > 1e-4)  # the order is well defined
    assert ref[0][2] < 0.0 < ref[1][2]  # one pair in penetration: its normal flips sign
    static = arm.model.body_weldid[arm.model.geom_bodyid] == 0
    near = {tuple(sorted((a, b))) for a, b, _ in ref[:MAX_PAIRS]}
    order = [tuple(map(int, g)) for g in arm.data.contact.geom[: arm.data.ncon] if tuple(sorted(map(int, g))) in near]
    # as MuJoCo lists them: a world geom (floor, base) as geom 1 and as geom 2, two moving links
    assert any(static[a] for a, _ in order) and any(static[b] for _, b in order)
    assert any(not static[a] and not static[b] for a, b in order)
    check_rows(arm, FOLD, cfg, ref, G, h)
    assert lim.active == MAX_PAIRS and lim.nearest == pytest.approx(ref[0][2], abs=1e-12)


def test_rows_for_few_pairs_pad_with_inactive_ones():
    arm, cfg = fold_arm(), config()
    ref = reference(arm.model, FEW, cfg.detection_distance)
    lim, G, h = rows_at(arm, FEW, cfg)
    assert len(ref) == 3 and arm.data.ncon == 4
    check_rows(arm, FEW, cfg, ref, G, h)
    assert lim.active == 3 and lim.nearest == pytest.approx(ref[0][2], abs=1e-12)


def test_rows_against_obstacles_match_the_spheres_closed_form():
    """Spheres at known gaps from the flange (one 4 mm inside, one beyond d_i): h from the
    gap itself (centre distance minus radii), not from any MuJoCo distance."""
    gaps = [-0.004, 0.005, 0.02, 0.035, 0.05, 0.065, 0.09]
    cfg = config()
    arm = exact(Arm(SCENE, obstacles=spheres(gaps), margin=cfg.detection_distance))
    ref = reference(arm.model, HOME, cfg.detection_distance)
    lim, G, h = rows_at(arm, HOME, cfg)
    assert len(ref) == 12  # 6 spheres within d_i of the flange, and of wrists 1 and 2
    check_rows(arm, HOME, cfg, ref, G, h)
    flange = arm.model.geom("c_flange").id
    ds, di, xi = cfg.safety_distance, cfg.detection_distance, cfg.gain
    rows = {(a, b): r for r, (a, b, _) in enumerate(ref[:MAX_PAIRS])}
    seen = 0
    for k, gap in enumerate(gaps):
        s = arm.model.geom(f"s{k}").id
        r = rows.get((min(s, flange), max(s, flange)))
        if r is not None:
            assert h[r] == pytest.approx(xi * (gap - ds) / (di - ds), abs=1e-12)
            seen += 1
    assert seen == 5  # the sixth flange pair (6.5 cm) is not among the 8 nearest; the 9 cm one is outside
    assert lim.nearest == pytest.approx(-0.004, abs=1e-12)


def test_a_pair_exactly_at_the_thresholds():
    """With d_s and d_i set to two pairs' measured distances: h = 0 exactly at d_s; the pair at
    d_i, and the pairs beyond it that a larger gap makes MuJoCo list, get no row."""
    obstacles = spheres([0.01, 0.02, 0.03, 0.04, 0.055])
    arm = exact(Arm(SCENE, obstacles=obstacles, margin=0.12))  # gap 6 cm per geom: pairs listed up to 12 cm
    m = arm.model
    d = mujoco.MjData(m)
    d.qpos[:6] = HOME
    mujoco.mj_kinematics(m, d)
    flange = m.geom("c_flange").id
    at = [float(mujoco.mj_geomDistance(m, d, m.geom(f"s{k}").id, flange, 1.0, None)) for k in (0, 3)]
    cfg = collision.CollisionConfig("on", at[0], at[1], 0.3)
    ref = reference(m, HOME, cfg.detection_distance)
    lim, G, h = rows_at(arm, HOME, cfg)
    listed = {tuple(sorted(map(int, g))) for g in arm.data.contact.geom[: arm.data.ncon]}
    assert len(listed) > len(ref)  # some pairs listed are beyond d_i
    assert not any(max(a, b) == m.geom("s3").id and min(a, b) == flange for a, b, _ in ref)  # d = d_i: out
    assert len(ref) < MAX_PAIRS
    check_rows(arm, HOME, cfg, ref, G, h)
    r0 = [r for r, (a, b, _) in enumerate(ref) if {a, b} == {flange, m.geom("s0").id}]
    assert len(r0) == 1 and h[r0[0]] == 0.0  # d = d_s: may not approach at all
    assert lim.active == len(ref)  # rows set, not pairs listed


def test_no_contacts_clears_the_rows_once():
    """Nothing within d_i (ncon = 0): the first call clears the rows (also right after rows were
    set), later ones write nothing (the rows are the limit's own views: nobody else writes them)."""
    arm, cfg = fold_arm(), config()
    lim, G, h = rows_at(arm, FOLD, cfg)
    assert lim.active == MAX_PAIRS
    arm.reset(HOME)
    assert arm.data.ncon == 0
    lim.constraint(HOME, np.zeros((6, 6)), G, h)
    assert lim.active == 0 and lim.nearest == math.inf
    assert np.all(G == 0.0) and np.all(h == math.inf)
    G[:], h[:] = 3.0, 4.0
    lim.constraint(HOME, np.zeros((6, 6)), G, h)
    assert np.all(G == 3.0) and np.all(h == 4.0) and lim.active == 0
    fresh, G2, h2 = rows_at(arm, HOME, cfg)  # a new limit's first call clears too
    assert fresh.active == 0 and np.all(G2 == 0.0) and np.all(h2 == math.inf)


def test_the_model_is_checked():
    cfg = config()
    CollisionLimit(fold_arm().model, fold_arm().data, cfg)  # gap exactly d_i / 2: accepted
    geoms = ("the model's collision geoms need margin 0 and gap >= half the detection distance plus their listing "
             "extension (sim/arm.py scene_model(..., margin=detection_distance, step, band))")
    band = cfg.detection_distance - cfg.safety_distance
    with pytest.raises(ValueError, match=f"^{re.escape(geoms)}$"):  # listed for 500 Hz, limited at 25 Hz
        CollisionLimit(fold_arm().model, fold_arm().data, cfg, step=0.04)
    slow = Arm(SCENE, margin=cfg.detection_distance, step=0.04, band=band)
    CollisionLimit(slow.model, slow.data, cfg, step=0.04)
    plain = Arm(SCENE)
    with pytest.raises(ValueError, match=f"^{re.escape(geoms)}$"):
        CollisionLimit(plain.model, plain.data, cfg)
    narrow = Arm(SCENE, margin=0.99 * cfg.detection_distance)
    with pytest.raises(ValueError, match=f"^{re.escape(geoms)}$"):
        CollisionLimit(narrow.model, narrow.data, cfg)
    m = Arm(SCENE, margin=cfg.detection_distance).model
    visual = int(np.flatnonzero((m.geom_contype == 0) & (m.geom_conaffinity == 0))[0])
    m.geom_margin[visual] = 0.01  # a visual geom's margin and gap do not matter
    m.geom_gap[visual] = 0.0
    CollisionLimit(m, mujoco.MjData(m), cfg)
    floor = m.geom("floor").id
    m.geom_contype[floor], m.geom_gap[floor] = 0, 0.0  # still collides (conaffinity 1): it counts
    with pytest.raises(ValueError, match=f"^{re.escape(geoms)}$"):
        CollisionLimit(m, mujoco.MjData(m), cfg)
    m.geom_contype[floor], m.geom_gap[floor] = 1, 0.5 * cfg.detection_distance
    m.geom_margin[m.geom("c_flange").id] = 0.01
    with pytest.raises(ValueError, match=f"^{re.escape(geoms)}$"):
        CollisionLimit(m, mujoco.MjData(m), cfg)
    m1 = mujoco.MjModel.from_xml_string("<mujoco><worldbody><body><joint type='hinge'/><geom size='0.1'/></body></worldbody></mujoco>")
    with pytest.raises(ValueError, match="^the collision limit needs a model whose only dofs are the arm's six joints$"):
        CollisionLimit(m1, mujoco.MjData(m1), cfg)
    lim = CollisionLimit(fold_arm().model, fold_arm().data, cfg)
    assert lim.rows == MAX_PAIRS == 8 and lim.active == 0 and lim.nearest == math.inf


def tune(arm: Arm, name: str, target: float) -> None:
    """Set obstacle sphere `name`'s radius so that mj_geomDistance to the flange at the current
    kinematics is exactly `target` [m] (searched ulp by ulp about the closed form)."""
    m, d = arm.model, arm.data
    g, f = m.geom(name).id, m.geom("c_flange").id
    r0 = float(np.linalg.norm(d.geom_xpos[g] - d.geom_xpos[f]) - m.geom_size[f, 0]) - target
    for k in sorted(range(-200, 201), key=abs):
        m.geom_size[g, 0] = r0 + k * np.spacing(r0)
        if all(mujoco.mj_geomDistance(m, d, a, b, 1.0, None) == target for a, b in ((g, f), (f, g))):
            return
    raise AssertionError(f"no radius puts {name} exactly {target} m from the flange")


@pytest.mark.parametrize("at", [0.0, 2.0**-31, 2.0**-29])
def test_a_pair_touching_has_no_direction(at: float):
    """A pair at distance 0 has no normal: below 1e-9 m (exactly 0, and 2^-31 = 0.47e-9 m) it gets
    no row (nor counts as one), and the pairs after it still do; at 2^-29 = 1.9e-9 m it has its
    row. (No distance of geoms this size is the double 1e-9 itself: theirs are multiples of
    2^-59 m, and 1e-9 is an odd multiple of 2^-82.)"""
    cfg = config()
    arm = exact(Arm(SCENE, obstacles=spheres([0.0, 0.02]), margin=cfg.detection_distance))
    arm.reset(HOME)
    tune(arm, "s0", at)
    m = arm.model
    s0, flange = m.geom("s0").id, m.geom("c_flange").id
    ref = reference(m, HOME, cfg.detection_distance)
    assert ref[0][:2] == (min(s0, flange), max(s0, flange)) and ref[0][2] == at and len(ref) < MAX_PAIRS
    lim, G, h = rows_at(arm, HOME, cfg)
    if at < 1e-9:
        assert np.all(G[0] == 0.0) and h[0] == math.inf
        check_rows(arm, HOME, cfg, ref[1:], G[1:], h[1:])
        assert lim.active == len(ref) - 1
    else:
        check_rows(arm, HOME, cfg, ref, G, h)
        assert lim.active == len(ref)
    assert lim.nearest == at


CHAIN = """<mujoco><worldbody>
  <geom name="ob" type="sphere" size="0.05" pos="0.1 0.1 0" contype="1" conaffinity="1" gap="0.035"/>
  <body name="b1"><joint type="hinge" axis="0 0 1"/>
    <geom name="g1" type="capsule" fromto="0 0 0 0.1 0 0" size="0.02" contype="2" conaffinity="3" gap="0.035"/>
    {chain}
  </body></worldbody></mujoco>"""


def test_the_first_body_may_move():
    """A model whose first body carries the first joint (no fixed base): its geom near a world
    sphere (3 cm at q = 0, approaching at 0.1 m/rad about joint 1) has its row."""
    inner = ""
    for _ in range(5):
        inner = f"<body pos='0 0 0.3'><joint type='hinge' axis='1 0 0'/><inertial pos='0 0 0' mass='1' diaginertia='1 1 1'/>{inner}</body>"
    m = mujoco.MjModel.from_xml_string(CHAIN.format(chain=inner))
    d = mujoco.MjData(m)
    assert m.nv == 6 and m.body_weldid[1] == 1
    mujoco.mj_forward(m, d)
    cfg = config()
    ref = reference(m, np.zeros(6), cfg.detection_distance)
    assert len(ref) == 1 and ref[0][2] == pytest.approx(0.03, abs=1e-12)
    lim = CollisionLimit(m, d, cfg)
    G, h = np.full((lim.rows, 6), 7.0), np.full(lim.rows, 7.0)
    lim.constraint(np.zeros(6), np.zeros((6, 6)), G, h)
    np.testing.assert_allclose(G[0], [0.1, 0, 0, 0, 0, 0], rtol=0, atol=1e-9)  # -grad d: d falls 0.1 m/rad
    assert h[0] == pytest.approx(cfg.gain * (0.03 - cfg.safety_distance) / (cfg.detection_distance - cfg.safety_distance))
    assert np.all(G[1:] == 0.0) and np.all(h[1:] == math.inf) and lim.active == 1


# slow_approach: qdot -= (G_i qdot - h_i) G_i / |G_i|^2 for each row it breaks by more than
# 1e-12, in order, `passes` times at most; rows with h = inf are off.

def projections(G: np.ndarray, h: np.ndarray, qdot: np.ndarray, passes: int) -> np.ndarray:
    x = qdot.copy()
    for _ in range(passes):
        for g, c in zip(G, h):
            if np.isfinite(c) and g @ x - c > 1e-12:
                x = x - (g @ x - c) / (g @ g) * g
    return x


class Counted:
    """h as an iterable that counts how often the rows are scanned (one scan per pass)."""

    def __init__(self, h: np.ndarray) -> None:
        self.h, self.scans = h, 0

    def __iter__(self) -> Iterator[float]:
        self.scans += 1
        return iter(self.h.tolist())


def test_slow_approach_keeps_a_command_that_holds_every_row():
    rng = np.random.default_rng(11)
    for _ in range(20):
        G = rng.normal(size=(MAX_PAIRS, 6))
        qdot = rng.normal(size=6)
        h = G @ qdot + rng.uniform(0.0, 0.5, MAX_PAIRS)  # all hold, some with margin 0
        h[0] = G[0] @ qdot  # exactly on a row
        h[5:] = math.inf
        before = qdot.copy()
        counted = Counted(h)
        assert slow_approach(G, counted, qdot) is False
        assert np.array_equal(qdot, before) and counted.scans == 1


def test_slow_approach_ignores_inactive_rows_and_tiny_excess():
    G = np.zeros((MAX_PAIRS, 6))
    G[:, 0] = 1.0
    h = np.full(MAX_PAIRS, math.inf)  # rows off, though qdot_0 = 5 is far beyond any finite h
    qdot = np.array([5.0, 1, 2, 3, 4, 5])
    assert not slow_approach(G, h, qdot) and qdot[0] == 5.0
    h[3] = 5.0 - 5e-13  # an excess of 1e-12 or less is let through (rounding, not an approach)
    assert not slow_approach(G, h, qdot) and qdot[0] == 5.0
    h[3] = 5.0 - 1e-9
    assert slow_approach(G, h, qdot) and qdot[0] == pytest.approx(5.0 - 1e-9, abs=1e-15)
    np.testing.assert_array_equal(qdot[1:], [1, 2, 3, 4, 5])
    exact = np.array([1e-12, 0, 0, 0, 0, 0])  # an excess of exactly 1e-12
    assert not slow_approach(np.eye(6)[:1], np.zeros(1), exact) and exact[0] == 1e-12


def test_slow_approach_removes_only_the_excess_along_each_row():
    """Orthogonal rows (unequal norms, some holding, some not): one pass puts every broken row
    exactly on its bound, the others' components untouched; a second scan finds nothing."""
    rng = np.random.default_rng(12)
    for _ in range(20):
        Q, _ = np.linalg.qr(rng.normal(size=(6, 6)))
        G = Q[:4] * rng.uniform(0.2, 3.0, size=(4, 1))
        qdot = rng.normal(size=6)
        h = G @ qdot + np.array([-0.3, 0.2, -0.1, 0.4])  # rows 0 and 2 broken
        before = qdot.copy()
        counted = Counted(h)
        assert slow_approach(G, counted, qdot) is True
        assert counted.scans == 2
        np.testing.assert_allclose(G @ qdot, [h[0], G[1] @ before, h[2], G[3] @ before], rtol=0, atol=1e-12)
        change = qdot - before
        np.testing.assert_allclose(change, (-0.3 / (G[0] @ G[0])) * G[0] + (-0.1 / (G[2] @ G[2])) * G[2],
                                   rtol=0, atol=1e-12)


def test_slow_approach_passes_over_rows_that_interact():
    """Two rows 150 degrees apart (a narrow wedge), both broken: each projection breaks the other again, so the
    result is the given number of passes of projections (3 by default), approaching the corner
    of the two bounds pass by pass."""
    a = np.array([1.0, 0.0, 0, 0, 0, 0])
    b = np.array([np.cos(5 * np.pi / 6), np.sin(5 * np.pi / 6), 0, 0, 0, 0]) * 2.0
    G = np.vstack([a, b, np.zeros((MAX_PAIRS - 2, 6))])
    h = np.concatenate([[0.1, 0.3], np.full(MAX_PAIRS - 2, math.inf)])
    start = np.array([2.0, 1.5, 0.3, -0.2, 0.1, 0.7])
    worst = []
    for passes in (1, 2, 3, 4, 40):
        qdot = start.copy()
        counted = Counted(h)
        assert slow_approach(G, counted, qdot, passes) is True
        assert counted.scans == passes
        np.testing.assert_allclose(qdot, projections(G, h, start, passes), rtol=0, atol=1e-12)
        np.testing.assert_array_equal(qdot[2:], start[2:])
        worst.append(float(np.max(G[:2] @ qdot - h[:2])))
    assert worst[0] > worst[1] > worst[2] > worst[3] > 1e-3 and worst[-1] < 1e-4
    qdot = start.copy()
    slow_approach(G, h, qdot)
    np.testing.assert_allclose(qdot, projections(G, h, start, 3), rtol=0, atol=1e-12)
    # converged within the passes: stops at the first scan that finds nothing
    qdot = start.copy()
    counted = Counted(h)
    slow_approach(G, counted, qdot, 200)
    assert 40 < counted.scans < 200 and np.all(G[:2] @ qdot - h[:2] <= 1e-12)


def test_slow_approach_with_fixed_joints_moves_only_the_others():
    """`fixed` (the joints the position box clipped): each broken row's excess is removed along
    G_i restricted to the free joints (the minimum-norm change over them that puts the row on its
    bound), the fixed joints' commands exactly as given; against the reference projections on the
    free columns (G with the fixed columns zeroed)."""
    rng = np.random.default_rng(13)
    for _ in range(20):
        Q, _ = np.linalg.qr(rng.normal(size=(6, 6)))
        G = np.vstack([Q[:1] * 1.7, np.zeros((MAX_PAIRS - 1, 6))])
        qdot = rng.normal(size=6)
        h = np.concatenate([[float(G[0] @ qdot) - 0.4], np.full(MAX_PAIRS - 1, math.inf)])  # row 0 broken by 0.4
        fixed = np.zeros(6, bool)
        fixed[rng.choice(6, size=2, replace=False)] = True
        before = qdot.copy()
        assert slow_approach(G, h, qdot, fixed=fixed) is True
        np.testing.assert_array_equal(qdot[fixed], before[fixed])
        assert G[0] @ qdot == pytest.approx(h[0], abs=1e-12)
        free_g = np.where(fixed, 0.0, G[0])
        np.testing.assert_allclose(qdot - before, -0.4 / (free_g @ free_g) * free_g, rtol=0, atol=1e-12)
        np.testing.assert_allclose(qdot, projections(np.where(fixed, 0.0, G), h - (G - np.where(fixed, 0.0, G)) @ before,
                                                     before, 3), rtol=0, atol=1e-12)


def test_slow_approach_leaves_a_row_that_only_fixed_joints_move():
    G = np.zeros((MAX_PAIRS, 6))
    G[0, 2] = 0.3  # only the elbow moves this pair
    h = np.concatenate([[0.0], np.full(MAX_PAIRS - 1, math.inf)])
    qdot = np.array([0.1, 0.2, 1.0, 0.3, 0.4, 0.5])
    fixed = np.array([False, False, True, False, False, False])
    before = qdot.copy()
    assert slow_approach(G, h, qdot, fixed=fixed) is False and np.array_equal(qdot, before)
    assert slow_approach(G, h, qdot) is True and qdot[2] == pytest.approx(0.0, abs=1e-15)  # unfixed: the elbow slows


# The listing at low rates: geom_speeds bounds each geom's speed, listing_extension lists its
# pairs further by max(0, v_g dt - (d_i - d_s)).

def test_geom_speeds_bound_every_point_of_every_geom():
    """Against sampled motions: random configurations and joint velocities at the speed limits
    (each +-vmax), the speed of points on each collision geom's bounding sphere (its centre plus
    rbound in 26 directions) from the Jacobian; every one within the bound, and the bound not
    vacuous (the fastest sample at least 0.3 of it on the flange)."""
    m = Arm(SCENE).model
    d = mujoco.MjData(m)
    bound = geom_speeds(m)
    vmax = m.actuator_ctrlrange[:6, 1]
    coll = np.flatnonzero((m.geom_contype != 0) | (m.geom_conaffinity != 0))
    moving = [g for g in coll if m.body_weldid[m.geom_bodyid[g]] != 0]
    assert np.all(bound[[g for g in coll if g not in moving]] == 0.0)
    dirs = np.array([(a, b, c) for a in (-1, 0, 1) for b in (-1, 0, 1) for c in (-1, 0, 1) if (a, b, c) != (0, 0, 0)], float)
    dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
    rng = np.random.default_rng(25)
    worst = np.zeros(m.ngeom)
    jac = np.zeros((3, m.nv))
    for _ in range(60):
        d.qpos[:6] = rng.uniform(-np.pi, np.pi, 6)
        mujoco.mj_kinematics(m, d)
        mujoco.mj_comPos(m, d)
        qd = vmax * rng.choice([-1.0, 1.0], 6)
        for g in moving:
            for u in dirs:
                mujoco.mj_jac(m, d, jac, None, d.geom_xpos[g] + m.geom_rbound[g] * u, int(m.geom_bodyid[g]))
                worst[g] = max(worst[g], float(np.linalg.norm(jac @ qd)))
    assert np.all(worst[moving] <= bound[moving] * (1 + 1e-9))
    # random corners of the speed box rarely align every joint's motion: 0.39 of the bound here
    assert worst[m.geom("c_flange").id] >= 0.3 * bound[m.geom("c_flange").id]


def test_the_listing_extension_is_zero_at_500_hz_and_covers_one_step_at_25():
    m = Arm(SCENE).model
    band = 0.05 - 0.01  # the default [collision] band
    assert np.all(listing_extension(m, 1.0 / 500.0, band) == 0.0)  # the stored summaries' runs: unchanged
    assert np.all(listing_extension(m, 0.0, band) == 0.0)
    e = listing_extension(m, 0.04, band)
    np.testing.assert_allclose(e, np.maximum(geom_speeds(m) * 0.04 - band, 0.0), rtol=0, atol=0)
    assert e[m.geom("c_flange").id] > 0.3 and e[m.geom("floor").id] == 0.0


def test_a_pair_beyond_d_i_gets_its_row_at_a_low_rate():
    """A sphere 60 mm from the flange, d_i 50 mm: at 500 Hz nothing is listed, no row; at 25 Hz
    (pairs listed out to d_i plus their geoms' extensions) it is the nearest pair and its row is
    row 0: G = -grad d (finite differences), h by the damper formula beyond d_i (more than xi)."""
    cfg = collision.CollisionConfig("on", 0.01, 0.05, 0.2)
    obstacles = spheres([0.06])
    for step in (1.0 / 500.0, 0.04):
        arm = exact(Arm(SCENE, obstacles=obstacles, margin=cfg.detection_distance, step=step, band=0.04))
        m = arm.model
        lim, G, h = rows_at(arm, HOME, cfg, step=step)
        g1, g2 = m.geom("s0").id, m.geom("c_flange").id
        x = float(mujoco.mj_geomDistance(m, arm.data, g1, g2, 1.0, None))
        assert 0.055 < x < 0.065
        if step < 0.01:
            assert lim.active == 0 and np.all(h == math.inf)
            continue
        assert lim.active >= 1 and lim.nearest == pytest.approx(x, abs=1e-9)
        grad, err = distance_gradient(m, HOME, g1, g2)
        np.testing.assert_allclose(G[0], -grad, rtol=0, atol=err)
        assert h[0] == pytest.approx(cfg.gain * (x - cfg.safety_distance) / 0.04, abs=1e-12) and h[0] > cfg.gain
