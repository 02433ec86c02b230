"""The QP of one stage, handed to a backend:

    minimise   1/2 x^T P x + g^T x
    subject to l <= x <= u,  G x <= h  (the limit rows),  keep x = p1  (stage 2's equality)

with x (6,) [rad/s]. daqp (the default) and OSQP are kept as persistent solver objects whose
structure is fixed once and whose values each solve updates: daqp, a dual active-set method
(exact: its answer satisfies the KKT conditions to rounding), one workspace per structure (with
or without the limit rows, with or without the equality), warm-started from the last active
set; OSQP, one per stage (A = [I; G] or [I; G; keep]). Any other installed qpsolvers backend
is called afresh. Every solve is capped at `max_iter` iterations, so that a failing one costs a
bounded time.

daqp takes stage 2 on the equality's null space: x = x1 + N z, with `anchor` x1 a point of the
box with keep x1 = p1 (task 1's answer) and `basis` N (6, 3), keep N = 0, so z (3,) has only
rows, l - x1 <= N z <= u - x1 and G N z <= h - G x1, and z = 0 holds them exactly. As three
equalities with the box, a point where task 1 left several joints at their bounds is a
degenerate vertex (more active rows than variables, the feasible set a sliver or a point), and
a last-bit change of p1 decided whether daqp called it infeasible (2 % of joint_limits' stage-2
solves): the soft form then answered another optimum, a jump of a whole acceleration window.
"""

from __future__ import annotations

import ctypes
import os
import sys
from typing import Any

import numpy as np

from ..rotations import Array

PERSISTENT = ("daqp", "osqp")
# daqp's tolerances: a constraint counts as violated beyond primal_tol [rad/s] (its default, 1e-6,
# would leave rows broken by up to 1e-6 rad/s; at 1e-10, task 2's equality J_p x = p1 through a
# corner of the box, with p1 rounded, was called infeasible), a multiplier as negative below
# -dual_tol; no proximal term (every P here is positive definite: lambda^2 I).
DAQP_SETTINGS = {"primal_tol": 1e-9, "dual_tol": 1e-12, "eps_prox": 0.0}


def available_backends() -> list[str]:
    import qpsolvers

    return sorted(set(qpsolvers.available_solvers) | set(PERSISTENT))


# The `eps` parameter, in each backend's own settings (the others are active-set or exact).
_BACKEND_TOLERANCES = {
    "proxqp": lambda eps: {"eps_abs": eps, "eps_rel": 0.0},
    "clarabel": lambda eps: {"tol_feas": eps, "tol_gap_abs": eps, "tol_gap_rel": eps},
}


