"""Path timing's per-step work (the method: law.py), as two calls around the control law and
the solver:

    prior = step.reference()           # the plan's row at u = s / dt, the control law's twist
                                       # on it (into the law's v); qff, the planned joint
                                       # velocity (None where nothing is planned)
    solve(J, v, q, prior)              # the total command, every limit of the solver on it
    done = step.finish(res.status)     # the guard, u and s_dot logged, the next ones; the servo lead

The planned motion is the solver's prior (solvers/base.py), not a command added after it: the
solver returns prior + its answer to the rest of the twist, and its limits (speed, acceleration
window, position limits, collision rows) hold on that total. Where a limit binds, the total
carries less of the planned motion than planned, and s_dot slows by that fraction (`finish`):
the plan is corrected online, the limit does not give way.

`finish` returns True when the path's end is reached (the step's u and s_dot are logged, the
next are not computed). With a servo model (`servo`), `lead` (6,) [rad/s] is what the velocity
servo needs on top of the command to follow the planned acceleration without lag (servo.py);
the loop sends qdot + lead, within the speed limits, to the actuators; the command itself is
qdot. The calls are closures over preallocated arrays, so a step allocates no array data.
"""

from __future__ import annotations

import operator
from collections.abc import Callable
from math import sqrt
from typing import Any

import mujoco
import numpy as np

from ..rotations import Array
from ..solvers.base import Status
from ..solvers.qp_limits import BRAKE_FRACTION, PositionLimit
from . import law
from .servo import ROWS, Servo, second_derivative, terms

__all__ = ["PathStep", "Servo"]

# The fraction of the planned motion the command may lose to a limit before s_dot slows, and the
# planned speed [rad/s] (largest joint) below which the fraction is not measured (there the
# feedback is most of the command, and the lag correction acts).
PROGRESS_MIN = 0.98
PROGRESS_SPEED = 0.05
# The solver statuses that say one of its limits bound (solvers/base.py: SCALED, SLOWED, ACCEL,
# LIMITED); qp's box and rows leave no status, there the lag correction acts.
LIMIT_STATUSES = frozenset((int(Status.SCALED), int(Status.SLOWED), int(Status.ACCEL), int(Status.LIMITED)))
# The statuses of a command held by a limit on the position (rows, the box): no lead there.
HELD_STATUSES = frozenset((int(Status.SLOWED), int(Status.RELAXED), int(Status.LIMITED)))


def _by_status(statuses: frozenset[int]) -> list[bool]:
    """A list indexed by status, True for `statuses`: no enum hash a step."""
    return [x in statuses for x in range(max(Status) + 1)]


def solver_box(limits: Any, params: Any) -> PositionLimit | None:
    """The position-limit box a solver keeps (its limit_gain and limit_margin, braking at
    BRAKE_FRACTION a_max), for the lead; None for a solver with none (position_limits off)."""
    if not hasattr(params, "limit_gain") or getattr(params, "position_limits", "on") != "on":
        return None
    brake = None if limits.acceleration is None else BRAKE_FRACTION * np.asarray(limits.acceleration, float)
    return PositionLimit(limits.lower, limits.upper, params.limit_gain, params.limit_margin, brake)


