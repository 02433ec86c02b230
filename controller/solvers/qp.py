"""`qp`: least-squares twist tracking inside joint position and velocity limits.

    minimise   |J qdot - v|^2 + lambda^2 |qdot|^2
    subject to lb <= qdot <= ub,
    lb = max(-qdot_max, k (q_min + margin - q)),  ub = min(qdot_max, k (q_max - margin - q))

The position bounds make a joint approach its limit exponentially at rate k [1/s], so it
slows down before the limit instead of being stopped at it. The problem is convex, so when
the unconstrained minimiser (the damped least-squares solution) lies inside the box it is
the answer and no QP is solved. Otherwise OSQP, kept as one persistent, warm-started solver
object, solves it; the result is clipped to the box because OSQP's tolerance leaves errors
of order eps on active bounds. Any other installed qpsolvers backend can be named instead.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import UnknownNameError
from ..rotations import Array
from .base import Context, SolverResult, Status, param
from .dls import damped_solve
from .registry import register


@dataclass(frozen=True)
class QPParams:
    damping: float = param(0.01, "m", "lambda, regularisation of |qdot|^2", positive=True)
    limit_gain: float = param(20.0, "1/s", "k, rate at which a joint may close on its position limit", positive=True)
    limit_margin: float = param(0.0, "rad", "kept clear of each position limit", minimum=0.0)
    backend: str = param("osqp", "-", "QP backend: osqp (persistent) or any installed qpsolvers solver")
    eps: float = param(1e-7, "-", "OSQP absolute and relative tolerance", positive=True)


def available_backends() -> list[str]:
    import qpsolvers

    return sorted(set(qpsolvers.available_solvers) | {"osqp"})


@register("qp", QPParams, "QP inside joint position and velocity limits (OSQP by default)")
class QP:
    def __init__(self, params: QPParams, context: Context) -> None:
        if params.backend not in available_backends():
            raise UnknownNameError("QP backend", params.backend, available_backends(),
                                   "Install more with: pip install 'qpsolvers[open_source_solvers]'")
        self.p = params
        lim = context.limits
        self.vmax = np.asarray(lim.velocity, float)
        self.lo = np.asarray(lim.lower, float) + params.limit_margin
        self.hi = np.asarray(lim.upper, float) - params.limit_margin
        self.lam2 = params.damping**2
        self.result = SolverResult(damping=params.damping)
        self._A = np.empty((6, 6))
        self._P = np.empty((6, 6))
        self._g = np.empty(6)
        self._l = np.empty(6)
        self._u = np.empty(6)
        self._osqp = None
        if params.backend == "osqp":
            self._setup_osqp()

    def _setup_osqp(self) -> None:
        import osqp
        import scipy.sparse as sp

        # The sparsity pattern is the full upper triangle, whatever the values: fixed once.
        pattern = sp.csc_matrix(np.triu(np.ones((6, 6))))
        self._rows = pattern.indices.copy()
        self._cols = np.repeat(np.arange(6), np.diff(pattern.indptr))
        self._Px = np.empty(len(self._rows))
        P0 = sp.csc_matrix((np.triu(np.eye(6))[self._rows, self._cols], pattern.indices, pattern.indptr), shape=(6, 6))
        self._osqp = osqp.OSQP()
        self._osqp.setup(P0, np.zeros(6), sp.identity(6, format="csc"), -self.vmax, self.vmax,
                         verbose=False, warm_starting=True, polishing=True,
                         eps_abs=self.p.eps, eps_rel=self.p.eps, max_iter=4000)

    def solve(self, J: Array, v: Array, q: Array) -> SolverResult:
        r = self.result
        l, u = self._l, self._u
        np.subtract(self.lo, q, out=l)
        l *= self.p.limit_gain
        np.clip(l, -self.vmax, self.vmax, out=l)
        np.subtract(self.hi, q, out=u)
        u *= self.p.limit_gain
        np.clip(u, -self.vmax, self.vmax, out=u)
        x = r.qdot
        damped_solve(J, v, self.p.damping, self._A, x)
        r.iterations = 0
        if np.all(x >= l) and np.all(x <= u):
            r.ok, r.status = True, Status.OK
            return r
        np.dot(J.T, J, out=self._P)
        self._P.flat[::7] += self.lam2
        np.dot(J.T, v, out=self._g)
        self._g *= -1.0
        sol = self._solve_box()
        if sol is None:
            # Keep moving where the box allows: the damped solution, clipped.
            r.ok, r.status = False, Status.FALLBACK
        else:
            x[:] = sol
            r.ok, r.status = True, Status.OK
        np.clip(x, l, u, out=x)
        return r

    def _solve_box(self) -> Array | None:
        if self._osqp is not None:
            np.take(self._P.ravel(), self._rows * 6 + self._cols, out=self._Px)
            self._osqp.update(Px=self._Px, q=self._g, l=self._l, u=self._u)
            res = self._osqp.solve()
            self.result.iterations = int(res.info.iter)
            if res.info.status_val not in (1, 2):  # solved, solved inaccurate
                return None
            return res.x
        import qpsolvers

        return qpsolvers.solve_qp(self._P, self._g, lb=self._l, ub=self._u, solver=self.p.backend)