class Backend:
    """`name` (daqp, osqp or another qpsolvers backend), the tolerance `eps` [-] of the
    iterative ones and the iteration cap `max_iter` of daqp and OSQP. `setup(rows)` (again
    whenever the number of limit rows changes) prepares the persistent solvers for `rows`
    limit rows."""

    def __init__(self, name: str, eps: float, max_iter: int) -> None:
        self.name, self.eps, self.max_iter = name, eps, max_iter
        self.persistent = name in PERSISTENT
        self.rows = 0
        self._stages: list[tuple[Any, Array, Array, Array]] = []  # OSQP, per stage: solver, A's values, l, u
        self._daqp: dict[tuple[int, bool], _Daqp] = {}
        self.iterations = 0  # iterations of the last `solve` (daqp and OSQP; 0 for the others)

    def setup(self, rows: int) -> None:
        self.rows = rows
        self._daqp = {}
        if self.name == "osqp":
            self._setup_osqp((rows, rows + 3))

    def _setup_osqp(self, extra: tuple[int, ...]) -> None:
        import osqp
        import scipy.sparse as sp

        pattern = sp.csc_matrix(np.triu(np.ones((6, 6))))
        rows = pattern.indices.copy()
        cols = np.repeat(np.arange(6), np.diff(pattern.indptr))
        self._Px = np.empty(len(rows))
        self._P_index = rows * 6 + cols  # where OSQP's upper-triangle values sit in P.ravel()
        P0 = sp.csc_matrix((np.triu(np.eye(6))[rows, cols], pattern.indices, pattern.indptr), shape=(6, 6))
        settings = {"verbose": False, "warm_starting": True, "polishing": True, "eps_abs": self.eps,
                    "eps_rel": self.eps, "max_iter": int(self.max_iter)}
        self._stages = []
        for n in extra:
            # CSC values column by column: 1 (the identity's row j), then the `n` dense rows.
            Ax = np.zeros((6, 1 + n))
            Ax[:, 0] = 1.0
            A = sp.csc_matrix((Ax.ravel(), np.concatenate([[j] + list(range(6, 6 + n)) for j in range(6)]),
                               np.arange(0, 6 * (1 + n) + 1, 1 + n)), shape=(6 + n, 6))
            lo, hi = np.full(6 + n, -np.inf), np.full(6 + n, np.inf)
            solver = osqp.OSQP()
            solver.setup(P0, np.zeros(6), A, lo, hi, **settings)
            self._stages.append((solver, Ax, lo, hi))

    def solve(self, i: int, P: Array, g: Array, l: Array, u: Array, G: Array, h: Array,
              keep: Array | None, p1: Array, anchor: Array | None = None, basis: Array | None = None) -> Array | None:
        """Stage i's minimiser (i = 1 with the equality keep (3, 6) x = p1 (3,), else 0; P (6, 6),
        g (6,), the box l, u (6,), rows G (m, 6) x <= h (m,), m = 0 or `rows`), or None when the
        backend did not solve it. With keep, daqp also needs `anchor` x1 (6,) and `basis` N (6,
        3) (module docstring); the other backends take the equality as it is."""
        self.iterations = 0
        if self.name == "daqp":
            key = (len(h), keep is not None)
            solver = self._daqp.get(key)
            if solver is None:
                solver = self._daqp[key] = _Daqp(len(h), keep is not None, self.max_iter)
            if keep is None:
                x = solver.solve(P, g, l, u, G, h)
            else:
                if anchor is None or basis is None:
                    raise ValueError("qp_backend.Backend.solve: daqp's stage 2 (keep given) needs anchor (6,) and basis (6, 3)")
                x = solver.solve_kept(P, g, l, u, G, h, anchor, basis)
            self.iterations = solver.iterations
            return x
        if self.name == "osqp":
            return self._solve_osqp(i, P, g, l, u, G, h, keep, p1)
        import qpsolvers

        opts = _BACKEND_TOLERANCES.get(self.name, lambda eps: {})(self.eps)
        Gc, hc = (G.copy(), h.copy()) if len(h) else (None, None)
        A, b = (keep.copy(), p1.copy()) if keep is not None else (None, None)
        return qpsolvers.solve_qp(P, g, Gc, hc, A, b, lb=l.copy(), ub=u.copy(), solver=self.name, **opts)

    def _solve_osqp(self, i: int, P: Array, g: Array, l: Array, u: Array, G: Array, h: Array,
                    keep: Array | None, p1: Array) -> Array | None:
        solver, Ax, lo, hi = self._stages[i]
        m = self.rows
        lo[:6], hi[:6] = l, u
        if len(h):
            hi[6:6 + m] = h
            Ax[:, 1:1 + m] = G.T
        else:  # the rows are off at this step
            hi[6:6 + m] = np.inf
            Ax[:, 1:1 + m] = 0.0
        if keep is not None:
            Ax[:, 1 + m:] = keep.T
            lo[6 + m:] = p1
            hi[6 + m:] = p1
        np.take(P.ravel(), self._P_index, out=self._Px)
        if Ax.shape[1] > 1:
            solver.update(Px=self._Px, q=g, l=lo, u=hi, Ax=Ax.ravel())
        else:
            solver.update(Px=self._Px, q=g, l=lo, u=hi)
        # A failed solve is reported by its status (handled by the caller), not raised;
        # said explicitly, as osqp warns on every call that leaves the default.
        res = _quiet(solver.solve)
        self.iterations = int(res.info.iter)
        if res.info.status_val not in (1, 2):  # solved, solved inaccurate
            return None
        return res.x


