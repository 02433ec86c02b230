"""Path timing in the loop: a planned s_dot, corrected online, and the planned joint motion fed
forward.

Method: online trajectory time scaling in the manner of Dahl and Nielsen ("Torque-limited path
following by on-line trajectory time scaling", IEEE T-RA 6(5), 1990): the path is fixed, its
timing is a state of the controller, and it is slowed online when the actuators cannot
follow. The nominal s_dot(s) comes from TOPP-RA (Pham and Pham 2018, see `topp`) on the joint
path of closed-form IK (`jointpath`), computed once before the loop; a purely reactive s_dot
cannot brake in time under acceleration limits, a planned one has braked before the hard part.

Before the loop (`plan`), on the run's nominal step grid s_k = k dt (the clock-timing targets):
  - a table of the reference at the grid points: position, conjugate orientation, twist per
    unit s_dot, the joint path's rate q'(s) (central differences), interpolated linearly
    between them;
  - the planned s_dot at the grid points, each the smallest of TOPP-RA's s_dot over the two
    intervals that meet there, linear in between; computed with the speed limits times
    PLAN_MARGIN and the acceleration limits times `accel_margin` so that the feedback has
    headroom, within the solvers' position-limit box; 1 where the path is out of reach
    (nothing can be planned there).
Each step (step.py):
  1. the reference at s, interpolated: p_d, q_d, v_d s_dot;
  2. where the path is in reach, the planned joint motion qdot_ff = q'(s) s_dot + k_p (q(s) - q)
     (its rate, and the position gain k_p on the error to the joint path at s) is the solver's
     prior (solvers/base.py): the solver returns the total command, prior plus its answer to
     the rest of the twist v - J qdot_ff, and every limit it keeps holds on that total. The
     joint-space term matters near a singularity: there a damped solver cannot correct an
     error along the weak direction (it is what the damping holds back), and the joint path
     can;
  3. the guard, for a solver that does not keep them itself: the total command within the
     speed limits (uniform scaling, direction kept) and the acceleration limits (the change
     scaled, direction kept), as the closed-form solvers' safety step does;
  4. the next s_dot: the planned one, reduced where the arm falls behind (the position error
     above LAG_POSITION or the orientation error above LAG_ROTATION: divided by the ratio) or
     where the guard had to scale the speed (divided by its ratio) or a limit of the solver cut
     the planned motion (by the fraction it carried), never below S_DOT_MIN (it
     never stalls: at an exact singularity the damping carries the arm through), and moved
     toward that target by at most S_DDOT_MAX dt per step (a bounded s_ddot).
When the scripted timing is already feasible within the margins (circle), nothing is planned
or fed forward: s_dot = 1 and the loop is clock timing's, step for step.

A run ends when s reaches the path's end, or after max_duration (MAX_FACTOR times the planned
duration plus MAX_EXTRA) with a stop reason that names where it was.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..kinematics import UR5, ArmParams, branch_of
from ..rotations import Array
from ..solvers.qp_limits import BRAKE_FRACTION, PositionLimit
from ..solvers.safety import SafetyParams
from ..trajectory import Samples, Trajectory
from . import jointpath, topp

S_DOT_MIN = 0.005  # [-] the slowest progress: 0.5 % of the scripted rate
S_DDOT_MAX = 20.0  # [1/s] the largest change of s_dot per second (0 -> 1 in 50 ms)
PLAN_MARGIN = 0.95  # the plan uses this fraction of the speed and acceleration limits
BOX_FLOOR = 0.02  # the plan's position-limit box never narrower than this fraction of vmax (`_position_box`)
LAG_POSITION = 1e-3  # [m] position error to the reference beyond which s_dot is reduced
LAG_ROTATION = 5e-3  # [rad] the same for orientation
LAG_PERIOD = 0.004  # [s] control periods above this scale both thresholds (x 2 at 125 Hz, x 10 at 25 Hz)
MAX_FACTOR, MAX_EXTRA = 2.0, 2.0  # the run's time limit: planned duration * 2 + 2 s
SNAP = 1e-6  # a planned s_dot within this of 1 is 1 (TOPP-RA's solution is 1 to ~1e-8)

# The reference table's columns: p (3), conj(q) (4), twist per unit s_dot (6), q' (6), the
# joint path q (6).
COLUMNS = {"p": (0, 3), "quat_conj": (3, 7), "twist": (7, 13), "qprime": (13, 19), "q": (19, 25)}
WIDTH = 25


@dataclass(frozen=True)
class Plan:
    """The path timing of one run, on the nominal grid of N steps (dt [s] apart).

    table (N, 25): the reference at grid point k (COLUMNS); slope (N, 25): its change to
    point k + 1 (0 on the last row); s_dot (N,) [-]
    the planned rate at grid point k (linear in between); feed (N,) [-] 1 where q' is fed forward (the path is in
    reach at both ends of the interval), else 0; feasible_at_nominal: the scripted timing is
    within the limits times PLAN_MARGIN (then s_dot = 1 and feed = 0 throughout);
    duration [s] the planned duration; max_steps the run's step limit."""

    table: Array
    slope: Array
    s_dot: Array
    feed: Array
    feasible_at_nominal: bool
    duration: float
    max_steps: int
    dt: float
    # (s_from, s_to [s], why) of the stretches that have no planned joint motion: not
    # followable (jointpath.REASONS) or not timed by TOPP-RA; there the solver alone follows
    # the Cartesian reference, at the scripted rate slowed by the lag correction
    unplanned: tuple[tuple[float, float, str], ...] = ()
    # the planned s_dot on the profile's own samples (the joint path's, refined where it moves
    # fast): s [s] increasing and s_dot [-]; the step reads it at its s (the grid's s_dot, a
    # minimum over each control interval, is far slower than the plan at low control rates)
    profile_s: Array | None = None
    profile_sd: Array | None = None
    # the joint path on the same samples: rows [q' (6) | q (6)] (0 where not planned), and 1
    # where both ends of the interval to the next sample are planned (fed forward), else 0:
    # at low control rates the grid's linear interpolation of a fast joint swing is a chord
    # far from the IK (mm off the path at 25 Hz)
    profile_joints: Array | None = None
    profile_feed: Array | None = None

    def reference(self, u: Array) -> Array:
        """The interpolated table rows (len(u), 25) at grid positions u = s / dt."""
        i = np.minimum(np.floor(u).astype(int), len(self.table) - 1)
        return self.table[i] + (u - i)[:, None] * self.slope[i]


