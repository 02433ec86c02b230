"""`dls`: damped least squares with a fixed damping lambda,

    qdot = J_w^T (J_w J_w^T + lambda^2 I)^-1 v_w,   J_w = W J, v_w = W v (see `weights`).

It minimises |J_w qdot - v_w|^2 + lambda^2 |qdot|^2, so |qdot| <= |v_w| / (2 lambda) whatever
J is. The price is a tracking error everywhere, also far from singularities.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import cast

import mujoco
import numpy as np

from ..rotations import Array
from .base import Context, SolverResult, param
from .closed_form import ClosedForm, DampedParams
from .linalg import PIVOT_MIN
from .registry import register


@dataclass(frozen=True)
class DLSParams(DampedParams):
    damping: float = param(0.05, "m", "lambda, fixed damping", minimum=0.0, search=(0.005, 0.3, "log"))


class DampedSolve:
    """out (6,) = J^T (J J^T + lam^2 I)^-1 v, with its scratch made once.

    Five calls (A = J J^T, + lam^2 I, the Cholesky factor, the solve, J^T y): mju_* functions
    run plain C loops sized for such small matrices and allocate nothing; lam^2 I is remade
    only when lam changes. A
    numerically singular A (lam ~ 0 and J singular) falls back to least squares.
    `kernel(J, v, lam2, out)` is the same solve with lam^2 given, as a closure over the scratch:
    what the per-step paths call."""

    def __init__(self) -> None:
        self.A = np.empty((6, 6))
        self._diag = self.A.reshape(-1)[::7]
        self._y = np.empty(6)
        self.kernel = self._bind()

    def __call__(self, J: Array, v: Array, lam: float, out: Array) -> Array:
        return self.kernel(J, v, lam * lam, out)

    def _singular(self, J: Array, v: Array, lam2: float, out: Array) -> Array:
        """Least squares on the rebuilt A (the factorisation overwrote it)."""
        A, diag, y = self.A, self._diag, self._y
        np.dot(J, J.T, out=A)
        np.add(diag, lam2, out=diag)
        y[:] = cast(Array, np.linalg.lstsq(A, v, rcond=None)[0])  # float64 (numpy types it as floating)
        mujoco.mju_mulMatTVec(out, J, y)
        return out

    def _bind(self) -> Callable[[Array, Array, float, Array], Array]:
        A, y, singular = self.A, self._y, self._singular
        mul_mat_mat_t, chol, chol_solve, mul_mat_t_vec = (mujoco.mju_mulMatMatT, mujoco.mju_cholFactor,
                                                          mujoco.mju_cholSolve, mujoco.mju_mulMatTVec)
        add = np.add
        L = np.zeros((6, 6))  # lam^2 I, for the lam^2 it was last made with
        L_diag = L.reshape(-1)[::7]
        last = float("nan")

        def kernel(J: Array, v: Array, lam2: float, out: Array) -> Array:
            nonlocal last
            mul_mat_mat_t(A, J, J)
            if lam2 != last:  # a contiguous add of lam^2 I is cheaper than a strided one of the diagonal
                L_diag.fill(lam2)
                last = lam2
            add(A, L, out=A)  # + 0.0 off the diagonal: the same values
            if chol(A, PIVOT_MIN) != 6:
                return singular(J, v, lam2, out)
            chol_solve(y, A, v)
            mul_mat_t_vec(out, J, y)
            return out

        return kernel


@register("dls", DLSParams, "damped least squares with fixed damping lambda")
class DLS(ClosedForm):
    damping_fixed = True  # lambda recorded once (the loop copies damping_dir once)

    def __init__(self, params: DLSParams, context: Context) -> None:
        super().__init__(params, context)
        self.lam = params.damping
        self._lam2 = self.lam * self.lam
        self._kernel = DampedSolve().kernel
        self.result.set_damping(self.lam)  # constant: recorded once, not per step

    def _core(self, Jw: Array, vw: Array, r: SolverResult) -> None:
        self._kernel(Jw, vw, self._lam2, r.qdot)
