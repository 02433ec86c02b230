"""`qp`: twist tracking inside joint position, speed, acceleration and collision limits.

Least-squares mode: minimise |J_w qdot - v_w|^2 + lambda^2 |qdot - prior|^2 within the limits
(J_w = W J, v_w = W v, see `weights`; `prior` (6,) [rad/s] the planned joint velocity, zero when
not given), as two tasks when `priority = "position"` (the default): task 1 is the tool's
position rows, task 2 the rotation in what task 1 leaves, scaled along its own direction, so
that a bound never moves the tool off its path nor tilts it to win some rotation; as one task of
all six rows when `priority = "weighted"` (and near a singularity, where task 1 alone is nearly
singular). Direction mode (`mode = "direction"`): the largest alpha in [0, 1] with J qdot =
alpha v inside the limits (a ratio test on J^-1 v); below `alpha_min`, the least-squares answer.

The fast path: the closed-form damped answer, prior + J_w^T (J_w J_w^T + lambda^2 I)^-1 (v_w -
J_w prior), is checked against every limit first, in every mode; the tasks and their QPs run
only where it breaks one. The limits (solvers/qp_limits.py) each give G qdot <= h for the step:
the per-joint box (speed; position with margin and braking; the acceleration window about the
last command; intersected by qp_box.py) and any rows added with `add_limit` (collision rows).

The QPs go to daqp by default (an exact dual active-set solver with persistent workspaces,
solvers/qp_backend.py), or to OSQP or any installed qpsolvers backend. Every solve is capped at
`max_iter` iterations; a failed one never raises: the best command found so far, clipped to the
box, is commanded (status FALLBACK, counted in `solver_failures`). Every command is clipped to
the box at the end, so the bounds hold exactly. Recorded: status, alpha (the rotation's scale in
task 2, or direction mode's alpha), iterations, damping. Design notes: docs/solvers.md.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import mujoco
import numpy as np

from ..errors import UnknownNameError
from ..rotations import Array
from .base import Context, SolverResult, Status, param
from .inverse import lu_solve
from .linalg import lapack
from .qp_backend import Backend, available_backends
from .qp_box import JointBox
from .qp_closed import ClosedForms
from .qp_fast import FastTest
from .qp_limits import RowLimit
from .registry import register
from .weights import WeightedParams, weight_vector

__all__ = ["QP", "QPParams", "RowLimit", "available_backends", "max_alpha"]


@dataclass(frozen=True)
class QPParams(WeightedParams):
    damping: float = param(0.01, "m", "lambda, regularisation of |qdot - prior|^2", positive=True,
                            search=(0.001, 0.3, "log"))
    limit_gain: float = param(20.0, "1/s", "k, rate at which a joint may close on its position limit", positive=True)
    limit_margin: float = param(0.002, "rad", "kept clear of each position limit (covers the servo's lag)", minimum=0.0)
    backend: str = param("daqp", "-", "QP backend: daqp or osqp (persistent) or any installed qpsolvers solver",
                         choices=lambda: tuple(available_backends()))
    eps: float = param(1e-7, "-", "tolerance of the iterative backends (OSQP: absolute and relative)", positive=True)
    max_iter: float = param(200, "-", "iteration cap of each daqp or OSQP solve (a solve that hits it falls back)",
                            positive=True)
    mode: str = param("least-squares", "-", "least-squares: min |J qdot - v|; direction: max alpha, J qdot = alpha v",
                      choices=("least-squares", "direction"))
    alpha_min: float = param(0.02, "-", "direction mode: below this alpha, use the damped solution instead",
                             minimum=0.0)
    accel_limit: float = param(0.0, "rad/s^2", "a_max, |qdot - qdot_prev| <= a_max dt per step (0: off)", minimum=0.0)
    rcond_priority: float = param(1e-3, "-", "position priority only where J_w's reciprocal condition number "
                                  "(1-norm estimate) is at least this; nearer a singularity, the weighted QP", minimum=0.0)
    priority: str = param("position", "-", "position: tool position first, orientation in what the limits leave "
                          "(two tasks); weighted: one task over the weighted sum", choices=("position", "weighted"))


def max_alpha(x: Array, l: Array, u: Array) -> float:
    """Largest alpha in [0, 1] with l <= alpha x <= u, or -1 if there is none."""
    lo, hi = 0.0, 1.0
    for xi, li, ui in zip(x.tolist(), l.tolist(), u.tolist()):  # Python floats: the same IEEE arithmetic, no numpy scalars
        if xi > 0.0:
            hi, lo = min(hi, ui / xi), max(lo, li / xi)
        elif xi < 0.0:
            hi, lo = min(hi, li / xi), max(lo, ui / xi)
        elif li > 0.0 or ui < 0.0:
            return -1.0
    return hi if hi >= lo else -1.0


_NO_ROWS = (np.zeros((0, 6)), np.zeros(0))
_OK = Status.OK


@register("qp", QPParams, "QP inside joint position, speed, acceleration and collision limits; daqp by default")
class QP:
    SOFT_KEEP = 100.0  # [-] weight of the position rows in task 2's soft form (docs/solvers.md)
    LEVER_MIN = 1e-4  # [m] a limit row that tool rotation moves by less than this per rad/s: task 2's soft form

    def __init__(self, params: QPParams, context: Context) -> None:
        if params.backend not in available_backends():
            raise UnknownNameError("QP backend", params.backend, available_backends(),
                                   "Install more with: pip install 'qpsolvers[open_source_solvers]'")
        self.p = params
        self.w = weight_vector(params)
        self.unweighted = bool(np.all(self.w == 1.0))  # then J_w = J, v_w = v (see ClosedForm)
        self._w_rows = np.repeat(self.w[:, None], 6, axis=1)  # w_i along row i: no broadcast per step
        self.box = JointBox(context.limits, context.dt, params.limit_gain, params.limit_margin, params.accel_limit)
        self.accel = self.box.accel
        self.lam2 = params.damping**2
        self.direction = params.mode == "direction"
        self.two_tasks = params.priority == "position"
        self.limits: list[RowLimit] = []
        self._G, self._h = _NO_ROWS
        self._limit_views: list[tuple[RowLimit, Array, Array]] = []
        self._rows_on = False  # any limit row set at this step
        self.result = SolverResult()
        self.result.set_damping(params.damping)
        self.result.box_clear = False  # its box is inside the QP: no test of q shared (base.SolverResult)
        self.Jw, self.vw = np.empty((6, 6)), np.empty(6)
        self._closed = ClosedForms(self.lam2)  # solvers/qp_closed.py
        self._two_task_kernel = self._closed.two_tasks_kernel
        self._prior = np.zeros(6)
        self._has_prior = False
        self._xd = np.empty(6)  # the damped answer (the fallback)
        self._xd_known = False
        self._xc = np.empty(6)  # the mode's closed form at this step
        self._Jw: Array = self.Jw
        self._vw: Array = self.vw
        self._P = np.empty((6, 6))
        self._P_diag = self._P.reshape(-1)[::7]  # a view made once (see DampedSolve)
        self._g, self._t, self._x = np.empty(6), np.empty(6), np.empty(6)
        self._x1, self._p1 = np.empty(6), np.empty(3)  # task 1's answer and the tool velocity it gives
        self._x0, self._dx, self._rhs = np.empty(6), np.empty(6), np.empty(6)  # task 2's line x0 + beta dx
        self._zero3 = np.zeros(3)
        self._factors: Any = None  # dgetrf of J_w at the current step (two tasks)
        self._E = np.asfortranarray(np.vstack([np.zeros((3, 3)), np.eye(3)]))  # columns contiguous
        self._N, self._N_known = np.empty((6, 3)), False  # task 2's null-space basis at this step (_basis)
        # The fast path's test (solvers/qp_fast.py) reads the command and the previous command
        # from its own buffer: they are views of it.
        self._fast = FastTest(self.box)
        self.result.qdot, self.qdot_prev = self._fast.x, self._fast.prev
        self._fast_test = self._fast.test
        self._kernel_only = self.two_tasks and not self.direction  # the fast path's closed form: the bound kernel
        self.backend = Backend(params.backend, params.eps, int(params.max_iter))
        self.backend.setup(0)
        self._bind_solve()

    def add_limit(self, limit: RowLimit) -> None:
        """Add rows G qdot <= h, from `limit.constraint`, to every later step's problem."""
        self.limits.append(limit)
        m = sum(lim.rows for lim in self.limits)
        self._G, self._h = np.zeros((m, 6)), np.zeros(m)
        views, i = [], 0
        for lim in self.limits:
            views.append((lim, self._G[i:i + lim.rows], self._h[i:i + lim.rows]))
            i += lim.rows
        self._limit_views = views
        self.backend.setup(m)
        self._bind_solve()

    # ------------------------------------------------------------------------------ one step

    def solve(self, J: Array, v: Array, q: Array, prior: Array | None = None) -> SolverResult:
        """J (6, 6), v (6,) [m/s; rad/s], q (6,) [rad] as every solver's; prior (6,) [rad/s],
        the planned joint velocity the damping pulls toward (None: zero). The command holds
        every limit whatever the prior."""
        r = self.result
        r.ok, r.status, r.alpha, r.iterations = True, _OK, 1.0, 0
        if self.unweighted:
            Jw, vw = J, v
        else:
            Jw, vw = self.Jw, self.vw
            np.multiply(J, self._w_rows, out=Jw)
            np.multiply(v, self.w, out=vw)
        if prior is not None or self._has_prior:
            self._set_prior(prior)
        rows_on = False
        for lim, G, h in self._limit_views:
            lim.constraint(q, J, G, h)
            rows_on = rows_on or lim.active > 0
        self._rows_on = rows_on
        x = r.qdot
        # The fast path: the mode's closed form, checked against every limit.
        if self._kernel_only and not self._has_prior and self._two_task_kernel(Jw, vw, x):
            self._xd_known = False
        else:
            self._closed_form(Jw, vw, x)
        if self._fast_test(q) and not self.direction and (not rows_on or self._rows_hold(x)):
            if self.accel:  # only the acceleration window reads the previous command
                self.qdot_prev[:] = x
            return r
        return self._limited(Jw, vw, q, r)

    def _bind_solve(self) -> None:
        """Where the fast path is one kernel and one test (two tasks, unit weights), `solve`
        becomes a closure that runs them with no attribute look-up and hands any other step (a
        prior, a limit broken or not proven held) to the method above. Made again by add_limit."""
        if not (self._kernel_only and self.unweighted):
            self.__dict__.pop("solve", None)
            return
        general = QP.solve.__get__(self)
        r, kernel, test, prev, x, accel, limited = (self.result, self._two_task_kernel, self._fast_test, self.qdot_prev,
                                                    self.result.qdot, self.accel, self._limited)
        copyto, views, rows_hold = np.copyto, self._limit_views, self._rows_hold

        def solve_boxed(J: Array, v: Array, q: Array, prior: Array | None = None) -> SolverResult:
            # No limit rows: nothing to set but the result (self._rows_on stays False).
            if prior is not None or self._has_prior:
                return general(J, v, q, prior)
            r.ok, r.status, r.alpha, r.iterations = True, _OK, 1.0, 0
            closed = kernel(J, v, x)
            if not closed:
                self._closed_form(J, v, x)  # the damped answer, kept as the fallback
            if test(q):
                if accel:
                    copyto(prev, x)
                return r
            if closed:
                self._xd_known = False
            return limited(J, v, q, r)

        def solve(J: Array, v: Array, q: Array, prior: Array | None = None) -> SolverResult:
            if prior is not None or self._has_prior:
                return general(J, v, q, prior)
            r.ok, r.status, r.alpha, r.iterations = True, _OK, 1.0, 0
            rows_on = False
            for lim, G, h in views:
                lim.constraint(q, J, G, h)
                rows_on = rows_on or lim.active > 0
            self._rows_on = rows_on
            if kernel(J, v, x):
                self._xd_known = False
            else:
                self._closed_form(J, v, x)
            if test(q) and (not rows_on or rows_hold(x)):
                if accel:
                    copyto(prev, x)
                return r
            return limited(J, v, q, r)

        self.solve = solve if views else solve_boxed  # type: ignore[method-assign]

    def _set_prior(self, prior: Array | None) -> None:
        if prior is None:
            self._prior[:] = 0.0
            self._has_prior = False
        else:
            self._prior[:] = prior
            self._has_prior = True

    def _closed_form(self, Jw: Array, vw: Array, x: Array) -> None:
        """x = the mode's closed form: both tasks' (where J_w J_w^T has a Cholesky factor), else
        the damped answer (kept as the fallback)."""
        prior = self._prior if self._has_prior else None
        if self.two_tasks and not self.direction and self._closed.two_tasks(Jw, vw, prior, x):
            self._xd_known = False
            return
        self._closed.damped(Jw, vw, prior, x)
        self._xd[:] = x
        self._xd_known = True

    def _rows_hold(self, x: Array) -> bool:
        return bool(np.all(np.dot(self._G, x) <= self._h))

    def _limited(self, Jw: Array, vw: Array, q: Array, r: SolverResult) -> SolverResult:
        """The closed form r.qdot broke a limit, or the fast test could not tell: the box, and
        the tasks where the closed form is outside it."""
        x = r.qdot
        self._Jw, self._vw = Jw, vw
        self._xc[:] = x
        l, u = self.box.bounds(q, self.qdot_prev)
        if self.direction:
            inside = self._direction(Jw, vw, r, l, u)
        else:
            inside = self._holds(x, l, u) or self._least_squares(Jw, vw, r, l, u)
        if r.status == Status.FALLBACK and self.accel and self._rows_on:
            # The acceleration window and the limit rows (collision) may have no command in
            # common: the arm would have had to brake earlier than it can. (The box alone is
            # always feasible: the window yields to the position bounds.) The rows win; the
            # window is dropped for this step (Status.RELAXED).
            l, u = self.box.bounds(q, self.qdot_prev, accel=False)
            r.ok, r.status = True, Status.OK
            x[:] = self._xc
            inside = self._holds(x, l, u) or self._least_squares(Jw, vw, r, l, u)
            if r.ok:
                r.status = Status.RELAXED
        if not inside:  # clipping a point already inside the box changes nothing: skipped
            np.maximum(x, l, out=x)
            np.minimum(x, u, out=x)
        if self.accel:
            self.qdot_prev[:] = x
        return r

    def _holds(self, x: Array, l: Array, u: Array) -> bool:
        """x inside the box and the rows G x <= h (NaN fails)."""
        t = self._t
        return bool(np.subtract(x, l, out=t).min() >= 0.0 and np.subtract(u, x, out=t).min() >= 0.0
                    and (not self._rows_on or np.all(self._G @ x <= self._h)))

    # --------------------------------------------------------------------------------- modes

    def _direction(self, Jw: Array, vw: Array, r: SolverResult, l: Array, u: Array) -> bool:
        """Direction mode: alpha J^-1 v with the largest alpha the box allows (module docstring);
        returns whether r.qdot is already inside the box."""
        x = r.qdot
        alpha = max_alpha(self._x, l, u) if lu_solve(Jw, vw, 1e-12, self._x) else -1.0
        if self._rows_on and alpha >= 0.0:
            alpha = self._row_ratio(self._x, np.zeros(6), alpha)
        if alpha >= self.p.alpha_min:
            np.multiply(self._x, alpha, out=x)
            inside = False  # alpha x meets a bound up to rounding: clipped
        else:
            inside = self._holds(x, l, u) or self._least_squares(Jw, vw, r, l, u)
            if r.ok:
                r.status = Status.DAMPED
        r.alpha = max(alpha, 0.0)  # after the least-squares answer, which records task 2's beta
        return inside

    def _least_squares(self, Jw: Array, vw: Array, r: SolverResult, l: Array, u: Array) -> bool:
        """The damped answer broke a limit: the tasks. Writes r.qdot; returns False (not known
        to be inside the box: the caller clips)."""
        if self.two_tasks and self._well_conditioned(Jw):
            self._position_first(Jw, vw, r, l, u)
            return False
        xd = self._damped_fallback()
        if self._holds(xd, l, u):  # (already known not to, unless the two tasks were tried first)
            r.qdot[:] = xd
            return True
        sol = self._task(Jw, vw, l, u)
        if sol is None:
            r.ok, r.status = False, Status.FALLBACK  # the damped answer, clipped by the caller
            r.qdot[:] = xd
        else:
            r.qdot[:] = sol
        return False

    def _damped_fallback(self) -> Array:
        """The damped answer of the step (computed once, when first needed)."""
        if not self._xd_known:
            self._closed.damped(self._Jw, self._vw, self._prior if self._has_prior else None, self._xd)
            self._xd_known = True
        return self._xd

    def _well_conditioned(self, Jw: Array) -> bool:
        """J_w's reciprocal condition number (1-norm estimate) at least `rcond_priority`: task 1
        alone is well posed. Keeps J_w's LU factors for task 2's line."""
        la = lapack()
        self._factors = la.dgetrf(Jw)
        self._N_known = False
        lu, _, info = self._factors
        return bool(info == 0 and la.dgecon(lu, la.dlange("1", Jw), norm="1")[0] >= self.p.rcond_priority)

    def _position_first(self, Jw: Array, vw: Array, r: SolverResult, l: Array, u: Array) -> None:
        """Task 1 (the position rows), then task 2: the rotation along its direction from what
        task 1 leaves, or under an acceleration window (beta < 1) the least-squares task 2 with
        the position kept (docs/solvers.md says why)."""
        x = r.qdot
        sol = self._task(Jw[:3], vw[:3], l, u)
        if sol is None:  # the damped answer, clipped by the caller
            r.ok, r.status = False, Status.FALLBACK
            x[:] = self._damped_fallback()
            return
        np.minimum(np.maximum(sol, l), u, out=self._x1)  # inside the box exactly: task 2 has a feasible point
        np.dot(Jw[:3], self._x1, out=self._p1)
        beta = self._scaled_rotation(Jw, vw, l, u)
        if beta >= 1.0 or (beta >= 0.0 and not self.accel):
            r.alpha = beta
            x[:] = self._x
            return
        sol = None if self._sliver() else self._task(Jw[3:], vw[3:], l, u, keep=Jw[:3])
        if sol is None:
            # Near a singularity the equality J_p x = p1 and the box can leave a sliver a
            # backend calls infeasible: the same task with the position rows as a penalty of
            # weight SOFT_KEEP^2 instead, which the box alone makes feasible.
            s = self.SOFT_KEEP
            sol = self._task(np.vstack([Jw[3:], s * Jw[:3]]), np.concatenate([vw[3:], s * self._p1]), l, u)
        if sol is None:  # task 2 failed: task 1's command holds every limit
            r.ok, r.status = False, Status.FALLBACK
            sol = self._x1
        x[:] = sol

    def _scaled_rotation(self, Jw: Array, vw: Array, l: Array, u: Array) -> float:
        """Task 2 along the commanded rotation: x = x0 + beta J_w^-1 [0; v_r] with the largest
        beta in [0, 1] that holds every limit, written into self._x, where x0 = J_w^-1 [p1; 0]
        (task 1's tool velocity, no rotation) or, when x0 breaks a limit, the least rotation
        with that velocity that holds them. -1 when no x0 was found."""
        lu, piv, _ = self._factors  # J_w's, checked well-conditioned by the caller (no condition estimate again)
        getrs = lapack().dgetrs
        x0, dx = self._x0, self._dx
        self._rhs[:3], self._rhs[3:] = self._p1, 0.0
        x0[:] = getrs(lu, piv, self._rhs)[0]
        self._rhs[:3], self._rhs[3:] = 0.0, vw[3:]
        dx[:] = getrs(lu, piv, self._rhs)[0]
        if not self._holds(x0, l, u):
            held = None if self._sliver() else self._task(Jw[3:], self._zero3, l, u, keep=Jw[:3])
            if held is None:
                return -1.0
            x0[:] = held
        beta = max_alpha(dx, l - x0, u - x0)
        if self._rows_on and beta > 0.0:
            beta = self._row_ratio(dx, x0, beta)
        beta = max(beta, 0.0)
        np.multiply(dx, beta, out=self._x)
        self._x += x0
        return beta

    def _sliver(self) -> bool:
        """A limit row (set at this step) nearly in the span of the position rows: its lever
        |G_i N| [m], how far a tool rotation of 1 rad/s moves it once task 1's velocity is kept,
        below LEVER_MIN (table_reach: the flange's sphere straight above the table, 1e-6 m). With
        the position kept exactly, the row then leaves task 2 a half-space whose direction,
        G_i N / |G_i N|, rounding and a last-bit change of the state turn: an answer with a
        condition number |G_i| / |G_i N| (1e6 there, chaotic in the closed loop). The soft form
        has no such row direction."""
        if not self._rows_on:
            return False
        GN = self._G @ self._basis()
        lever = np.sqrt(np.einsum("ij,ij->i", GN, GN))
        return bool(np.any((lever < self.LEVER_MIN) & np.isfinite(self._h) & np.any(self._G != 0.0, axis=1)))

    def _basis(self) -> Array:
        """N = J_w^-1 [0; I] (6, 3): J_p N = 0, J_r N = I, the null space of task 1's position rows
        in which the backend solves task 2 (from the step's LU factors of J_w)."""
        if self._N_known:
            return self._N
        lu, piv, _ = self._factors
        getrs, N = lapack().dgetrs, self._N
        for i in range(3):  # one right-hand side at a time: OpenBLAS threads a (6, 3) one, 4 ms on average under load
            N[:, i] = getrs(lu, piv, self._E[:, i])[0]
        self._N_known = True
        return N

    def _row_ratio(self, dx: Array, x0: Array, top: float) -> float:
        """The largest beta in [0, top] with G (x0 + beta dx) <= h, or -1 if there is none."""
        Gd, slack = self._G @ dx, self._h - self._G @ x0
        lo, hi = 0.0, top
        for gi, si in zip(Gd.tolist(), slack.tolist()):
            if gi > 0.0:
                hi = min(hi, si / gi)
            elif gi < 0.0:
                lo = max(lo, si / gi)
            elif si < 0.0:
                return -1.0
        return hi if hi >= lo else -1.0

    # --------------------------------------------------------------------------------- a task

    def _task(self, A: Array, b: Array, l: Array, u: Array, keep: Array | None = None) -> Array | None:
        """min |A x - b|^2 + lambda^2 |x - prior|^2 inside the limits (and with keep x = p1 when
        keep (3, 6) is given), A (k, 6), from the backend (daqp's answer is exact, also where no
        limit binds); None when the backend failed or raised."""
        P, g = self._P, self._g
        A, b = np.ascontiguousarray(A), np.ascontiguousarray(b)  # (row slices of J_w already are)
        mujoco.mju_mulMatTMat(P, A, A)  # A^T A: MuJoCo's loop, a tenth of np.dot's cost on a transposed view
        np.add(self._P_diag, self.lam2, out=self._P_diag)
        mujoco.mju_mulMatTVec(g, A, b)
        if self._has_prior:
            g += self.lam2 * self._prior
        g *= -1.0
        G, h = (self._G, self._h) if self._rows_on else _NO_ROWS
        try:
            if keep is None:
                sol = self.backend.solve(0, P, g, l, u, G, h, None, self._p1)
            else:  # task 1's answer x1 is the anchor: inside the box, with keep x1 = p1
                sol = self.backend.solve(1, P, g, l, u, G, h, keep, self._p1, self._x1, self._basis())
        except Exception:  # a backend error is one failed step, never the end of the run
            return None
        self.result.iterations += self.backend.iterations
        return sol if sol is not None and math.isfinite(mujoco.mju_norm(sol)) else None  # NaN and inf fail
