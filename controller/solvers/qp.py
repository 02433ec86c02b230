"""`qp`: twist tracking inside joint position, velocity and (optionally) acceleration limits.

Least-squares mode (`mode = "least-squares"`, the default), position first
(`priority = "position"`, the default), in two stages:

    1. x1 = argmin |J_p qdot - v_p|^2 + lambda^2 |qdot|^2   subject to the limits
    2. qdot = x0 + beta J_w^-1 [0; v_r], the largest beta in [0, 1] within the limits,
       x0 = J_w^-1 [J_p x1; 0]

(J_p, v_p: the position rows of J_w = W J and v_w = W v, see `weights`; v_r the orientation
rows), so the tool's linear velocity is the best the limits allow, and the rotation gets what
is left, slowed along its own direction: a bound never moves the tool off its path, nor tilts
it, to win some rotation (a spin that wrist 3 cannot follow lags, instead of turning the base
with the tool off its position). Where x0 itself breaks a limit (a joint past its limit must
come back), x0 is the least rotation that keeps J_p x1 within the limits (a QP), and when no
such x0 is found, stage 2 is the least-squares QP min |J_r qdot - v_r|^2 + lambda^2 |qdot|^2
within the limits and J_p qdot = J_p x1 (and, where OSQP finds that equality and the box
infeasible or does not converge, near a singularity, the same with the position rows as a
penalty of weight 1e4). Under an acceleration window that least-squares
stage 2 is also taken whenever beta < 1: the largest beta inside a window that moves with the
last command made a limit cycle (joint_limits' final hold: wrist 2 swinging 0.26 rad, 0.35 s
period, the rotation error 0-0.14 rad, where the least-squares stage settles to 0). Near a singularity (J_w's reciprocal condition number
below `rcond_priority`, 1e-3) the position-only stage 1 is itself nearly singular (at the
stretched elbow it tilted the wrist for reach and lost more position than it won: 102 vs 37 mm
on `boundary_reach`), so there the weighted problem below is solved instead. Each stage
is solved in closed form when that answer holds the limits (no QP at all when nothing is in the
way: then qdot = J_w^-1 [p1; v_r], exact up to the damping of the position rows). `alpha`
records beta. With `priority = "weighted"`, one QP over the weighted sum:

    minimise   |J_w qdot - v_w|^2 + lambda^2 |qdot|^2
    subject to the limits

where L = char_length sets how many metres one radian is worth: a bound-limited step may then
trade position for orientation.

Direction-preserving mode (`mode = "direction"`, as in Drake's DifferentialInverseKinematics):

    maximise alpha in [0, 1]  subject to  J qdot = alpha v,  l <= qdot <= u

so the tool moves along the commanded twist, slower, instead of drifting sideways. For this
6-joint arm J is square: where it is invertible the feasible set is the segment
qdot = alpha J^-1 v and the problem is solved exactly by a ratio test over the six bounds (no
iterative solver needed). Never stuck: when the largest feasible alpha is below `alpha_min`
(at a singularity J^-1 v is huge; at an exactly singular J only alpha = 0 is feasible), the
least-squares-mode (damped) solution inside the bounds is commanded instead (status DAMPED),
so the arm keeps moving where it can. `alpha` is recorded every step (1 in weighted mode).

The limits: per joint, a box l <= qdot <= u (solvers/qp_box.py: position limits approached at
rate k [1/s] with a margin, speed limits, and the acceleration window about the previous
command); any others (`RowLimit`: rows G qdot <= h, e.g. collision avoidance) are added with
`QP.add_limit`. Each limit answers "what G qdot <= h do you add at this step?" (as mink's
limits do); the box is the per-joint case G = +-I. The servo
follows the command with a lag (up to ~20 ms for the shoulders), so a joint may overshoot the
point it was aimed at: by up to 1.1e-4 rad measured (elbow, `joint_limits`; 4.7e-4 rad was
seen on the shoulder pan in direction mode). The default margin m = 0.002 rad covers that, so
the measured joint positions stay inside the limits (tests/test_hard_conditions.py).
qdot_prev is the solver's own previous command (zero before the first step).

In weighted mode, when the unconstrained minimiser (the damped least-squares solution)
satisfies every limit it is the answer and no QP is solved (the fast path). Otherwise OSQP,
kept as persistent, warm-started solver objects (one per stage, solvers/qp_backend.py), solves
it; any other installed qpsolvers backend can be named instead. A failed or infeasible solve (or a backend
error) never raises: the damped solution clipped to the box is commanded (the stage-1
solution when only stage 2 failed), with ok = False and status FALLBACK (counted in
`solver_failures`). Every command is clipped to the box at the end,
so the bounds hold exactly (OSQP's tolerance leaves errors of order eps on active bounds).
Recorded: status, alpha, iterations, damping (lambda of the damped part).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from ..errors import UnknownNameError
from ..rotations import Array
from .base import Context, SolverResult, Status, param
from .dls import DampedSolve
from .inverse import lu_solve
from .linalg import lapack
from .qp_backend import Backend, available_backends
from .qp_box import JointBox
from .registry import register
from .weights import WeightedParams, weight_vector


@dataclass(frozen=True)
class QPParams(WeightedParams):
    damping: float = param(0.01, "m", "lambda, regularisation of |qdot|^2", positive=True,
                            search=(0.001, 0.3, "log"))
    limit_gain: float = param(20.0, "1/s", "k, rate at which a joint may close on its position limit", positive=True)
    limit_margin: float = param(0.002, "rad", "kept clear of each position limit (covers the servo's lag)", minimum=0.0)
    backend: str = param("osqp", "-", "QP backend: osqp (persistent) or any installed qpsolvers solver",
                         choices=lambda: tuple(available_backends()))
    eps: float = param(1e-7, "-", "OSQP absolute and relative tolerance", positive=True)
    max_iter: float = param(4000, "-", "OSQP iteration limit (a solve that hits it falls back)", positive=True)
    mode: str = param("least-squares", "-", "least-squares: min |J qdot - v|; direction: max alpha, J qdot = alpha v",
                      choices=("least-squares", "direction"))
    alpha_min: float = param(0.02, "-", "direction mode: below this alpha, use the damped solution instead",
                             minimum=0.0)
    accel_limit: float = param(0.0, "rad/s^2", "a_max, |qdot - qdot_prev| <= a_max dt per step (0: off)", minimum=0.0)
    rcond_priority: float = param(1e-3, "-", "position priority only where J_w's reciprocal condition number "
                                  "(1-norm estimate) is at least this; nearer a singularity, the weighted QP", minimum=0.0)
    priority: str = param("position", "-", "position: tool position first, orientation in what the limits leave "
                          "(two QPs); weighted: one QP over the weighted sum", choices=("position", "weighted"))


class RowLimit(Protocol):
    """A limit beyond the per-joint box. It answers "what G qdot <= h do you add at this step?"
    by writing G (rows, 6) [per rad/s] and h (rows,) in place, from the joint positions q (6,)
    [rad] and the world-frame Jacobian J (6, 6) of the step."""

    rows: int
    active: int  # rows set at the last step; 0: all inactive (G = 0, h = inf), so the QP skips them

    def constraint(self, q: Array, J: Array, G: Array, h: Array) -> None: ...


def max_alpha(x: Array, l: Array, u: Array) -> float:
    """Largest alpha in [0, 1] with l <= alpha x <= u, or -1 if there is none."""
    lo, hi = 0.0, 1.0
    for xi, li, ui in zip(x, l, u):
        if xi > 0.0:
            hi, lo = min(hi, ui / xi), max(lo, li / xi)
        elif xi < 0.0:
            hi, lo = min(hi, li / xi), max(lo, ui / xi)
        elif li > 0.0 or ui < 0.0:
            return -1.0
    return hi if hi >= lo else -1.0


@register("qp", QPParams, "QP inside joint position, velocity (and acceleration) limits; OSQP by default")
class QP:
    def __init__(self, params: QPParams, context: Context) -> None:
        if params.backend not in available_backends():
            raise UnknownNameError("QP backend", params.backend, available_backends(),
                                   "Install more with: pip install 'qpsolvers[open_source_solvers]'")
        self.p = params
        lim = context.limits
        self.w = weight_vector(params)
        self.unweighted = bool(np.all(self.w == 1.0))  # then J_w = J, v_w = v (see ClosedForm)
        self._w_rows = np.repeat(self.w[:, None], 6, axis=1)  # w_i along row i: no broadcast per step
        self.box = JointBox(lim, context.dt, params.limit_gain, params.limit_margin, params.accel_limit)
        self.accel = self.box.accel
        self.lam2 = params.damping**2
        self.direction = params.mode == "direction"
        self.two_stage = params.priority == "position"
        self.limits: list[RowLimit] = []
        self._G, self._h, self._Gx = np.zeros((0, 6)), np.zeros(0), np.zeros(0)
        self._limit_views: list[tuple[RowLimit, Array, Array]] = []
        self._rows_on = False  # any limit row set at this step
        self.result = SolverResult()
        self.result.set_damping(params.damping)
        self.qdot_prev = np.zeros(6)
        self.Jw = np.empty((6, 6))
        self.vw = np.empty(6)
        self._damped = DampedSolve()
        self._P = np.empty((6, 6))
        self._P_diag = self._P.reshape(-1)[::7]  # a view made once (see DampedSolve)
        self._g = np.empty(6)
        self._t = np.empty(6)
        self._x = np.empty(6)
        self._x1 = np.empty(6)  # stage 1's solution
        self._x0, self._dx, self._rhs = np.empty(6), np.empty(6), np.empty(6)  # stage 2's line x0 + beta dx
        self._zero3 = np.zeros(3)
        self._factors: Any = None  # dgetrf of J_w at the current step (position-first mode)
        self._p1 = np.empty(3)  # the tool velocity it achieves, kept by stage 2
        self.backend = Backend(params.backend, params.eps, int(params.max_iter))
        if self.backend.persistent:
            self._setup_osqp()

    def add_limit(self, limit: RowLimit) -> None:
        """Add rows G qdot <= h, from `limit.constraint`, to every later step's problem."""
        self.limits.append(limit)
        m = sum(lim.rows for lim in self.limits)
        self._G, self._h = np.zeros((m, 6)), np.zeros(m)
        self._Gx = np.empty(m)
        views, i = [], 0
        for lim in self.limits:
            views.append((lim, self._G[i:i + lim.rows], self._h[i:i + lim.rows]))
            i += lim.rows
        self._limit_views = views
        if self.backend.persistent:
            self._setup_osqp()

    def _setup_osqp(self) -> None:
        m = len(self._h)  # stage 1: [I; G]; stage 2: [I; G; J_p]
        self.backend.setup((m, m + 3) if self.two_stage else (m,))

    def solve(self, J: Array, v: Array, q: Array) -> SolverResult:
        r = self.result
        r.ok, r.status, r.alpha, r.iterations = True, Status.OK, 1.0, 0
        if self.unweighted:
            Jw, vw = J, v
        else:
            Jw, vw = self.Jw, self.vw
            np.multiply(J, self._w_rows, out=Jw)
            np.multiply(v, self.w, out=vw)
        l, u = self.box.bounds(q, self.qdot_prev)
        rows_on = False
        for lim, G, h in self._limit_views:
            lim.constraint(q, J, G, h)
            rows_on = rows_on or lim.active > 0
        self._rows_on = rows_on
        x = r.qdot
        if self.direction:
            alpha = max_alpha(self._x, l, u) if lu_solve(Jw, vw, 1e-12, self._x) else -1.0
            if alpha >= self.p.alpha_min:
                np.multiply(self._x, alpha, out=x)
                inside = False  # alpha x meets a bound up to rounding: clipped below
            else:
                inside = self._least_squares(Jw, vw, r, l, u)
                if r.ok:
                    r.status = Status.DAMPED
            r.alpha = max(alpha, 0.0)  # after the damped solve, which records stage 2's beta there
        else:
            inside = self._least_squares(Jw, vw, r, l, u)
        if r.status == Status.FALLBACK and self.accel and rows_on:
            # The acceleration window and the limit rows (collision) may have no command in
            # common: the arm would have had to brake earlier than it can. (The box alone is
            # always feasible: `bounds` clips the window into the position bounds.) The rows win;
            # the window is dropped for this step (Status.RELAXED).
            l, u = self.box.bounds(q, self.qdot_prev, accel=False)
            r.ok, r.status = True, Status.OK
            inside = self._least_squares(Jw, vw, r, l, u)
            if r.ok:
                r.status = Status.RELAXED
        if not inside:  # clipping a point already inside the box changes nothing: skipped
            np.maximum(x, l, out=x)
            np.minimum(x, u, out=x)
        if self.accel:  # only the acceleration window reads the previous command
            self.qdot_prev[:] = x
        return r

    def _least_squares(self, Jw: Array, vw: Array, r: SolverResult, l: Array, u: Array) -> bool:
        """Writes r.qdot; True when it is the damped solution, found inside every limit."""
        x = r.qdot
        if self.two_stage:
            return self._position_first(Jw, vw, r, l, u)
        self._damped(Jw, vw, self.p.damping, x)
        # l <= x <= u as the signs of x - l and u - x (exact: a float difference is 0 only for
        # equal numbers, and NaN fails both), the minimum taken over a Python list, which is
        # several times cheaper than a numpy reduction over six numbers.
        t = self._t
        if (min(np.subtract(x, l, out=t).tolist()) >= 0.0 and min(np.subtract(u, x, out=t).tolist()) >= 0.0
                and (not self._rows_on or bool(np.all(np.dot(self._G, x, out=self._Gx) <= self._h)))):
            return True
        sol = self._stage(0, Jw, vw, l, u)
        if sol is None:
            # Keep moving where the box allows: the damped solution, clipped (by the caller).
            r.ok, r.status = False, Status.FALLBACK
        else:
            x[:] = sol
        return False

    SOFT_KEEP = 100.0  # [-] weight of the position rows in stage 2's fallback (see _position_first)

    def _position_first(self, Jw: Array, vw: Array, r: SolverResult, l: Array, u: Array) -> bool:
        """The two stages (module docstring), each in closed form when that holds the limits;
        near a singularity the weighted problem (returns whether that was the damped solution,
        inside the limits)."""
        x = r.qdot
        la = lapack()
        self._factors = la.dgetrf(Jw)
        lu, piv, info = self._factors
        if info != 0 or not la.dgecon(lu, la.dlange("1", Jw), norm="1")[0] >= self.p.rcond_priority:
            self.two_stage = False
            try:
                return self._least_squares(Jw, vw, r, l, u)
            finally:
                self.two_stage = True
        sol = self._stage(0, Jw[:3], vw[:3], l, u)
        if sol is None:  # keep moving where the box allows: the damped solution, clipped (by the caller)
            self._damped(Jw, vw, self.p.damping, x)
            r.ok, r.status = False, Status.FALLBACK
            return False
        np.minimum(np.maximum(sol, l), u, out=self._x1)  # inside the box exactly: stage 2 then has a feasible point
        np.dot(Jw[:3], self._x1, out=self._p1)
        beta = self._scaled_orientation(Jw, vw, l, u)
        # Under an acceleration window, any beta < 1 (the rotation scaled along its direction)
        # takes the least-squares stage 2 instead: beta = 0 held the rotation still while the
        # position rows' null space drifted, and 0 < beta < 1 made a limit cycle (module docstring).
        if beta >= 1.0 or (beta >= 0.0 and not self.accel):
            r.alpha = beta
            x[:] = self._x
            return False
        sol = self._stage(1, Jw[3:], vw[3:], l, u, keep=Jw[:3])
        if sol is None:
            # Near a singularity the equality J_p x = p1 and the box can leave a sliver that
            # OSQP calls infeasible or does not converge on (x1 is in it): the same stage with
            # the position rows as a penalty of weight SOFT_KEEP^2 instead, which the box alone
            # makes feasible (wrist_singularity: 10 failed steps -> 0).
            s = self.SOFT_KEEP
            sol = self._stage(0, np.vstack([Jw[3:], s * Jw[:3]]), np.concatenate([vw[3:], s * self._p1]), l, u)
        if sol is None:  # stage 2 failed: the stage-1 command holds every limit
            r.ok, r.status = False, Status.FALLBACK
            sol = self._x1
        x[:] = sol
        return False

    def _stage(self, i: int, Jt: Array, vt: Array, l: Array, u: Array, keep: Array | None = None) -> Array | None:
        """min |Jt x - vt|^2 + lambda^2 |x|^2 inside the limits (and with keep x = self._p1 when
        keep (3, 6) is given): the minimiser, or None when the backend failed or raised."""
        np.dot(Jt.T, Jt, out=self._P)
        np.add(self._P_diag, self.lam2, out=self._P_diag)
        np.dot(Jt.T, vt, out=self._g)
        self._g *= -1.0
        if self.two_stage:
            # The minimiser without the limits (with `keep` as an equality) in closed form: when
            # it holds them, no QP is needed (and OSQP would have no active set to polish).
            if keep is None:
                x = Jt.T @ np.linalg.solve(Jt @ Jt.T + self.lam2 * np.eye(len(vt)), vt)
            else:
                K = np.zeros((9, 9))
                K[:6, :6], K[:6, 6:], K[6:, :6] = self._P, keep.T, keep
                x = np.linalg.lstsq(K, np.concatenate([-self._g, self._p1]), rcond=None)[0][:6]
            if self._holds(x, l, u):
                return x
        try:
            sol = self._solve_qp(i, l, u, keep)
        except Exception:  # a backend error is one failed step, never the end of the run
            return None
        return sol if sol is not None and bool(np.all(np.isfinite(sol))) else None

    def _scaled_orientation(self, Jw: Array, vw: Array, l: Array, u: Array) -> float:
        """Stage 2 along the commanded rotation: x = x0 + beta J_w^-1 [0; v_r] with the largest
        beta in [0, 1] that holds every limit, written into self._x, where x0 = J_w^-1 [p1; 0]
        (the tool's stage-1 velocity, no rotation) or, when x0 breaks a limit, the least rotation
        with that velocity that holds them. -1 when no x0 was found (then the least-squares
        stage 2 runs)."""
        factors = self._factors  # J_w's, checked well-conditioned by the caller
        x0, dx = self._x0, self._dx
        self._rhs[:3], self._rhs[3:] = self._p1, 0.0
        lu_solve(Jw, self._rhs, 0.0, x0, factors)
        self._rhs[:3], self._rhs[3:] = 0.0, vw[3:]
        lu_solve(Jw, self._rhs, 0.0, dx, factors)
        if not self._holds(x0, l, u):
            # A limit needs the orientation to change (a joint past its position limit must
            # come back, an acceleration window): start the line from the smallest rotation
            # that holds the limits, not from the least-squares answer to v_r, which would
            # tilt the tool to win some of the commanded rotation.
            held = self._stage(1, Jw[3:], self._zero3, l, u, keep=Jw[:3])
            if held is None:
                return -1.0
            x0[:] = held
        beta = max_alpha(dx, l - x0, u - x0)
        if self._rows_on and beta > 0.0:
            Gd, slack = self._G @ dx, self._h - self._G @ x0
            beta = min([beta] + [float(si / gi) for gi, si in zip(Gd, slack) if gi > 0.0])
        beta = max(beta, 0.0)
        np.multiply(dx, beta, out=self._x)
        self._x += x0
        return beta

    def _holds(self, x: Array, l: Array, u: Array) -> bool:
        """x inside the box and the rows G x <= h."""
        return bool(np.all(np.isfinite(x)) and np.all(x >= l) and np.all(x <= u)
                    and (not self._rows_on or np.all(self._G @ x <= self._h)))

    def _solve_qp(self, i: int, l: Array, u: Array, keep: Array | None) -> Array | None:
        sol = self.backend.solve(i, self._P, self._g, l, u, self._G, self._h, keep, self._p1)
        self.result.iterations += self.backend.iterations
        return sol
