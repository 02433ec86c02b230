"""Collision avoidance as rows G qdot <= h: a velocity damper per pair near contact.

For each checked pair of collision geoms (controller/collision.py) whose distance d is within
the detection distance d_i, the damper of Faverjon and Tournassoud (1987),

    d_dot >= -xi (d - d_s) / (d_i - d_s),

lets the pair approach at up to xi [m/s] at d_i, slower as it closes, and not at all at the
safety distance d_s (below it, the pair must separate). With the witness points p1, p2 of
`mj_geomDistance` (the nearest points of the two geoms) and n = (p2 - p1) / d, d_dot =
n . (J2 - J1) qdot where J1, J2 are the translational Jacobians (3, 6) of the points fixed to
their bodies (a world-fixed geom's is zero), so the row is

    G = -n^T (J2 - J1),   h = xi (d - d_s) / (d_i - d_s).

mink's `CollisionAvoidanceLimit` is the peer (the same construction with a bound per control
period, d_dot >= -gain (d - d_s) / dt); benchmarks/bench_step.py runs both on table_reach.

Which pairs are near comes from the physics itself: with avoidance on, the model's collision
geoms are compiled with gap = d_i / 2 (collision.scene_model; a pair's gap is the sum of its
geoms'), so MuJoCo's collision detection (run by mj_step1 each step) lists every pair within
d_i as a contact, inactive (no force) unless the geoms really touch; the nearest first here.
With none listed (`ncon` = 0) the rows are left inactive at no cost. Only the pairs listed are
measured with mj_geomDistance, `rows` at most (the nearest).

At a low control rate a pair can close by more than the band d_i - d_s in one step (25 Hz: the
UR5's elbow at 1 m/s, 40 mm): one not listed at a step could be within d_s at the next. Each
geom's pairs are then listed, and get rows, further out by max(0, v_g dt - (d_i - d_s))
(`listing_extension`, v_g a bound on the geom's speed from the joint speed limits), with the same
h (beyond d_i it allows more than xi). At 500 Hz the extension is 0 on the UR5.
"""

from __future__ import annotations

import math
from typing import Any

import mujoco
import numpy as np

from ..rotations import Array

MAX_PAIRS = 8  # rows of G: the nearest pairs within d_i that are constrained at one step


def geom_reach(m: mujoco.MjModel, rbound: Array) -> Array | None:
    """(ngeom, 6) [m]: reach[g, j] bounds, in every configuration, the distance from any point
    within rbound[g] of geom g's centre to the axis of the hinge at qpos[j] (0 where the joint
    does not move g). None (no bound) unless every joint is a hinge, at most one to a body,
    and no plane moves.

    Moving q along a straight line, such a point moves at |dp/ds| <= sum_j |dq_j| |p - a_j|,
    a_j joint j's anchor. MuJoCo turns a body about its joint's anchor, at jnt_pos in the body
    (the origin then at a - R jnt_pos), the body placed at body_pos and body_quat in its
    parent: so the anchor of a body, seen from its parent's, is the fixed vector body_pos +
    quat(body_quat) jnt_pos - jnt_pos(parent) in the parent's turning frame, and the geom's
    centre the fixed geom_pos - jnt_pos in its body's. |p - a_j| is at most the sum of those
    vectors' lengths from the geom up to joint j's body, plus rbound[g]."""
    if any(m.jnt_type[j] != mujoco.mjtJoint.mjJNT_HINGE for j in range(m.njnt)) or np.any(m.body_jntnum > 1):
        return None
    planes = [g for g in range(m.ngeom) if m.geom_type[g] == mujoco.mjtGeom.mjGEOM_PLANE]
    if any(m.body_weldid[m.geom_bodyid[g]] != 0 for g in planes):
        return None

    def anchor(b: int) -> Array:  # body b's joint anchor in its own frame (its origin without a joint)
        return m.jnt_pos[m.body_jntadr[b]] if m.body_jntnum[b] else np.zeros(3)

    reach = np.zeros((m.ngeom, 6))
    for g in range(m.ngeom):
        b = int(m.geom_bodyid[g])
        below = float(np.linalg.norm(m.geom_pos[g] - anchor(b))) + float(rbound[g])  # from b's anchor to the point
        while b:
            if m.body_jntnum[b] and m.jnt_qposadr[m.body_jntadr[b]] < 6:
                reach[g, int(m.jnt_qposadr[m.body_jntadr[b]])] = below
            parent = int(m.body_parentid[b])
            turned = np.empty(3)
            mujoco.mju_rotVecQuat(turned, anchor(b), m.body_quat[b])
            below += float(np.linalg.norm(m.body_pos[b] + turned - anchor(parent)))
            b = parent
    return reach