def needed(path: jointpath.JointPath) -> tuple[Array, Array]:
    """The joint speeds (6,) [rad/s] and accelerations (6,) [rad/s^2] the scripted timing
    needs at most over the reachable samples: |q'(s)| and |q''(s)| with s_dot = 1, by finite
    differences on the path's samples."""
    s, q = path.s, path.q
    ds = np.diff(s)
    dq = np.diff(q, axis=0) / ds[:, None]
    mid = 0.5 * (s[1:] + s[:-1])
    ddq = np.diff(dq, axis=0) / np.diff(mid)[:, None]
    with np.errstate(invalid="ignore"):
        v = np.nanmax(np.abs(dq), axis=0) if np.isfinite(dq).any() else np.zeros(6)
        a = np.nanmax(np.abs(ddq), axis=0) if np.isfinite(ddq).any() else np.zeros(6)
    return np.nan_to_num(v), np.nan_to_num(a)


def feasible(path: jointpath.JointPath, vmax: Array, amax: Array | None, margin: float = 1.0) -> bool:
    """The scripted timing follows the whole path within margin times the limits."""
    if not path.reachable:
        return False
    v, a = needed(path)
    return bool(np.all(v <= margin * vmax) and (amax is None or np.all(a <= margin * amax)))


def _grid_min(s_grid: Array, s: Array, sd: Array) -> Array:
    """sd at the grid points, each the smallest of the profile over the two intervals that
    meet there (the profile's samples in them, and its interpolation at the grid points):
    linear interpolation between these never exceeds the profile by more than its own
    curvature, and follows it without steps (a staircase would make s_ddot spike)."""
    at_grid = np.interp(s_grid, s, sd)
    lo = np.minimum(at_grid[:-1], at_grid[1:])  # per interval
    k = np.searchsorted(s_grid, s, side="right") - 1
    inside = (k >= 0) & (k < len(lo))
    np.minimum.at(lo, k[inside], sd[inside])
    out = at_grid.copy()
    out[:-1] = np.minimum(out[:-1], lo)
    out[1:] = np.minimum(out[1:], lo)
    return out


