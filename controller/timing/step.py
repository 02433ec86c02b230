"""Path timing's per-step work (the method: law.py), as three calls around the control law
and the solver:

    step.reference()                   # ref: the plan's row at u = s / dt, its twist x s_dot
    v = twist(step.ref_p, step.ref_q, step.ref_v)
    prior = step.feed()                # qff, the planned joint velocity (None where nothing is planned)
    solve(J, v, q, prior)              # the total command, every limit of the solver on it
    done = step.finish(res.status)     # the guard, u and s_dot logged, the next ones; the servo lead

The planned motion is the solver's prior (solvers/base.py), not a command added after it: the
solver returns prior + its answer to the rest of the twist, and its limits (speed, acceleration
window, position limits, collision rows) hold on that total. Where a limit binds, the total
carries less of the planned motion than planned, and s_dot slows by that fraction (`finish`):
the plan is corrected online, the limit does not give way.

`finish` returns True when the path's end is reached (the step's u and s_dot are logged, the
next are not computed). With a servo model (`servo`), `lead` (6,) [rad/s] is what the velocity
servo needs on top of the command to follow the planned acceleration without lag (see
`PathStep`); the loop sends qdot + lead to the actuators, the command itself is qdot. The calls
are closures over preallocated arrays, so a step allocates no array data.
"""

from __future__ import annotations

from bisect import bisect_right
from collections.abc import Callable
from dataclasses import dataclass
from math import sqrt

import mujoco
import numpy as np

from ..rotations import Array
from ..solvers.base import Status
from . import law

# The fraction of the planned motion the command may lose to a limit before s_dot slows, and the
# planned speed [rad/s] (largest joint) below which the fraction is not measured (there the
# feedback is most of the command, and the lag correction acts).
PROGRESS_MIN = 0.98
PROGRESS_SPEED = 0.05
# The solver statuses that say one of its limits bound (solvers/base.py: SCALED, SLOWED, ACCEL,
# LIMITED); qp's box and rows leave no status, there the lag correction acts.
LIMIT_STATUSES = frozenset((int(Status.SCALED), int(Status.SLOWED), int(Status.ACCEL), int(Status.LIMITED)))


@dataclass
class _Scalars:
    """The step's scalars, shared by its three calls."""

    u: float = 0.0
    s_dot: float = 1.0
    ratio: float = 1.0
    k: int = 0
    i: int = 0
    j: int = 0  # the plan's sample at or before u
    feed: bool = False


@dataclass(frozen=True)
class Servo:
    """The velocity servo of the arm's actuators, for the lead: `m`, `d` the MjModel and MjData
    (the joint-space inertia M(q) and the bias forces of the step, computed by mj_step1), kv
    (6,) [N m s/rad] the servos' gains, damping (6,) [N m s/rad] the joints' own damping."""

    m: mujoco.MjModel
    d: mujoco.MjData
    kv: Array
    damping: Array