def geom_speeds(m: mujoco.MjModel) -> Array:
    """(ngeom,) [m/s] a bound on the speed of every point of each geom at any configuration with
    each joint within its speed limit (the actuators' ctrlrange): sum_j qdot_max_j reach[g, j]
    (`geom_reach` with the geoms' bounding radii); 0 for geoms fixed to the world."""
    reach = geom_reach(m, m.geom_rbound)
    if reach is None:
        raise ValueError("geom_speeds: the model's joints must be hinges, one to a body, and no plane may move")
    vmax = np.full(6, math.inf)  # an arm joint without an actuator has no speed limit
    for a in range(m.nu):
        adr = int(m.jnt_qposadr[m.actuator_trnid[a, 0]])
        if adr < 6:
            vmax[adr] = abs(float(m.actuator_ctrlrange[a, 1]))
    with np.errstate(invalid="ignore"):  # inf x 0 (a joint that does not move the geom) is 0
        return np.nan_to_num(reach * vmax, nan=0.0).sum(axis=1)


def listing_extension(m: mujoco.MjModel, step: float, band: float) -> Array:
    """(ngeom,) [m] how much further than d_i each geom's pairs are listed at a control period
    `step` [s], `band` = d_i - d_s [m]: max(0, v_g step - band) (`geom_speeds`). A pair of a
    moving geom and a world-fixed one (the floor, an obstacle) further than d_i plus the moving
    geom's extension closes by at most v_g step in one step, and so stays beyond d_s until its
    row is set. For two moving geoms it is a heuristic: their relative speed is bounded by
    v_1 + v_2, and the extensions cover that less two bands, not one. 0 wherever one step's
    travel is within the band (the UR5 at 500 Hz: at most 23 mm against 40)."""
    if step <= 0.0:
        return np.zeros(m.ngeom)
    return np.maximum(geom_speeds(m) * step - band, 0.0)


