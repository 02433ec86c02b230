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


def geom_speeds(m: mujoco.MjModel) -> Array:
    """(ngeom,) [m/s] a bound on the speed of every point of each geom at any configuration with
    each joint within its speed limit (the actuators' ctrlrange): sum_j qdot_max_j R_j over the
    joints j of the geom's chain, R_j the distance along the chain from joint j's anchor to the
    geom's centre plus its bounding radius (each leg is fixed in one body: the bound holds in every
    configuration); 0 for geoms fixed to the world. Hinge joints only (the arm's)."""
    d = mujoco.MjData(m)
    mujoco.mj_kinematics(m, d)
    vmax = np.abs(m.actuator_ctrlrange[:, 1])
    speed_of = {int(m.actuator_trnid[a, 0]): float(vmax[a]) for a in range(m.nu)}
    out = np.zeros(m.ngeom)
    for g in range(m.ngeom):
        b = int(m.geom_bodyid[g])
        point, reach, v = d.geom_xpos[g], float(m.geom_rbound[g]), 0.0
        while b > 0:  # from the geom's body down to the world, each joint's anchor the next leg
            for j in range(int(m.body_jntadr[b]), int(m.body_jntadr[b]) + int(m.body_jntnum[b])):
                if m.jnt_type[j] != mujoco.mjtJoint.mjJNT_HINGE:
                    raise ValueError(f"geom_speeds: joint {j} is not a hinge")
                reach += float(np.linalg.norm(d.xanchor[j] - point))
                point = d.xanchor[j]
                v += speed_of.get(j, math.inf) * reach
            b = int(m.body_parentid[b])
        out[g] = v
    return out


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