class _Daqp:
    """One daqp workspace (daqp.Model) for `rows` limit rows: over x (6,) with the box as simple
    bounds, or, when `keep`, over z (3,) with the box and the rows as general rows (the null
    space of stage 2's equality, module docstring). Its structure is fixed at set-up, its values
    updated by each solve, which starts from the last solve's active set (after a failed one,
    from none)."""

    def __init__(self, rows: int, keep: bool, max_iter: int) -> None:
        import daqp

        self.rows, self.keep = rows, keep
        if keep:  # z (3,): rows [N; G N] z within [l - x1, u - x1] and below h - G x1
            n, m, simple = 3, 6 + rows, 0
            self._H, self._f, self._PN = np.empty((3, 3)), np.empty(3), np.empty((6, 3))
            self._t, self._hx, self._norm = np.empty(6), np.empty(rows), np.empty(rows)
        else:  # x (6,): the box as simple bounds, then the rows
            n, m, simple = 6, rows, 6
        self.A = np.zeros((m, n))
        self.bu, self.bl = np.full(simple + m, np.inf), np.full(simple + m, -np.inf)
        self.sense = np.zeros(simple + m, dtype=np.int32)
        self.model = daqp.Model()
        self.model.setup(np.eye(n), np.zeros(n), self.A, self.bu, self.bl, self.sense)
        self.model.settings = {**DAQP_SETTINGS, "iter_limit": int(max_iter)}
        self.iterations = 0
        self.flag = 0
        self._cold = False  # the last solve failed: the next starts from no active set

    def solve(self, P: Array, g: Array, l: Array, u: Array, G: Array, h: Array) -> Array | None:
        r = self.rows
        self.bl[:6], self.bu[:6] = l, u
        if r:
            self.A[:] = G
            self.bu[6:] = h
        return self._solve(P, g)

    def solve_kept(self, P: Array, g: Array, l: Array, u: Array, G: Array, h: Array,
                   x1: Array, N: Array) -> Array | None:
        """min 1/2 x^T P x + g^T x over x = x1 + N z within the box and the rows: x (6,)."""
        H, f, PN, t = self._H, self._f, self._PN, self._t
        np.dot(P, N, out=PN)
        np.dot(N.T, PN, out=H)  # N^T P N
        np.dot(P, x1, out=t)
        t += g
        np.dot(N.T, t, out=f)  # N^T (P x1 + g)
        A, bl, bu = self.A, self.bl, self.bu
        A[:6] = N
        np.subtract(l, x1, out=bl[:6])
        np.subtract(u, x1, out=bu[:6])
        if self.rows:
            # The rows as x1 holds them (task 1 held them to primal_tol), so that z = 0 holds them
            # exactly; each scaled to a unit normal in z: a row nearly parallel to the position
            # rows (table_reach's, |G N| ~ 1e-6 |G|) is otherwise below daqp's zero_tol, dropped.
            GN, c, norm = A[6:], bu[6:], self._norm
            np.dot(G, N, out=GN)
            np.dot(G, x1, out=self._hx)
            np.subtract(h, self._hx, out=c)
            np.maximum(c, 0.0, out=c)
            np.sqrt(np.einsum("ij,ij->i", GN, GN), out=norm)
            free = norm == 0.0  # rows off (G = 0), or exactly in the position rows' span: z cannot move them
            norm[free] = 1.0
            c[free] = np.inf
            GN /= norm[:, None]
            c /= norm
        z = self._solve(H, f)
        if z is None:
            return None
        x = N @ z
        x += x1
        return x

    def _solve(self, H: Array, f: Array) -> Array | None:
        if self.A.shape[0]:
            self.model.update(H=H, f=f, A=self.A, bupper=self.bu, blower=self.bl,
                              sense=self.sense if self._cold else None)
        else:
            self.model.update(H=H, f=f, bupper=self.bu, blower=self.bl, sense=self.sense if self._cold else None)
        x, _, flag, info = self.model.solve()
        self.iterations = int(info["iterations"])
        self._cold = flag < 1
        self.flag = flag  # daqp's exit flag: 1 solved; -1 infeasible, -2 cycling, -4 iteration cap, ...
        return x if flag >= 1 else None


_libc: Any = None


def _quiet(solve: Any) -> Any:
    """`solve(raise_error=False)` with the stdout descriptor pointed at /dev/null: OSQP 1.1
    prints "Polishing not needed" from C on stdout, verbose or not, which would corrupt a
    caller's own output (`rrc run --summary -`). Only this call is muted; Python's buffer and
    C's are flushed first, so nothing printed before or after goes astray. A stdout without a
    descriptor (a notebook, a test's capture) is left alone."""
    global _libc
    try:
        fd = sys.stdout.fileno()
    except (AttributeError, ValueError, OSError):
        return solve(raise_error=False)
    if _libc is None:
        _libc = ctypes.CDLL(None)
    sys.stdout.flush()
    saved = os.dup(fd)
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull, fd)
        return solve(raise_error=False)
    finally:
        _libc.fflush(None)
        os.dup2(saved, fd)
        os.close(saved)
        os.close(devnull)
