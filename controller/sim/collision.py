"""Collision geometry: the scene's obstacles, the pairs checked, their distances over a run.

The model's collision geoms (group 4: capsules fitted to the links, a cylinder for the base, the
floor) and a scenario's obstacles collide physically: MuJoCo's contacts push back. This module
says which pairs are checked, mirroring MuJoCo's own filter (contype/conaffinity bits, a body
never against itself or its parent, explicit excludes, nothing between two bodies fixed to the
world), and measures them with `mj_geomDistance`.

After a run, `derive` replays the recorded joint angles once: per step, the clearance (the
smallest signed distance over the checked pairs, negative in penetration) and, per pair, the
stretches where it was in contact (distance < 0). Only the pairs that can matter are measured
exactly: each pair's distance is bounded from the geoms' centres (bounding and inscribed
spheres, tightened for capsules against other shapes and for boxes), and at each step only pairs
whose lower bound is below the smallest upper bound or a seed pair's exact distance, or below
zero, are measured (closed forms for capsules and spheres, mj_geomDistance for the rest); the
minimum is still exact. A pair whose bounds, taken at every STRIDE-th step and widened by how
far its geoms can move by the next (`_reach`), rule it out everywhere in a block of steps is not
bounded at all. Distances are measured up to REPORT_RANGE: beyond it a pair is reported at
REPORT_RANGE.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import mujoco
import numpy as np
from numpy.typing import NDArray

from ..rotations import Array
from ..solvers.collision_limit import geom_reach

COLLISION_GROUP = 4  # the model's collision geoms; visual geoms are group 2
REPORT_RANGE = 1.0  # [m] distances above this are reported as this
MERGE_GAP_S = 0.02  # [s] a contact broken for less than this (chatter as a link lifts off) is one contact
SWEEP_BLOCK = 2048  # steps measured together by Distances.sweep
STRIDE = 4  # steps: Distances.needed takes every pair's bounds at every STRIDE-th step
MOTION_SLACK = 1e-9  # [m] added to the motion bound: the bounds' own rounding
KINDS = ("box", "sphere", "capsule")
SIZES = {"box": 3, "sphere": 1, "capsule": 2}  # MuJoCo's sizes: half-extents; radius; radius, half-length
OBSTACLE_RGBA = (0.55, 0.42, 0.3, 1.0)


@dataclass(frozen=True)
class Obstacle:
    """A fixed geom in the world: `kind` box | sphere | capsule; `pos` (3,) [m] its centre;
    `size` MuJoCo's: box half-extents (3,) [m], sphere radius (1,) [m], capsule radius and
    half-length of its axis along its local z (2,) [m]; `quat` (4,) [w, x, y, z] its orientation."""

    kind: str
    pos: tuple[float, float, float]
    size: tuple[float, ...]
    quat: tuple[float, float, float, float] = (1.0, 0.0, 0.0, 0.0)
    name: str = ""

    def as_dict(self) -> dict[str, Any]:
        return {"type": self.kind, "pos": list(self.pos), "size": list(self.size), "quat": list(self.quat), "name": self.name}

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> Obstacle:
        return cls(d["type"], tuple(d["pos"]), tuple(d["size"]), tuple(d["quat"]), d.get("name", ""))


@dataclass(frozen=True)
class CollisionConfig:
    """Collision avoidance (the scenario's [collision] table), a velocity damper per checked
    pair within the detection distance (Faverjon and Tournassoud):

        d_dot >= -gain (d - safety_distance) / (detection_distance - safety_distance)

    avoidance: "on" | "off"; safety_distance d_s [m], the distance kept; detection_distance
    d_i [m] (> d_s), from which a pair is constrained; gain xi [m/s], the approach speed
    allowed at d_i (it falls linearly to 0 at d_s; below d_s the pair must separate)."""

    avoidance: str = "off"
    safety_distance: float = 0.01
    detection_distance: float = 0.05
    gain: float = 0.2

    @property
    def on(self) -> bool:
        return self.avoidance == "on"


def obstacle_name(i: int, ob: Obstacle) -> str:
    return ob.name or f"obstacle_{i}"


def checked_pairs(m: mujoco.MjModel) -> NDArray[np.int64]:
    """(P, 2) geom ids of every pair MuJoCo's collision detection may bring into contact, in
    the order of MuJoCo's own filter: compatible bits, different bodies not both fixed to the
    world, not a body and its parent (unless the parent is fixed to the world), not excluded."""
    weld = m.body_weldid
    parent_weld = weld[m.body_parentid[weld]]
    excluded = {int(s) for s in m.exclude_signature}
    filterparent = not (m.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_FILTERPARENT)
    geoms = [g for g in range(m.ngeom) if m.geom_contype[g] or m.geom_conaffinity[g]]
    out = []
    for i, g1 in enumerate(geoms):
        for g2 in geoms[i + 1:]:
            if not (m.geom_contype[g1] & m.geom_conaffinity[g2] or m.geom_contype[g2] & m.geom_conaffinity[g1]):
                continue
            b1, b2 = int(m.geom_bodyid[g1]), int(m.geom_bodyid[g2])
            w1, w2 = int(weld[b1]), int(weld[b2])
            if w1 == w2:  # the same body, or bodies welded together (both fixed to the world too)
                continue
            if filterparent and w1 and w2 and (w1 == parent_weld[w2] or w2 == parent_weld[w1]):
                continue
            lo, hi = min(b1, b2), max(b1, b2)
            if (lo << 16) + hi in excluded:
                continue
            out.append((g1, g2))
    return np.array(out, dtype=np.int64).reshape(-1, 2)


def pair_label(m: mujoco.MjModel, g1: int, g2: int) -> list[str]:
    return [m.geom(int(g1)).name or f"geom_{g1}", m.geom(int(g2)).name or f"geom_{g2}"]


def _radii(m: mujoco.MjModel, g: int) -> tuple[float, float]:
    """(bounding, inscribed) radius [m] of geom g about its centre; a plane's are 0 (its
    distance is the signed height along its normal)."""
    G = mujoco.mjtGeom
    kind, s = int(m.geom_type[g]), m.geom_size[g]
    if kind == G.mjGEOM_PLANE:
        return 0.0, 0.0
    if kind == G.mjGEOM_SPHERE:
        return float(s[0]), float(s[0])
    if kind == G.mjGEOM_CAPSULE:
        return float(s[0] + s[1]), float(s[0])
    if kind == G.mjGEOM_CYLINDER:
        return float(np.hypot(s[0], s[1])), float(min(s[0], s[1]))
    if kind == G.mjGEOM_BOX:
        return float(np.linalg.norm(s)), float(s.min())
    return float(m.geom_rbound[g]), 0.0


@dataclass
class Contact:
    """One stretch of contact (distance < 0) of a pair of geoms: times [s] of the first step in
    contact and of the first step out of it (None: still in contact at the end), and the
    smallest distance [m] over the stretch."""

    geoms: list[str]
    t_enter: float
    t_exit: float | None
    min_distance_m: float

    def as_dict(self) -> dict[str, Any]:
        return {"geoms": list(self.geoms), "t_enter": self.t_enter, "t_exit": self.t_exit, "min_distance_m": self.min_distance_m}


def segment_distance(p1: Array, q1: Array, p2: Array, q2: Array) -> Array:
    """Distance (...,) [m] between segments p1-q1 and p2-q2 (arrays (..., 3)), degenerate ones
    (points) included: the closest points of the two lines, clamped to the segments in turn
    (Ericson, Real-Time Collision Detection, 5.1.9)."""
    d1, d2, r = q1 - p1, q2 - p2, p1 - p2
    a, e, b, c, f = _dot(d1, d1), _dot(d2, d2), _dot(d1, d2), _dot(d1, r), _dot(d2, r)
    tiny = 1e-18
    safe_a, safe_e = np.where(a > tiny, a, 1.0), np.where(e > tiny, e, 1.0)
    denom = a * e - b * b
    s = np.where(denom > tiny, np.clip((b * f - c * e) / np.where(denom > tiny, denom, 1.0), 0.0, 1.0), 0.0)
    s = np.where(a > tiny, s, 0.0)
    t = np.where(e > tiny, (b * s + f) / safe_e, 0.0)
    # t outside [0, 1]: clamp it and recompute s for that end
    s = np.where(t < 0.0, np.clip(-c / safe_a, 0.0, 1.0), np.where(t > 1.0, np.clip((b - c) / safe_a, 0.0, 1.0), s))
    s = np.where(a > tiny, np.where(e > tiny, s, np.clip(-c / safe_a, 0.0, 1.0)), 0.0)  # p2-q2 a point: its foot on 1
    t = np.clip(t, 0.0, 1.0)
    gap = (p1 + d1 * s[..., None]) - (p2 + d2 * t[..., None])
    return np.sqrt(_dot(gap, gap))


def _dot(x: Array, y: Array) -> Array:
    """Row-wise dot products over the last axis (of three)."""
    return x[..., 0] * y[..., 0] + x[..., 1] * y[..., 1] + x[..., 2] * y[..., 2]


class Distances:
    """Measures the checked pairs of model `m` at given joint angles, with its own MjData."""

    def __init__(self, m: mujoco.MjModel) -> None:
        self.m = m
        self.d = mujoco.MjData(m)
        self.pairs = checked_pairs(m)
        r = np.array([_radii(m, g) for g in range(m.ngeom)]).reshape(-1, 2)
        self.rbound, self.rin = r[:, 0], r[:, 1]
        self.plane = np.array([int(m.geom_type[g]) == mujoco.mjtGeom.mjGEOM_PLANE for g in range(m.ngeom)], dtype=bool)
        self._fromto = np.zeros(6)
        G = mujoco.mjtGeom
        kind = m.geom_type
        round_ = np.isin(kind, (G.mjGEOM_CAPSULE, G.mjGEOM_SPHERE))
        p = self.pairs
        # Pairs measured in closed form (capsules and spheres, with each other or with a plane
        # as geom1); the rest (boxes, cylinders) by bounds and mj_geomDistance.
        self.closed = round_[p[:, 1]] & (round_[p[:, 0]] | self.plane[p[:, 0]])
        # The others with one round geom (a link against the base or an obstacle): bounded from
        # the round geom's axis to the other's centre, far tighter than centre to centre.
        self.mixed = ~self.closed & (round_[p[:, 0]] ^ round_[p[:, 1]]) & ~self.plane[p[:, 0]]
        self._round = round_
        self.box_pairs = self.mixed & ((kind[p[:, 0]] == G.mjGEOM_BOX) | (kind[p[:, 1]] == G.mjGEOM_BOX))
        self.size = m.geom_size.copy()
        self.half = np.where(kind == G.mjGEOM_CAPSULE, m.geom_size[:, 1], 0.0)
        self.radius = m.geom_size[:, 0].copy()
        self.reach = geom_reach(m, self.rbound)

    def distance(self, g1: int, g2: int, fromto: Array | None = None) -> float:
        """Signed distance [m] of geoms g1, g2 at the current kinematics, up to REPORT_RANGE;
        `fromto` (6,) receives the witness points on g1 and g2."""
        return float(mujoco.mj_geomDistance(self.m, self.d, int(g1), int(g2), REPORT_RANGE,
                                            self._fromto if fromto is None else fromto))

    def bounds(self, xpos: Array, zaxis: Array, cols: NDArray[np.intp] | None = None) -> tuple[Array, Array]:
        """(lower, upper) bounds (N, C) [m] of the distances of pairs `cols` (C indices into
        `pairs`; default all), from the geoms' centres xpos (N, ngeom, 3) [m] and local z axes
        zaxis (N, ngeom, 3) at N steps."""
        cols = np.arange(len(self.pairs)) if cols is None else cols
        p, mixed = self.pairs[cols], self.mixed[cols]
        c1, c2 = xpos[:, p[:, 0]], xpos[:, p[:, 1]]
        diff = c2 - c1
        gap = np.sqrt(_dot(diff, diff))
        plane = self.plane[p[:, 0]]  # a plane is geom1 (the floor comes first): geom2's height
        if plane.any():
            gap[:, plane] = _dot(diff[:, plane], zaxis[:, p[plane, 0]])
        lo = gap - self.rbound[p[:, 0]] - self.rbound[p[:, 1]]
        hi = gap - self.rin[p[:, 0]] - self.rin[p[:, 1]]
        if mixed.any():
            q = p[mixed]
            first_round = self._round[q[:, 0]]
            rg = np.where(first_round, q[:, 0], q[:, 1])  # the round geom and the other
            og = np.where(first_round, q[:, 1], q[:, 0])
            ax = zaxis[:, rg] * self.half[rg][:, None]
            c, o = xpos[:, rg], xpos[:, og]
            axis_gap = segment_distance(c - ax, c + ax, o, o) - self.radius[rg]
            lo[:, mixed] = axis_gap - self.rbound[og]
            hi[:, mixed] = axis_gap - self.rin[og]
        return lo, hi

    def _box_bounds(self, xpos: Array, xmat: Array, lo: Array, hi: Array, cols: NDArray[np.intp] | None = None) -> None:
        """Tighten, in place, the bounds of round geoms against boxes (a table is large: its
        bounding sphere says little): with e the distance from the round geom's centre to the
        box, the pair's distance lies in [e - half-length - r, e - r] (exact for a sphere)."""
        cols = np.arange(len(self.pairs)) if cols is None else cols
        js = np.flatnonzero(self.box_pairs[cols])  # columns of lo, hi
        if not len(js):
            return
        q = self.pairs[cols[js]]
        first_round = self._round[q[:, 0]]
        rg = np.where(first_round, q[:, 0], q[:, 1])
        bg = np.where(first_round, q[:, 1], q[:, 0])
        R = xmat[:, bg].reshape(len(xpos), len(js), 3, 3)
        local = np.einsum("kpji,kpj->kpi", R, xpos[:, rg] - xpos[:, bg])  # in the box's frame
        out = np.maximum(np.abs(local) - self.size[bg], 0.0)
        e = np.sqrt(_dot(out, out))
        inside = np.all(out == 0.0, axis=2)
        e = np.where(inside, -np.min(self.size[bg] - np.abs(local), axis=2), e)
        lo[:, js] = np.maximum(lo[:, js], e - self.half[rg] - self.radius[rg])
        hi[:, js] = np.minimum(hi[:, js], e - self.radius[rg])

    def needed(self, q: Array, xpos: Array, zaxis: Array, xmat: Array) -> NDArray[np.intp]:
        """The pairs (indices into `pairs`) that can be a candidate of `_sweep_block` (lower bound
        below the step's smallest upper bound, or below zero) at some of the steps q (n, 6), with
        the geoms' poses xpos, zaxis (n, ngeom, 3), xmat (n, ngeom, 9) there.

        The bounds are taken at every STRIDE-th step only (a key step), and carried to the steps
        after it, up to the next, by the most any point of the two geoms can have moved: |dp| <=
        sum_j reach[g, j] |q_j - q_j(key)| (`_reach`). Each bound is a distance between points,
        segments or a box of the two geoms, or a min or max of such, so it moves no more than
        its geoms' points do. A pair whose lower bound, so lowered, stays above every pair's
        upper bound so raised, and above zero, is no candidate anywhere in the stretch: its
        bounds are not computed, and the candidates, so the measured distances, are the same."""
        P = len(self.pairs)
        if self.reach is None or len(q) <= STRIDE:
            return np.arange(P)
        key = np.arange(0, len(q), STRIDE)
        lo, hi = self.bounds(xpos[key], zaxis[key])
        self._box_bounds(xpos[key], xmat[key], lo, hi)
        moved = np.maximum.reduceat(np.abs(q[:, :6] - np.repeat(q[key, :6], STRIDE, axis=0)[:len(q)]), key, axis=0)
        # einsum, not @: a BLAS product would start OpenBLAS's threads, whose spinning slows
        # what the process does next on a busy machine
        delta = np.einsum("kj,pj->kp", moved, self.reach[self.pairs[:, 0]] + self.reach[self.pairs[:, 1]]) + MOTION_SLACK
        low = lo - delta
        can = (low <= (hi + delta).min(axis=1, keepdims=True)) | (low < 0.0)
        return np.flatnonzero(can.any(axis=0))

    def closed_form(self, xpos: Array, zaxis: Array, steps: NDArray[np.intp], cols: NDArray[np.intp]) -> Array:
        """Distances (M,) [m] of closed-form pairs `cols` (indices into `pairs`) at `steps` (M,):
        segment to segment minus the radii, or the lower end's height above the plane minus
        the radius."""
        g1, g2 = self.pairs[cols, 0], self.pairs[cols, 1]
        plane = self.plane[g1]
        ax1, ax2 = zaxis[steps, g1] * self.half[g1][:, None], zaxis[steps, g2] * self.half[g2][:, None]
        c1, c2 = xpos[steps, g1], xpos[steps, g2]
        out = segment_distance(c1 - ax1, c1 + ax1, c2 - ax2, c2 + ax2) - (self.radius[g1] * ~plane + self.radius[g2])
        if plane.any():
            n = zaxis[steps[plane], g1[plane]]
            h = _dot(c2[plane] - c1[plane], n)  # centre height, then the lower end's
            out[plane] = h - np.abs(_dot(ax2[plane], n)) - self.radius[g2[plane]]
        return out

    def at(self, q: Array) -> Array:
        """Every pair's distance (P,) [m] at joint angles q (6,) [rad], each measured (the
        reference `sweep` is tested against)."""
        self.d.qpos[:6] = q
        mujoco.mj_kinematics(self.m, self.d)
        return np.array([self.distance(a, b) for a, b in self.pairs])

    def sweep(self, q: Array) -> tuple[Array, Array]:
        """For joint angles q (N, 6): the clearance (N,) [m], and the distance (N, P) [m] of each
        pair where it was measured (those that could be the nearest or in contact), NaN elsewhere."""
        n, P = len(q), len(self.pairs)
        clearance = np.full(n, REPORT_RANGE)
        dist = np.full((n, P), np.nan)
        # in blocks of steps: the (steps, pairs, 3) temporaries then stay in cache (a 600 s run
        # all at once spends most of its time moving 240 MB arrays)
        for a in range(0, n if P else 0, SWEEP_BLOCK):
            clearance[a:a + SWEEP_BLOCK], dist[a:a + SWEEP_BLOCK] = self._sweep_block(q[a:a + SWEEP_BLOCK])
        return clearance, dist

    def _sweep_block(self, q: Array) -> tuple[Array, Array]:
        """`sweep` for one block of steps q (n, 6)."""
        n, P = len(q), len(self.pairs)
        clearance = np.full(n, REPORT_RANGE)
        dist = np.full((n, P), np.nan)
        m, d = self.m, self.d
        xpos, xmat = np.empty((n, m.ngeom, 3)), np.empty((n, m.ngeom, 9))
        qpos, geom_xpos, geom_xmat, kin = d.qpos, d.geom_xpos, d.geom_xmat, mujoco.mj_kinematics  # views, looked up once
        for k in range(n):
            qpos[:6] = q[k]
            kin(m, d)
            xpos[k] = geom_xpos
            xmat[k] = geom_xmat
        zaxis = np.ascontiguousarray(xmat[:, :, 2::3])  # column 2 of each row-major rotation, contiguous for the gathers below
        lo, hi = np.full((n, P), np.inf), np.full((n, P), np.inf)  # a pair left out: never a candidate
        cols = self.needed(q, xpos, zaxis, xmat)
        lo_c, hi_c = self.bounds(xpos, zaxis, cols)
        self._box_bounds(xpos, xmat, lo_c, hi_c, cols)
        lo[:, cols], hi[:, cols] = lo_c, hi_c
        # A pair whose lower bound exceeds a distance known at the step is neither the nearest
        # nor in contact: only the others are measured. That distance is the smaller of the
        # step's smallest upper bound and the exact distance of a seed, the closed-form pair
        # with the smallest lower bound (most often the nearest): the upper bounds of two links
        # are loose by their half-lengths, and the seed leaves far fewer pairs to measure. The
        # nearest pair and every pair in contact are measured either way, so the clearance and
        # the contacts are the same as with the upper bounds alone.
        closed = self.closed
        exact_cols = np.flatnonzero(closed)
        if len(exact_cols):
            rows = np.arange(n)
            seed = exact_cols[np.argmin(lo[:, exact_cols], axis=1)]
            seed_d = np.minimum(self.closed_form(xpos, zaxis, rows, seed), REPORT_RANGE)
            dist[rows, seed] = seed_d
            lo[rows, seed] = hi[rows, seed] = seed_d
        cand = (lo <= hi.min(axis=1, keepdims=True)) | (lo < 0.0)
        steps, cols = np.nonzero(cand & closed & np.isnan(dist))
        if len(steps):
            exact = np.minimum(self.closed_form(xpos, zaxis, steps, cols), REPORT_RANGE)
            dist[steps, cols] = exact
            lo[steps, cols] = hi[steps, cols] = exact
        upper = np.minimum(hi.min(axis=1), REPORT_RANGE)
        near = cand & ~closed & ((lo <= upper[:, None]) | (lo < 0.0))
        pairs, fromto, gd = self.pairs, self._fromto, mujoco.mj_geomDistance
        for step in np.flatnonzero(near.any(axis=1)):
            d.geom_xpos[:], d.geom_xmat[:] = xpos[step], xmat[step]  # all mj_geomDistance reads
            # Measured up to the step's bound only: farther, a pair is neither the nearest nor in
            # contact, and MuJoCo's convex distance gives up early.
            cap = max(float(upper[step]), 0.0) + 1e-9
            for j in np.flatnonzero(near[step]):
                x = gd(m, d, int(pairs[j, 0]), int(pairs[j, 1]), cap, fromto)
                if x < cap:
                    dist[step, j] = x
        measured = np.nan_to_num(dist, nan=np.inf).min(axis=1)
        np.minimum(clearance, measured, out=clearance)
        return clearance, dist


