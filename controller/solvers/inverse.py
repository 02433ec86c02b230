"""`inverse`: the exact solution of J qdot = v, with no protection near singularities."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.linalg import lapack

from ..rotations import Array
from .base import Context, SolverResult, Status, param
from .registry import register


@dataclass(frozen=True)
class InverseParams:
    rcond_min: float = param(1e-12, "-", "reciprocal condition number (1-norm estimate) below "
                             "which J counts as numerically singular", positive=True)


@register("inverse", InverseParams, "exact J^-1 v; fails (commands zero) where J is numerically singular")
class Inverse:
    def __init__(self, params: InverseParams, context: Context) -> None:
        self.params = params
        self.result = SolverResult()

    def solve(self, J: Array, v: Array, q: Array) -> SolverResult:
        r = self.result
        lu, piv, info = lapack.dgetrf(J)
        rcond = 0.0
        if info == 0:
            rcond, _ = lapack.dgecon(lu, np.abs(J).sum(axis=0).max(), norm="1")
        if info != 0 or rcond < self.params.rcond_min:
            r.qdot[:] = 0.0
            r.ok, r.status = False, Status.SINGULAR
            return r
        x, _ = lapack.dgetrs(lu, piv, v)
        r.qdot[:] = x
        r.ok, r.status = True, Status.OK
        return r
