"""`dls`: damped least squares with a fixed damping lambda,

    qdot = J_w^T (J_w J_w^T + lambda^2 I)^-1 v_w,   J_w = W J, v_w = W v (see `weights`).

It minimises |J_w qdot - v_w|^2 + lambda^2 |qdot|^2, so |qdot| <= |v_w| / (2 lambda) whatever
J is. The price is a tracking error everywhere, also far from singularities.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.linalg import lapack

from ..rotations import Array
from .base import Context, SolverResult, param
from .closed_form import ClosedForm, DampedParams
from .registry import register



@dataclass(frozen=True)
class DLSParams(DampedParams):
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
class DLS(ClosedForm):
    def __init__(self, params: DLSParams, context: Context) -> None:
        super().__init__(params, context)
        self.lam = params.damping
        self._A = np.empty((6, 6))

    def _core(self, Jw: Array, vw: Array, r: SolverResult) -> None:
        damped_solve(Jw, vw, self.lam, self._A, r.qdot)
        r.set_damping(self.lam)