class PathStep:
    """The per-step state of path timing for one run: plan `plan`, speed limits vmax (6,)
    [rad/s], acceleration limits amax (6,) [rad/s^2] or None, position gain kq [1/s] of the
    joint-space feedback, control period dt [s]; bound to the arrays it reads and writes every
    step: q (6,) [rad] the measured joints, e (6,) the law's error, qdot (6,) the solver's
    result (guarded in place); twist(p_d, conj_q_d, v_d, s) the control law's (ControlLaw.
    twist_scaled: its v_d is the path's twist per unit s_dot).

    servo: a `Servo` for the lead (servo.py), its terms made here on the plan's samples; zero
    where nothing is planned. The actuators get qdot + lead, clamped to the speed limits (their
    ctrlrange: the limit does not give way). Without it the servo trails the planned speed
    by M qdd / kv and each held command by qdd dt / 2 (what this costs in path deviation:
    docs/path-timing.md). The lead is not the solver's, so it is zero in a step where a limit
    the solver keeps on the position held the command (status SLOWED, RELAXED or LIMITED) or
    where `rows` (the solver's collision rows, with their `active` count) has a pair within
    its detection distance: there the command alone goes to the actuators. With `box` (the
    solver's position-limit box, qp_limits.PositionLimit) the lead is also cut so that
    qdot + lead stays inside the box at q, unless the solver found q where the box holds
    +-vmax (`finish`'s box_clear, SolverResult.box_clear) or q is in that zone
    (PositionLimit.clear_within; tested here only when the solver did not say).

    After the run, u_log[:n] and sd_log[:n] hold u = s / dt and s_dot of each step."""

    def __init__(self, plan: law.Plan, vmax: Array, amax: Array | None, kq: float, dt: float, *, q: Array,
                 e: Array, qdot: Array, twist: Callable[[Array, Array, Array, float], Array], servo: Servo | None = None,
                 rows: Any = None, box: PositionLimit | None = None,
                 solver_keeps_limits: bool = False) -> None:
        self.table, self.slope = plan.table, plan.slope
        self.plan_sd, self.plan_feed = plan.s_dot, plan.feed
        # the planned s_dot and joint path at the plan's own samples, in grid units u = s / dt
        # (a plan without them: the grid's)
        if plan.profile_s is not None and plan.profile_sd is not None and plan.profile_joints is not None \
                and plan.profile_feed is not None:
            self.prof_u, self.prof_sd = np.asarray(plan.profile_s, float) / dt, np.asarray(plan.profile_sd, float)
            self.prof_joints, self.prof_feed = np.asarray(plan.profile_joints, float), np.asarray(plan.profile_feed, float)
        else:
            self.prof_u, self.prof_sd = np.arange(len(plan.s_dot), dtype=float), np.asarray(plan.s_dot, float)
            self.prof_joints, self.prof_feed = plan.table[:, 13:25], np.asarray(plan.feed, float)
        self.servo, self.twist, self.rows, self.box = servo, twist, rows, box
        self.q, self.e, self.qdot = q, e, qdot
        self.qff = np.zeros(6)
        self.lead = np.zeros(6)
        self.vmax = vmax = np.asarray(vmax, float)
        self.inv_v = 1.0 / vmax
        self.accel = amax is not None
        self.inv_da = 1.0 / (np.asarray(amax, float) * dt) if amax is not None else np.zeros(6)
        # |x|_2 below the smallest limit: every joint within its own (the cheap test first)
        self.v_ok = float(vmax.min()) * (1.0 - 1e-9)
        self.a_ok = 1.0 / float(self.inv_da.max()) * (1.0 - 1e-9) if self.accel else float("inf")
        self.u_log, self.sd_log = [0.0] * plan.max_steps, [0.0] * plan.max_steps  # lists: a cheaper store a step
        self.u_end = float(len(plan.table) - 1)
        self.kq, self.dsd, self.dt = float(kq), law.S_DDOT_MAX * dt, dt
        lag_scale = max(1.0, dt / law.LAG_PERIOD)  # a held command leaves errors ~ dt: the lag thresholds grow with it
        self.lag_p, self.lag_r = 1.0 / (law.LAG_POSITION * lag_scale), 1.0 / (law.LAG_ROTATION * lag_scale)
        self.sd_min = law.S_DOT_MIN
        # a feasible scripted timing needs no guard, nor a solver that keeps the speed and
        # acceleration limits on the total (prior included) itself
        self.guarded = not plan.feasible_at_nominal and not solver_keeps_limits
        for a in ("table", "slope", "plan_sd", "plan_feed", "q", "e", "qdot"):
            x = getattr(self, a)
            if x.dtype != np.float64 or not x.flags.c_contiguous:
                raise ValueError(f"{a} must be a C-contiguous float64 array")
        self.reference, self.finish = self._calls()


    def _table(self) -> tuple[Array, Array, Array, Array, Array]:
        """One table for the step, on the union of the nominal grid and the plan's samples (u
        increasing): rows [the reference (law.COLUMNS p, quat_conj, twist) | q' | kq q | the
        lead's terms (servo.ROWS x 6, with a servo)], each part linear between its own samples
        (the reference between grid points, the joint path between the plan's), so that one
        interpolation a step serves both; with the change per grid unit to the next row, the
        planned s_dot^2 at each row and whether the interval from it is fed forward."""
        rows = np.array(self.prof_joints, dtype=np.float64)
        pu = self.prof_u
        if self.servo is not None:
            qp, q = rows[:, :6], rows[:, 6:12]
            qpp = second_derivative(qp, pu * self.dt, self.prof_feed)
            rows = np.concatenate([rows, terms(self.servo, q, qp, qpp, self.dt)], axis=1)
        rows[:, 6:12] *= self.kq  # then qff = q' s_dot + kq q(s) - kq q is two calls
        n = len(self.table)
        u = np.sort(np.concatenate([np.arange(n, dtype=np.float64), pu]))
        u = u[np.concatenate([[True], np.diff(u) > 1e-9])]  # a sample within 1e-9 of a grid point is that point
        i = np.minimum(np.floor(u + 1e-9).astype(int), n - 1)
        cart = self.table[i, :13] + (u - i)[:, None] * self.slope[i, :13]
        j = np.clip(np.searchsorted(pu, u + 1e-9, side="right") - 1, 0, len(pu) - 1)
        dpu = np.diff(pu)
        step_u = np.where(dpu > 0, dpu, 1.0)
        jslope = np.zeros_like(rows)
        jslope[:-1] = np.diff(rows, axis=0) / step_u[:, None]
        # TOPP-RA's s_ddot is constant per interval: s_dot^2 is linear in s there (linear s_dot
        # would crawl where the profile dips toward 0: 0.2 s lost at a twist's velocity step)
        sd2 = self.prof_sd ** 2
        sd2_slope = np.append(np.diff(sd2) / step_u, 0.0)
        table = np.ascontiguousarray(np.concatenate([cart, rows[j] + (u - pu[j])[:, None] * jslope[j]], axis=1))
        slope = np.zeros_like(table)
        slope[:-1] = np.diff(table, axis=0) / np.diff(u)[:, None]
        return u, table, slope, np.maximum(sd2[j] + (u - pu[j]) * sd2_slope[j], 0.0), self.prof_feed[j] > 0

    def _calls(self) -> tuple[Callable[[], Array | None], Callable[..., bool]]:
        """The two per-step calls, as closures over the step's arrays and scalars."""
        u_t, table, slope, sd2, feed = self._table()
        ut, tab, tslope, psd2, pfeed = u_t.tolist(), list(table), list(slope), sd2.tolist(), feed.tolist()
        psd2_slope = (np.diff(sd2) / np.diff(u_t)).tolist() + [0.0]
        last, u_path = len(ut) - 1, float(self.prof_u[-1])
        self.ref = ref = np.zeros(table.shape[1])  # the row at u; law.COLUMNS' first
        c = law.COLUMNS
        self.ref_p, self.ref_q, self.ref_v = (ref[slice(*c[k])] for k in ("p", "quat_conj", "twist"))
        ref_v, ref_vp, ref_qp, ref_kqq = self.ref_v, self.ref_v[:3], ref[13:19], ref[19:25]
        q, qdot, e, twist = self.q, self.qdot, self.e, self.twist
        ref_p, ref_q = self.ref_p, self.ref_q
        e_p, e_r = e[:3], e[3:]
        qff, prev, dq, t, rate = self.qff, np.zeros(6), np.zeros(6), np.zeros(6), np.zeros(6)
        inv_v, inv_da, v_ok, a_ok, accel, guarded = self.inv_v, self.inv_da, self.v_ok, self.a_ok, self.accel, self.guarded
        u_log, sd_log, u_end, kq, inv_dt = self.u_log, self.sd_log, self.u_end, self.kq, 1.0 / self.dt
        lag_p2, lag_r2, sd_min, dsd = self.lag_p ** 2, self.lag_r ** 2, self.sd_min, self.dsd
        lag_max2 = max(lag_p2, lag_r2)
        limit_status, held = _by_status(LIMIT_STATUSES), _by_status(HELD_STATUSES)
        norm, sub, add, scl, mul, copy = mujoco.mju_norm, mujoco.mju_sub, mujoco.mju_add, mujoco.mju_scl, np.multiply, mujoco.mju_copy
        add_scl, add_to_scl, dot, mul_t = mujoco.mju_addScl, mujoco.mju_addToScl, mujoco.mju_dot, mujoco.mju_mulMatTVec
        lead, srv, rows = self.lead, self.servo is not None, self.rows
        box = self.box
        clear_lo: list[float] = []
        clear_hi: list[float] = []
        if box is not None:  # where the box holds +-vmax
            clear_lo, clear_hi = (x.tolist() for x in box.clear_within(self.vmax))
        lo_t, hi_t = np.zeros(6), np.zeros(6)
        le = operator.le
        minimum, maximum = np.minimum, np.maximum
        lead_terms = ref[25:25 + ROWS * 6].reshape(ROWS, 6) if srv else np.zeros((ROWS, 6))
        w = np.zeros(ROWS)  # the terms' factors: s_dot'^2, s_ddot, s_dot, 1
        w[3] = 1.0
        # the step's scalars: u = s / dt, s_dot, the step count, the table's row at or before
        # u (u only moves forward), whether the step feeds forward, the guard's ratio
        u, sd, k, j, fed, ratio = 0.0, float(self.plan_sd[0]), 0, 0, False, 1.0

        def reference() -> Array | None:
            nonlocal j, fed
            while j < last and ut[j + 1] <= u:
                j += 1
            add_scl(ref, tab[j], tslope[j], u - ut[j])
            twist(ref_p, ref_q, ref_v, sd)
            fed = pfeed[j]
            if not fed:
                return None
            add_scl(qff, ref_kqq, q, -kq)
            add_to_scl(qff, ref_qp, sd)
            return qff

        def guard() -> float:
            r = 1.0
            if not norm(qdot) <= v_ok:
                r = max(1.0, max(map(abs, mul(qdot, inv_v, out=t).tolist())))
                if r > 1.0:
                    scl(qdot, qdot, 1.0 / r)
            if accel:
                sub(dq, qdot, prev)
                if not norm(dq) <= a_ok:
                    ra = max(map(abs, mul(dq, inv_da, out=t).tolist()))
                    if ra > 1.0:
                        scl(dq, dq, 1.0 / ra)
                        add(qdot, prev, dq)
            copy(prev, qdot)
            return r

        def finish(status: int = 0, box_clear: bool = True) -> bool:
            nonlocal u, sd, k, ratio
            if guarded:
                ratio = guard()
            u_log[k], sd_log[k] = u, sd
            k += 1
            if u >= u_end:
                if srv:
                    lead.fill(0.0)
                return True
            # past the plan's last sample (the grid ends up to a step after the path) the
            # reference holds still: nothing to slow for (its s_dot there would be crawled)
            target = sqrt(max(psd2[j] + (u - ut[j]) * psd2_slope[j], 0.0)) if u < u_path else 1.0
            if fed:
                # the position error across the path (behind or ahead along it is timing, which
                # the feedback catches up; across it the arm is leaving the path), squared:
                # |e_cross|^2 = |e_p|^2 - (e_p . v)^2 / |v|^2 (v the path's direction, its twist per
                # unit s_dot); not needed while |e| is below
                # both thresholds (|e_cross| <= |e_p|)
                if dot(e, e) * lag_max2 > 1.0:
                    vt2, ep2 = dot(ref_vp, ref_vp), dot(e_p, e_p)
                    if vt2 > 1e-12:
                        ev = dot(e_p, ref_vp)
                        ep2 = max(ep2 - ev * ev / vt2, 0.0)
                    lag2 = max(ep2 * lag_p2, dot(e_r, e_r) * lag_r2)
                    if lag2 > 1.0:
                        target /= sqrt(lag2)
                if ratio > 1.0:
                    target = min(target, sd / ratio)
                # the fraction of the planned rate q'(s) s_dot the command carries where a limit bound
                if ratio > 1.0 or limit_status[status]:
                    scl(rate, ref_qp, sd)
                    r2 = dot(rate, rate)
                    if r2 > PROGRESS_SPEED * PROGRESS_SPEED:
                        progress = dot(qdot, rate) / r2
                        if progress < PROGRESS_MIN:
                            target = min(target, sd * max(progress, 0.0))
            # within [S_DOT_MIN, 1] and S_DDOT_MAX dt of s_dot (comparisons: no builtin calls)
            sd_next = target if target > sd_min else sd_min
            if sd_next < sd - dsd:
                sd_next = sd - dsd
            elif sd_next > sd + dsd:
                sd_next = sd + dsd
            if sd_next > 1.0:
                sd_next = 1.0
            if srv:
                if fed and not held[status] and not (rows is not None and rows.active):  # servo.py: E s_dot'^2 + B s_ddot + C s_dot + R
                    w[0], w[1], w[2] = sd_next * sd_next, (sd_next - sd) * inv_dt, sd
                    mul_t(lead, lead_terms, w)
                    if box is not None and not box_clear and not (
                            all(map(le, clear_lo, ql := q.tolist())) and all(map(le, ql, clear_hi))):
                        b = box.box(q, qdot)  # (2, 6): qdot + lead within it
                        sub(lo_t, b[0], qdot)
                        sub(hi_t, b[1], qdot)
                        minimum(lead, hi_t, out=lead)
                        maximum(lead, lo_t, out=lead)
                else:
                    lead.fill(0.0)
            sd = sd_next
            u += sd_next
            if u > u_end:
                u = u_end
            return False

        return reference, finish
