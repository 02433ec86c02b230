"""`dls`: damped least squares, qdot = J^T (J J^T + lambda^2 I)^-1 v.

It minimises |J qdot - v|^2 + lambda^2 |qdot|^2, so |qdot| <= |v| / (2 lambda) whatever J is.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.linalg import lapack

from ..rotations import Array
from .base import Context, SolverResult, Status, param
from .registry import register


@dataclass(frozen=True)
class DLSParams:
    damping: float = param(0.05, "m", "lambda, fixed damping", minimum=0.0)


def damped_solve(J: Array, v: Array, lam: float, A: Array, out: Array) -> Array:
    """out (6,) = J^T (J J^T + lam^2 I)^-1 v, using the scratch matrix A (6, 6)."""
    np.dot(J, J.T, out=A)
    A.flat[:: A.shape[0] + 1] += lam * lam
    c, info = lapack.dpotrf(A, lower=False)
    if info == 0:
        y, info = lapack.dpotrs(c, v, lower=False)
    if info != 0:  # J J^T singular and no damping: fall back to least squares
        y = np.linalg.lstsq(A, v, rcond=None)[0]
    np.dot(J.T, y, out=out)
    return out


@register("dls", DLSParams, "damped least squares with fixed damping lambda")
class DLS:
    def __init__(self, params: DLSParams, context: Context) -> None:
        self.lam = params.damping
        self.result = SolverResult(damping=self.lam)
        self._A = np.empty((6, 6))

    def solve(self, J: Array, v: Array, q: Array) -> SolverResult:
        damped_solve(J, v, self.lam, self._A, self.result.qdot)
        self.result.status = Status.OK
        return self.result