class CollisionLimit:
    """Rows G qdot <= h (the `RowLimit` of solvers/qp.py) for the arm's MjModel/MjData `m`, `d`
    (their kinematics and contacts computed for the step: mj_step1), with `config` a
    collision.CollisionConfig. Inactive rows are G = 0, h = inf. `active` counts the rows set
    at the last step; `nearest` [m] is the smallest distance measured (inf when none)."""

    def __init__(self, m: mujoco.MjModel, d: mujoco.MjData, config: Any, step: float = 0.0) -> None:
        if m.nv != 6:
            raise ValueError("the collision limit needs a model whose only dofs are the arm's six joints")
        self.m, self.d = m, d
        self.rows = MAX_PAIRS
        self.ds, self.di, self.xi = config.safety_distance, config.detection_distance, config.gain
        self.scale = self.xi / (self.di - self.ds)  # [1/s]
        # a pair's rows reach out to d_i + its geoms' extensions at the control period `step` [s]
        self._ext = listing_extension(m, step, self.di - self.ds)
        coll = (m.geom_contype != 0) | (m.geom_conaffinity != 0)
        if np.any(m.geom_margin[coll] != 0.0) or np.any(m.geom_gap[coll] < 0.5 * self.di + self._ext[coll] - 1e-12):
            raise ValueError("the model's collision geoms need margin 0 and gap >= half the detection distance plus "
                             "their listing extension (sim/arm.py scene_model(..., margin=detection_distance, step, band))")
        self.active = 0
        self.nearest = math.inf
        self._was_active = True  # so that the first call clears the rows
        self._fromto = np.zeros(6)
        self._j1, self._j2 = np.zeros((3, 6)), np.zeros((3, 6))
        self._n = np.zeros(3)
        self._static = m.body_weldid == 0  # bodies fixed to the world: zero Jacobian

    def constraint(self, q: Array, J: Array, G: Array, h: Array) -> None:
        d = self.d
        if d.ncon == 0:  # nothing within d_i (the usual case): the rows stay inactive
            if self._was_active:
                G[:] = 0.0
                h[:] = math.inf
                self._was_active = False
            self.active, self.nearest = 0, math.inf
            return
        self._set(G, h)

    def _set(self, G: Array, h: Array) -> None:
        m, d = self.m, self.d
        con = d.contact
        geoms, dist = con.geom[: d.ncon], con.dist[: d.ncon]
        order = np.argsort(dist, kind="stable")
        pairs: list[tuple[int, int]] = []
        for i in order:  # nearest first, each pair once (a pair may have several contacts)
            pair = (int(geoms[i, 0]), int(geoms[i, 1]))
            if pair not in pairs:
                pairs.append(pair)
                if len(pairs) == self.rows:
                    break
        G[:] = 0.0
        h[:] = math.inf
        fromto, n, j1, j2 = self._fromto, self._n, self._j1, self._j2
        nearest, active = math.inf, 0
        ext = self._ext
        for r, (g1, g2) in enumerate(pairs):
            listed = self.di + float(ext[g1] + ext[g2])  # [m] d_i, more at a low rate (listing_extension)
            dist_r = mujoco.mj_geomDistance(m, d, g1, g2, listed, fromto)
            nearest = min(nearest, dist_r)
            if dist_r >= listed or abs(dist_r) < 1e-9:  # outside (a contact at the margin's edge), or no direction
                continue
            np.subtract(fromto[3:], fromto[:3], out=n)
            n /= dist_r  # from geom 1 to geom 2 (fromto's segment points 1 -> 2 times the signed distance)
            b1, b2 = int(m.geom_bodyid[g1]), int(m.geom_bodyid[g2])
            row = G[r]
            if not self._static[b2]:
                mujoco.mj_jac(m, d, j2, None, fromto[3:], b2)
                np.dot(n, j2, out=row)
                row *= -1.0
            if not self._static[b1]:
                mujoco.mj_jac(m, d, j1, None, fromto[:3], b1)
                row += n @ j1
            h[r] = self.scale * (dist_r - self.ds)
            active += 1
        self.active, self.nearest = active, nearest  # rows set: a pair listed beyond d_i sets none
        self._was_active = True


def slow_approach(G: Array, h: Array, qdot: Array, passes: int = 3, fixed: Array | None = None) -> bool:
    """For the closed-form solvers: make qdot (6,) [rad/s] hold the rows G qdot <= h by removing,
    row by row, only the excess along each row's direction, qdot -= (G_i qdot - h_i) G_i / |G_i|^2
    (the part of the command that approaches the obstacle faster than the damper allows);
    a command that holds a row, moving away included, keeps that row's component. A few passes
    of these projections (they interact only where two pairs are near at once). With `fixed`
    (6,) bool, the joints whose command must stay as it is (clipped to their position box):
    each row's excess is removed along its direction over the other joints only (G_i with the
    fixed columns zeroed), so that the rows hold without moving those joints; a row that only
    fixed joints can serve is left as it is. True if qdot changed."""
    changed = False
    free = None if fixed is None else ~np.asarray(fixed, bool)
    for _ in range(passes):
        worst = 0.0
        for gi, hi in zip(G, h):
            if hi == math.inf:
                continue
            excess = float(gi @ qdot) - hi
            if excess > 1e-12:
                d = gi if free is None else gi * free
                dd = float(d @ d)
                if dd <= 1e-12 * float(gi @ gi):
                    continue  # no free joint moves this pair
                qdot -= (excess / dd) * d
                worst, changed = max(worst, excess), True
        if worst == 0.0:
            break
    return changed
