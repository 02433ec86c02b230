"""Time-optimal path timing by reachability analysis: TOPP-RA (Pham and Pham, "A New Approach
to Time-Optimal Path Parameterization Based on Reachability Analysis", IEEE T-RO 34(3), 2018),
through the `toppra` package.

The path is the joint path q(s) of `jointpath`, s the nominal time [s]. A seventh coordinate
x7 = s with speed limit `sd_max` is added to the joints: its speed is s_dot itself, so the
profile never runs ahead of the scripted timing when sd_max = 1, and segments where the arm
holds still (q'(s) = 0, where the joint limits say nothing about s_dot) stay well posed. With
a large sd_max (free timing) the same holds say that a hold takes (almost) no time.

`profile` returns s_dot at the path samples (the TOPP-RA grid): the fastest timing within the
velocity and acceleration limits at the grid points (TOPP-RA's collocation), which
`duration` integrates.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np

from ..rotations import Array
from .jointpath import JointPath

FREE_SD_MAX = 1e3  # [-] s_dot limit of "free timing"
# [1/s^2] the seventh coordinate's acceleration, s_ddot: a bound TOPP-RA's LP solver (seidel)
# stays well conditioned with (1e6 and more fail on free timing); s_dot goes 0 -> 1 in 10 ms,
# and in free timing a hold of T seconds takes 2 sqrt(T / X7_ACCEL).
X7_ACCEL = 1e2


@dataclass(frozen=True)
class Profile:
    """s (M,) [s] path samples, s_dot (M,) [-] the timing there (ds/dt); s_ddot (M - 1,)
    [1/s] constant on each interval (TOPP-RA's piecewise-constant path acceleration)."""

    s: Array
    s_dot: Array
    s_ddot: Array
    # (first, last sample index, reason) of the stretches TOPP-RA found no timing for
    # (path_profile: there s_dot = sd_max and nothing is planned)
    failed: tuple[tuple[int, int, str], ...] = ()

    @property
    def duration(self) -> float:
        """[s] the time to traverse the path: with s_dot linear in s... exactly, per interval of
        constant s_ddot, dt = 2 ds / (s_dot_i + s_dot_i+1)."""
        ds = np.diff(self.s)
        return float(np.sum(2.0 * ds / (self.s_dot[:-1] + self.s_dot[1:])))

    def times(self) -> Array:
        """t (M,) [s] at the samples."""
        ds = np.diff(self.s)
        with np.errstate(divide="ignore"):
            return np.concatenate([[0.0], np.cumsum(2.0 * ds / (self.s_dot[:-1] + self.s_dot[1:]))])


class PlanError(Exception):
    """TOPP-RA found no timing (the path is not controllable within the limits)."""


def distinct_coordinates(q: Array, vmax: Array, amax: Array, tol: float = 1e-9) -> tuple[list[int], Array, Array]:
    """The joints that give distinct constraints: a joint that never moves is dropped, and of
    two that move alike (q_i - q_j or q_i + q_j constant, as the shoulder pan and wrist 3 on
    circle's horizontal circle with the tool down) one is kept with the tighter limits: TOPP-RA's
    LP solver fails on such parallel constraints. Returns the kept columns and their limits."""
    d = q - q[0]
    keep: list[int] = []
    vm: list[float] = []
    am: list[float] = []
    for j in range(q.shape[1]):
        if np.ptp(q[:, j]) <= tol:
            continue
        for k, i in enumerate(keep):
            if np.max(np.abs(d[:, i] - d[:, j])) <= tol or np.max(np.abs(d[:, i] + d[:, j])) <= tol:
                vm[k], am[k] = min(vm[k], float(vmax[j])), min(am[k], float(amax[j]))
                break
        else:
            keep.append(j)
            vm.append(float(vmax[j]))
            am.append(float(amax[j]))
    return keep, np.array(vm), np.array(am)


def profile(s: Array, q: Array, vmax: Array, amax: Array | None, sd_max: float = 1.0,
            sd_start: float | None = None, sd_end: float | None = None, x7_accel: float = X7_ACCEL,
            vbox: Array | None = None) -> Profile:
    """The time-optimal s_dot over samples s (M,) of the joint path q (M, 6), within |qdot| <=
    vmax (6,) [rad/s], |qddot| <= amax (6,) [rad/s^2] (None: no acceleration limit),
    s_dot <= sd_max and |s_ddot| <= x7_accel [1/s^2] (with acceleration limits), and, with
    `vbox` (M, 2, 6) [rad/s], within each sample's joint-speed box (rows lower, upper: the
    position limits' braking, solvers/qp_limits.PositionLimit.along). The ends' s_dot default
    to sd_max when that is feasible there, else 0."""
    import toppra
    import toppra.algorithm
    import toppra.constraint

    logging.getLogger("toppra").setLevel(logging.ERROR)
    cols, vm, am = distinct_coordinates(q, vmax, np.full(6, np.inf) if amax is None else amax)
    ways = np.column_stack([q[:, cols], s])
    spline = toppra.SplineInterpolator(s, ways)
    vlim = np.column_stack([-np.append(vm, sd_max), np.append(vm, sd_max)])
    cons: list[object]
    if vbox is None:
        cons = [toppra.constraint.JointVelocityConstraint(vlim)]
    else:
        per = np.empty((len(s), len(cols) + 1, 2))  # each sample's box within the speed limits
        per[:] = vlim
        per[:, :-1, 0] = np.maximum(per[:, :-1, 0], vbox[:, 0, cols])
        per[:, :-1, 1] = np.minimum(per[:, :-1, 1], vbox[:, 1, cols])

        def at(x: float) -> Array:  # toppra asks at its gridpoints, which are the samples
            i = min(int(np.searchsorted(s, x)), len(s) - 1)
            if i > 0 and x - s[i - 1] < s[i] - x:
                i -= 1
            return per[i]

        cons = [toppra.constraint.JointVelocityConstraintVarying(at)]
    if amax is not None:
        alim = np.column_stack([-np.append(am, x7_accel), np.append(am, x7_accel)])
        cons.append(toppra.constraint.JointAccelerationConstraint(alim))
    tries = [(sd_start, sd_end)] if sd_start is not None and sd_end is not None else [(sd_max, sd_max), (0.0, 0.0)]
    for a, b in tries:
        # a fresh instance per try: one whose ends were infeasible is left unusable
        algo = toppra.algorithm.TOPPRA(cons, spline, gridpoints=s)
        sdd, sd, _ = algo.compute_parameterization(a, b)
        if sd is not None and np.all(np.isfinite(sd)):
            sd = np.minimum(np.sqrt(np.maximum(np.asarray(sd) ** 2, 0.0)), sd_max)
            return Profile(np.asarray(s, float), sd, np.asarray(sdd, float))
    raise PlanError("TOPP-RA found no timing within the limits (the path is not controllable: it would need a "
                    "joint to change speed faster than its acceleration limit allows)")


def path_profile(path: JointPath, vmax: Array, amax: Array | None, sd_max: float = 1.0,
                 x7_accel: float = X7_ACCEL, vbox: Array | None = None) -> Profile:
    """`profile` over each followable run of the path (`vbox` (M, 2, 6): each sample's
    joint-speed box, see `profile`); s_dot = sd_max where the path is not followable (nothing
    can be planned there) and on a run TOPP-RA finds no timing for (listed in the profile's
    `failed`: it never raises)."""
    s, valid = path.s, path.valid
    sd = np.full(len(s), sd_max)
    sdd = np.zeros(len(s) - 1)
    failed: list[tuple[int, int, str]] = []
    i, n = 0, len(s)
    while i < n:
        if not valid[i]:
            i += 1
            continue
        j = i
        while j < n and valid[j]:
            j += 1
        if j - i >= 3:
            try:
                p = profile(s[i:j], path.q[i:j], vmax, amax, sd_max, x7_accel=x7_accel,
                            vbox=None if vbox is None else vbox[i:j])
            except (PlanError, ValueError, np.linalg.LinAlgError) as exc:  # toppra's own errors are ValueErrors
                failed.append((i, j - 1, str(exc) if isinstance(exc, PlanError) else f"TOPP-RA failed: {exc}"))
            else:
                sd[i:j], sdd[i:j - 1] = p.s_dot, p.s_ddot
        i = j
    return Profile(s, sd, sdd, tuple(failed))