def contacts(t: Array, dist: Array, labels: list[list[str]]) -> list[Contact]:
    """The stretches with distance < 0 of each pair (columns of `dist` (N, P), NaN = not
    measured, i.e. not in contact), ordered by entry time; stretches less than MERGE_GAP_S
    apart are one."""
    out: list[Contact] = []
    inside = np.nan_to_num(dist, nan=REPORT_RANGE) < 0.0
    for j in np.flatnonzero(inside.any(axis=0)):
        edges = np.flatnonzero(np.diff(np.concatenate([[False], inside[:, j], [False]]).astype(np.int8)))
        runs: list[list[int]] = []
        for a, b in zip(edges[::2], edges[1::2]):
            if runs and t[a] - t[runs[-1][1] - 1] <= MERGE_GAP_S:
                runs[-1][1] = int(b)
            else:
                runs.append([int(a), int(b)])
        for a, b in runs:
            out.append(Contact(list(labels[j]), float(t[a]), float(t[b]) if b < len(t) else None, float(np.nanmin(dist[a:b, j]))))
    out.sort(key=lambda c: (c.t_enter, c.geoms))
    return out


def derive(m: mujoco.MjModel, t: Array, q: Array) -> tuple[Array, list[Contact]]:
    """The clearance (N,) [m] over the run and its contacts, from the recorded joint angles."""
    dist = Distances(m)
    clearance, per_pair = dist.sweep(q)
    labels = [pair_label(m, a, b) for a, b in dist.pairs]
    return clearance, contacts(t, per_pair, labels)


def collision_warnings(collisions: list[dict[str, Any]], rate_hz: float) -> list[dict[str, Any]]:
    """One warning per colliding pair of geoms, at its first contact (the summary's `warnings`,
    {kind, step, t, message} like the run's other warnings): a run that collides completes."""
    out = []
    seen: dict[tuple[str, ...], list[dict[str, Any]]] = {}
    for c in collisions:
        seen.setdefault(tuple(c["geoms"]), []).append(c)
    for geoms, cs in seen.items():
        depth = -min(c["min_distance_m"] for c in cs)
        t = float(cs[0]["t_enter"])
        out.append({"kind": "collision", "step": int(round(t * rate_hz)), "t": t,
                    "message": f"collision: {geoms[0]} and {geoms[1]} in contact {len(cs)} time(s), first at t = {t:.3f} s, "
                               f"up to {depth * 1e3:.1f} mm deep"})
    out.sort(key=lambda w: (w["step"], w["message"]))
    return out