_CACHE: dict[tuple[object, ...], Plan] = {}
_CACHE_SIZE = 16


def plan(traj: Trajectory, q0: Array, vmax: Array, amax: Array | None, dt: float, target: Samples,
         target_quat: Array, lower: Array | None = None, upper: Array | None = None, arm: ArmParams = UR5,
         gain: float = 10.0) -> Plan:
    """The Plan of a run: trajectory `traj` from q0 (6,) [rad], limits vmax (6,) [rad/s] and
    amax (6,) [rad/s^2] (None: off), control period dt [s], and the trajectory's targets on
    the nominal grid (`target`, `target_quat` (N, 4)), for `arm`'s kinematics (default the UR5);
    the joint path within the position limits [lower, upper] (6,) [rad] when given; `gain` [1/s]
    the joint-space feedback's (the position gain: `accel_margin`). Cached per
    process by its inputs (a sweep plans each scenario once). Never raises for a path it cannot
    plan: see `Plan.unplanned`."""
    key = (arm, traj.segments, traj.starts.tobytes(), np.asarray(q0).tobytes(), np.asarray(vmax).tobytes(),
           None if amax is None else np.asarray(amax).tobytes(), dt, target.p.tobytes(), target_quat.tobytes(),
           None if lower is None else np.asarray(lower).tobytes(), None if upper is None else np.asarray(upper).tobytes(),
           gain)
    got = _CACHE.get(key)
    if got is None:
        got = _build(traj, q0, vmax, amax, dt, target, target_quat, lower, upper, arm, gain)
        if len(_CACHE) >= _CACHE_SIZE:
            _CACHE.pop(next(iter(_CACHE)))
        _CACHE[key] = got
    return got


def unplanned(path: jointpath.JointPath, prof: topp.Profile | None) -> list[tuple[float, float, str]]:
    """(s_from, s_to [s], why) of the path's stretches without planned joint motion."""
    out = [(float(path.s[a]), float(path.s[b]), jointpath.REASONS.get(r, "not followable")) for a, b, r in path.stretches()]
    if prof is not None:
        out += [(float(path.s[a]), float(path.s[b]), why) for a, b, why in prof.failed]
    return sorted(out)