class PathStep:
    """The per-step state of path timing for one run: plan `plan`, speed limits vmax (6,)
    [rad/s], acceleration limits amax (6,) [rad/s^2] or None, position gain kq [1/s] of the
    joint-space feedback, control period dt [s]; bound to the arrays it reads and writes every
    step: q (6,) [rad] the measured joints, e (6,) the law's error, qdot (6,) the solver's
    result (guarded in place).

    servo: a `Servo` for the lead, the servo's model inverted: a velocity servo
    M qdd + c(q, qd) = kv (ctrl - qd) - D qd (gravity compensated by the model's gravcomp, c
    the Coriolis and centrifugal forces, MuJoCo's qfrc_bias less qfrc_gravcomp) accelerates at
    the planned qdd_plan with ctrl = qd_plan + lead,

        lead = (M(q) qdd_plan + D qd_plan + c(q, qd)) / kv,

    qdd_plan the planned joint acceleration over the next step, (q'(s') s_dot' - q'(s) s_dot) / dt;
    zero where nothing is planned. The actuators get qdot + lead clipped to the speed limits
    (the loop clips: the limit does not give way). Without it the
    servo trails the planned speed by M qdd / kv (what this costs in path deviation:
    docs/path-timing.md).

    After the run, u_log[:n] and sd_log[:n] hold u = s / dt and s_dot of each step."""

    def __init__(self, plan: law.Plan, vmax: Array, amax: Array | None, kq: float, dt: float, *, q: Array,
                 e: Array, qdot: Array, servo: Servo | None = None,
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
        self.ref = np.zeros(law.WIDTH)
        c = law.COLUMNS
        self.ref_p, self.ref_q, self.ref_v = (self.ref[slice(*c[k])] for k in ("p", "quat_conj", "twist"))
        self.jref = np.zeros(12)  # [q'(s) | q(s)] from the plan's samples
        self.ref_qp, self.ref_joints = self.jref[:6], self.jref[6:]
        self.q, self.e, self.qdot = q, e, qdot
        self.qff, self.qfb, self.prev, self.d = (np.zeros(6) for _ in range(4))
        self.lead = np.zeros(6)
        self.servo = servo
        self.vmax = vmax = np.asarray(vmax, float)
        self.inv_v = 1.0 / vmax
        self.accel = amax is not None
        self.inv_da = 1.0 / (np.asarray(amax, float) * dt) if amax is not None else np.zeros(6)
        # |x|_2 below the smallest limit: every joint within its own (the cheap test first)
        self.v_ok = float(vmax.min()) * (1.0 - 1e-9)
        self.a_ok = 1.0 / float(self.inv_da.max()) * (1.0 - 1e-9) if self.accel else float("inf")
        self.u_log, self.sd_log = np.zeros(plan.max_steps), np.zeros(plan.max_steps)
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
        self.reference, self.feed, self.finish = self._calls()

    def _calls(self) -> tuple[Callable[[], None], Callable[[], Array | None], Callable[..., bool]]:
        """The three per-step calls, as closures over the step's arrays and scalars."""
        tab, slope, plan_sd = list(self.table), list(self.slope), self.plan_sd.tolist()
        ref, ref_v, ref_qp, ref_joints = self.ref, self.ref_v, self.ref_qp, self.ref_joints
        q, qdot, e_p, e_r = self.q, self.qdot, self.e[:3], self.e[3:]
        qff, qfb, prev, d, t = self.qff, self.qfb, self.prev, self.d, np.zeros(6)
        inv_v, inv_da, v_ok, a_ok, accel, guarded = self.inv_v, self.inv_da, self.v_ok, self.a_ok, self.accel, self.guarded
        u_log, sd_log, u_end, kq, dt = self.u_log, self.sd_log, self.u_end, self.kq, self.dt
        lag_p2, lag_r2, sd_min, dsd = self.lag_p ** 2, self.lag_r ** 2, self.sd_min, self.dsd
        pu = self.prof_u.tolist()
        dpu = np.diff(self.prof_u)
        step_u = np.where(dpu > 0, dpu, 1.0)
        # TOPP-RA's s_ddot is constant per interval: s_dot^2 is linear in s there (linear s_dot
        # would crawl where the profile dips toward 0: 0.2 s lost at a twist's velocity step)
        psd2 = (self.prof_sd ** 2).tolist()
        pslope = (np.diff(self.prof_sd ** 2) / step_u).tolist() + [0.0]
        jrows = np.ascontiguousarray(self.prof_joints, dtype=np.float64)
        jslope_a = np.zeros_like(jrows)
        jslope_a[:-1] = np.diff(jrows, axis=0) / step_u[:, None]
        jtab, jslope, pfeed = list(jrows), list(jslope_a), self.prof_feed.tolist()
        jref = self.jref
        last_p = len(pu) - 1
        pu_last = pu[-1]
        limit_status = LIMIT_STATUSES
        norm, sub, add, scl, mul, copy = mujoco.mju_norm, mujoco.mju_sub, mujoco.mju_add, mujoco.mju_scl, np.multiply, mujoco.mju_copy
        add_scl, add_to, dot = mujoco.mju_addScl, mujoco.mju_addTo, mujoco.mju_dot
        ref_vp = self.ref_v[:3]
        rate, nxt = np.zeros(6), np.zeros(12)  # the planned rate q'(s) s_dot; the next step's [q' | q]
        nxt_qp = nxt[:6]
        lead, srv = self.lead, self.servo
        if srv is not None:
            m_, d_, kv_inv, damp = srv.m, srv.d, 1.0 / np.asarray(srv.kv, float), np.asarray(srv.damping, float)
            qdd, mqdd = np.zeros(6), np.zeros(6)
            mul_m = mujoco.mj_mulM
            bias, gcomp = d_.qfrc_bias[:6], d_.qfrc_gravcomp[:6]
        s = _Scalars(s_dot=float(plan_sd[0]))

        def reference() -> None:
            u, sd = s.u, s.s_dot
            s.i = i = int(u)
            add_scl(ref, tab[i], slope[i], u - i)
            if sd != 1.0:
                scl(ref_v, ref_v, sd)
            s.j = min(max(bisect_right(pu, u) - 1, 0), last_p)

        def feed() -> Array | None:
            j = s.j
            s.feed = fed = bool(pfeed[j])
            if fed:
                add_scl(jref, jtab[j], jslope[j], s.u - pu[j])
            if not fed:
                return None
            sub(qfb, ref_joints, q)
            scl(rate, ref_qp, s.s_dot)
            add_scl(qff, rate, qfb, kq)
            return qff

        def guard() -> float:
            ratio = 1.0
            if not norm(qdot) <= v_ok:
                ratio = max(1.0, max(map(abs, mul(qdot, inv_v, out=t).tolist())))
                if ratio > 1.0:
                    scl(qdot, qdot, 1.0 / ratio)
            if accel:
                sub(d, qdot, prev)
                if not norm(d) <= a_ok:
                    r = max(map(abs, mul(d, inv_da, out=t).tolist()))
                    if r > 1.0:
                        scl(d, d, 1.0 / r)
                        add(qdot, prev, d)
            copy(prev, qdot)
            return ratio

        def finish(status: int = 0) -> bool:
            fed = s.feed
            if guarded:
                s.ratio = guard()
            u, sd, k = s.u, s.s_dot, s.k
            u_log[k], sd_log[k] = u, sd
            s.k = k + 1
            if u >= u_end:
                if srv is not None:
                    lead[:] = 0.0
                return True
            j = s.j
            # past the plan's last sample (the grid ends up to a step after the path) the
            # reference holds still: nothing to slow for (its s_dot there would be crawled)
            target = sqrt(max(psd2[j] + (u - pu[j]) * pslope[j], 0.0)) if u < pu_last else 1.0
            if fed:
                # the position error across the path (behind or ahead along it is timing, which
                # the feedback catches up; across it the arm is leaving the path), squared:
                # |e_cross|^2 = |e_p|^2 - (e_p . v)^2 / |v|^2
                vt2, ep2 = dot(ref_vp, ref_vp), dot(e_p, e_p)
                if vt2 > 1e-12:
                    ev = dot(e_p, ref_vp)
                    ep2 = max(ep2 - ev * ev / vt2, 0.0)
                lag2 = max(ep2 * lag_p2, dot(e_r, e_r) * lag_r2)
                if lag2 > 1.0:
                    target /= sqrt(lag2)
                if s.ratio > 1.0:
                    target = min(target, sd / s.ratio)
                # the fraction of the planned rate the command carries where a limit bound
                if s.ratio > 1.0 or status in limit_status:
                    r2 = dot(rate, rate)
                    if r2 > PROGRESS_SPEED * PROGRESS_SPEED:
                        progress = dot(qdot, rate) / r2
                        if progress < PROGRESS_MIN:
                            target = min(target, sd * max(progress, 0.0))
            target = max(target, sd_min)
            s.s_dot = sd_next = min(max(target, sd - dsd), sd + dsd, 1.0)
            s.u = u_next = min(u + sd_next, u_end)
            if srv is not None:
                jn = min(max(bisect_right(pu, u_next) - 1, 0), last_p)
                if fed and pfeed[jn]:
                    # the planned acceleration over the next step: (q'(s') s_dot' - q'(s) s_dot) / dt
                    add_scl(nxt, jtab[jn], jslope[jn], u_next - pu[jn])
                    scl(qdd, nxt_qp, sd_next)
                    sub(qdd, qdd, rate)
                    scl(qdd, qdd, 1.0 / dt)
                    mul_m(m_, d_, mqdd, qdd)
                    mul(damp, rate, out=t)
                    add_to(mqdd, t)
                    add_to(mqdd, bias)
                    sub(mqdd, mqdd, gcomp)
                    mul(mqdd, kv_inv, out=lead)
                else:
                    lead[:] = 0.0
            return False

        return reference, feed, finish
