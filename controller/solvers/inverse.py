"""`inverse`: the exact solution of J qdot = v, with no protection near singularities
(unless the shared joint-speed safety options are switched on, see `safety`)."""

from __future__ import annotations

from dataclasses import dataclass

from ..rotations import Array
from .base import Context, SolverResult, Status, param
from .closed_form import ClosedForm, ClosedFormParams
from .linalg import lapack
from .registry import register


@dataclass(frozen=True)
class InverseParams(ClosedFormParams):
    rcond_min: float = param(1e-12, "-", "reciprocal condition number (1-norm estimate) below "
                             "which J counts as numerically singular", positive=True)


def lu_solve(J: Array, v: Array, rcond_min: float, out: Array,
             factors: tuple[Array, Array, int] | None = None) -> bool:
    """out = J^-1 v; False (out untouched) when J is numerically singular. `factors` is
    `lapack.dgetrf(J)` when the caller already has it (it is not recomputed)."""
    la = lapack()
    lu, piv, info = la.dgetrf(J) if factors is None else factors
    rcond = 0.0
    if info == 0:
        # The 1-norm of J (largest column sum of |J|): LAPACK's dlange sums in the same order
        # as np.abs(J).sum(axis=0).max() and allocates nothing in Python.
        rcond, _ = la.dgecon(lu, la.dlange("1", J), norm="1")
    if info != 0 or not rcond >= rcond_min:
        return False
    x, _ = la.dgetrs(lu, piv, v)
    out[:] = x
    return True


@register("inverse", InverseParams, "exact J^-1 v; fails (commands zero) where J is numerically singular")
class Inverse(ClosedForm):
    damping_fixed = True  # never damped (the loop copies damping_dir once)

    def __init__(self, params: InverseParams, context: Context) -> None:
        super().__init__(params, context)
        self.rcond_min = params.rcond_min
        self.result.set_damping(0.0)  # never damped: recorded once, not per step

    def _core(self, Jw: Array, vw: Array, r: SolverResult) -> None:
        if not lu_solve(Jw, vw, self.rcond_min, r.qdot):
            r.qdot[:] = 0.0
            r.ok, r.status = False, Status.SINGULAR