def _build(traj: Trajectory, q0: Array, vmax: Array, amax: Array | None, dt: float, target: Samples,
           target_quat: Array, lower: Array | None = None, upper: Array | None = None,
           arm: ArmParams = UR5, gain: float = 10.0) -> Plan:
    n = len(target.p)
    s_grid = np.arange(n, dtype=np.float64) * dt
    table = np.zeros((n, WIDTH))
    table[:, 0:3] = target.p
    table[:, 3:7] = target_quat * [1.0, -1.0, -1.0, -1.0]
    table[:, 7:10], table[:, 10:13] = target.v, target.w
    slope = np.zeros_like(table)
    slope[:-1, :13] = np.diff(table[:, :13], axis=0)
    path = jointpath.joint_path(traj, q0, branch_of(q0, arm), dt, arm, lower, upper)
    vm = PLAN_MARGIN * np.asarray(vmax, float)
    am = None if amax is None else accel_margin(gain, dt) * np.asarray(amax, float)
    if feasible(path, vm, am):
        return Plan(table, slope, np.ones(n), np.zeros(n), True, traj.duration, _max_steps(traj.duration, dt), dt)
    # s_ddot within the step's own bound, so that the step can follow the plan
    prof = topp.path_profile(path, vm, am, x7_accel=S_DDOT_MAX, vbox=_position_box(path, lower, upper, vmax, amax))
    prof_sd = np.maximum(prof.s_dot, S_DOT_MIN).astype(np.float64)
    prof_sd[prof_sd >= 1.0 - SNAP] = 1.0
    sd = _grid_min(s_grid, path.s, prof_sd)
    sd[sd >= 1.0 - SNAP] = 1.0
    # the joint path and its rate q' at the grid points (central differences: the feed-forward
    # then changes without steps), fed forward over the intervals where both ends have them
    q_grid = np.column_stack([np.interp(s_grid, path.s, path.q[:, j]) for j in range(6)])
    qp = np.gradient(q_grid, dt, axis=0)
    ok = np.all(np.isfinite(qp), axis=1) & np.all(np.isfinite(q_grid), axis=1)
    planned = path.valid.copy()
    for a, b, _ in prof.failed:
        planned[a:b + 1] = False
    ok &= np.interp(s_grid, path.s, planned.astype(float)) == 1.0
    feed = np.zeros(n)
    feed[:-1] = ok[:-1] & ok[1:]
    table[:, 13:19] = np.where(ok[:, None], qp, 0.0)
    table[:, 19:25] = np.where(ok[:, None], q_grid, 0.0)
    slope[:-1, 13:25] = np.diff(table[:, 13:25], axis=0)
    duration = float(np.sum(2.0 * np.diff(path.s) / (prof_sd[:-1] + prof_sd[1:])))
    with np.errstate(invalid="ignore"):
        qp_s = np.gradient(path.q, path.s, axis=0)
    ok_s = planned & np.all(np.isfinite(path.q), axis=1) & np.all(np.isfinite(qp_s), axis=1)
    joints = np.where(ok_s[:, None], np.concatenate([qp_s, path.q], axis=1), 0.0)
    feed_s = np.zeros(len(path.s))
    feed_s[:-1] = ok_s[:-1] & ok_s[1:]
    return Plan(table, slope, sd, feed, False, duration, _max_steps(duration, dt), dt, tuple(unplanned(path, prof)),
                np.asarray(path.s, np.float64), prof_sd, np.ascontiguousarray(joints), feed_s)


def accel_margin(gain: float, dt: float) -> float:
    """The fraction of the acceleration limits the plan uses: PLAN_MARGIN less gain dt / 2. A
    command held for a step of dt [s] while the plan accelerates at a leaves an error of about
    a dt^2 / 2, which the feedback (gain [1/s]) turns into a further change of gain a dt^2 / 2
    per step: gain dt / 2 of the window a dt (1 % at 500 Hz, 4 % at 125 Hz, 20 % at 25 Hz with
    the default gain 10). At least half the limits."""
    return max(PLAN_MARGIN - 0.5 * gain * dt, 0.5)


def _position_box(path: jointpath.JointPath, lower: Array | None, upper: Array | None, vmax: Array,
                  amax: Array | None) -> Array | None:
    """The joint-speed box the solvers keep near the position limits (their default gain and
    margin, braking at BRAKE_FRACTION a_max: solvers/qp_limits.PositionLimit) at each sample of
    the path, times PLAN_MARGIN, (M, 2, 6) [rad/s]; None without limits. A plan that runs at a
    limit faster than the box lets the arm would be cut back by the box at every step. Each
    bound is kept at least BOX_FLOOR x vmax from 0 (a path along the margin itself stays
    plannable; the step's online correction slows it there)."""
    if lower is None or upper is None:
        return None
    d = SafetyParams()
    brake = None if amax is None else BRAKE_FRACTION * np.asarray(amax, float)
    box = PLAN_MARGIN * PositionLimit(lower, upper, d.limit_gain, d.limit_margin, brake).along(path.q)
    floor = BOX_FLOOR * np.asarray(vmax, float)
    box[:, 0] = np.minimum(box[:, 0], -floor)
    box[:, 1] = np.maximum(box[:, 1], floor)
    return box


def _max_steps(duration: float, dt: float) -> int:
    return int(np.ceil((MAX_FACTOR * duration + MAX_EXTRA) / dt)) + 1
