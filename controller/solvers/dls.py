"""`dls`: damped least squares with a fixed damping lambda,

    qdot = J_w^T (J_w J_w^T + lambda^2 I)^-1 v_w,   J_w = W J, v_w = W v (see `weights`).

It minimises |J_w qdot - v_w|^2 + lambda^2 |qdot|^2, so |qdot| <= |v_w| / (2 lambda) whatever
J is. The price is a tracking error everywhere, also far from singularities.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import cast

import numpy as np
from scipy.linalg import lapack

from ..rotations import Array
from .base import Context, SolverResult, param
from .closed_form import ClosedForm, DampedParams
from .registry import register


@dataclass(frozen=True)
class DLSParams(DampedParams):
    damping: float = param(0.05, "m", "lambda, fixed damping", minimum=0.0)


class DampedSolve:
    """out (6,) = J^T (J J^T + lam^2 I)^-1 v, with its scratch made once.

    The per-step cost is four small calls (J J^T, its diagonal, the Cholesky solve, J^T y):
    the diagonal is a strided view made here (`A.flat[::7] += x` builds an iterator and a
    temporary each call), and LAPACK's dposv (dpotrf then dpotrs in one call) factors A and
    solves into y in place (A is symmetric, so its Fortran-ordered view A.T is the same
    matrix and f2py needs no copy)."""

    def __init__(self) -> None:
        self.A = np.empty((6, 6))
        self._diag = self.A.reshape(-1)[::7]
        self._y = np.empty(6)

    def __call__(self, J: Array, v: Array, lam: float, out: Array) -> Array:
        A, y = self.A, self._y
        np.dot(J, J.T, out=A)
        np.add(self._diag, lam * lam, out=self._diag)
        y[:] = v
        _, y, info = lapack.dposv(A.T, y, lower=False, overwrite_a=True, overwrite_b=True)
        if info != 0:  # J J^T singular and no damping: least squares (A was overwritten: rebuild)
            np.dot(J, J.T, out=A)
            np.add(self._diag, lam * lam, out=self._diag)
            y = cast(Array, np.linalg.lstsq(A, v, rcond=None)[0])  # float64 (numpy types it as floating)
        np.dot(J.T, y, out=out)
        return out


@register("dls", DLSParams, "damped least squares with fixed damping lambda")
class DLS(ClosedForm):
    def __init__(self, params: DLSParams, context: Context) -> None:
        super().__init__(params, context)
        self.lam = params.damping
        self._solve = DampedSolve()
        self.result.set_damping(self.lam)  # constant: recorded once, not per step

    def _core(self, Jw: Array, vw: Array, r: SolverResult) -> None:
        self._solve(Jw, vw, self.lam, r.qdot)
