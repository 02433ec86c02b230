"""Damped least squares whose damping adapts to the distance from a singularity; zero damping
(the exact inverse) far from it. Both evaluate the measure on the weighted Jacobian J_w.

`dls-manipulability` (Nakamura and Hanafusa 1986), with w = sqrt(det(J_w J_w^T)) = |det J_w|:

    lambda^2 = lambda_max^2 (1 - w/w0)^2   for w < w0,  else 0.

`dls-sigma` (Chiaverini 1997; KDL's weighted DLS), with sigma_min the smallest singular value:

    lambda^2 = lambda_max^2 (1 - (sigma_min/epsilon)^2)   for sigma_min < epsilon,  else 0.

Then qdot = J_w^T (J_w J_w^T + lambda^2 I)^-1 v_w; with lambda = 0 it is J_w^-1 v_w = J^-1 v.

Neither needs an SVD. Each step forms A = J_w J_w^T and factors it (Cholesky, mju_*):
`dls-manipulability` reads w = det L off the factor of A and, with lambda = 0, solves with the
same factor (below w0 it takes w from J_w's LU instead, which is accurate near w = 0); `dls-sigma` first proves sigma_min > epsilon from the factor of A - epsilon^2 I,
and only when that fails computes sigma_min^2 as the smallest eigenvalue of A (LAPACK dsyevd).
The law is evaluated in sigma_min^2, which A gives to ~1e-15 sigma_1^2, not in sigma_min,
which it gives only to ~1e-8 sigma_1 near 0 (docs/solvers.md derives the agreement bound).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from ..rotations import Array
from .base import Context, SolverResult, Status, param
from .closed_form import ClosedForm, DampedParams
from .dls import DampedSolve
from .linalg import Gram, lapack
from .registry import register


@dataclass(frozen=True)
class ManipulabilityParams(DampedParams):
    lambda_max: float = param(0.1, "m", "damping at w = 0", minimum=0.0, search=(0.02, 0.4, "log"))
    w0: float = param(0.04, "m^6", "manipulability |det J_w| below which damping starts", positive=True,
                      search=(0.001, 0.1, "log"))


def manipulability_damping(w: float, lambda_max: float, w0: float) -> float:
    return lambda_max * (1.0 - w / w0) if w < w0 else 0.0


@register("dls-manipulability", ManipulabilityParams,
          "DLS with lambda^2 = lambda_max^2 (1 - w/w0)^2 below manipulability w0 (Nakamura-Hanafusa)")
class DLSManipulability(ClosedForm):
    def __init__(self, params: ManipulabilityParams, context: Context) -> None:
        super().__init__(params, context)
        self.lmax, self.w0 = params.lambda_max, params.w0
        self.gram = Gram()
        self._damped = DampedSolve().kernel

    def _core(self, Jw: Array, vw: Array, r: SolverResult) -> None:
        gram = self.gram
        full = gram.factor(Jw)  # A = J_w J_w^T = L L^T: |det J_w| = det L, the product of its pivots
        w = math.prod(gram.diag.tolist()) if full else 0.0
        if w < self.w0:
            # Damped: w again from J_w's LU. det L carries a relative error of ~u kappa^2 (u
            # sigma_1^2 / sigma_min^2), which near sigma_min = 0 moves lambda by ~1e-8 lambda_max
            # sigma_1^6 / w0; the LU's is ~u kappa.
            lu, _, info = lapack().dgetrf(Jw)
            w = abs(math.prod(lu.diagonal().tolist())) if info == 0 else 0.0
        lam = manipulability_damping(w, self.lmax, self.w0)
        if lam == 0.0 and full:
            if r.damping:  # zero damping already recorded (damping_dir too) unless the last step was damped
                r.set_damping(0.0)
            gram.solve_factored(Jw, vw, r.qdot)  # the exact inverse, on the factor already made
            return
        r.set_damping(lam)
        if lam == 0.0:  # lambda_max = 0 and J_w numerically singular: least squares, reported
            r.ok, r.status = False, Status.SINGULAR
        self._damped(Jw, vw, lam * lam, r.qdot)


@dataclass(frozen=True)
class SigmaParams(DampedParams):
    lambda_max: float = param(0.1, "m", "damping at sigma_min = 0", minimum=0.0, search=(0.02, 0.4, "log"))
    epsilon: float = param(0.1, "m", "smallest singular value of J_w below which damping starts", positive=True,
                           search=(0.02, 0.3, "log"))


def sigma_damping2(sigma2: float, lambda_max2: float, epsilon2: float) -> float:
    """Chiaverini's law, lambda = lambda_max sqrt(1 - (sigma_min / epsilon)^2) below epsilon, in squares: lambda^2 [m^2] from sigma^2 (>= 0), lambda_max^2 and epsilon^2."""
    return lambda_max2 * (1.0 - sigma2 / epsilon2) if sigma2 < epsilon2 else 0.0


@register("dls-sigma", SigmaParams,
          "DLS with lambda^2 = lambda_max^2 (1 - (sigma_min/eps)^2) below sigma_min eps (Chiaverini, KDL)")
class DLSSigma(ClosedForm):
    def __init__(self, params: SigmaParams, context: Context) -> None:
        super().__init__(params, context)
        self.lmax2, self.eps2 = params.lambda_max ** 2, params.epsilon ** 2
        self.gram = Gram()
        self._damped = DampedSolve().kernel

    def _core(self, Jw: Array, vw: Array, r: SolverResult) -> None:
        gram = self.gram
        if gram.positive_above(Jw, self.eps2) and gram.factor(Jw):  # sigma_min > epsilon: the exact inverse
            if r.damping:  # zero damping already recorded (damping_dir too) unless the last step was damped
                r.set_damping(0.0)
            gram.solve_factored(Jw, vw, r.qdot)
            return
        lam2 = sigma_damping2(gram.eigvals_min(Jw), self.lmax2, self.eps2)
        r.set_damping(math.sqrt(lam2))
        self._damped(Jw, vw, lam2, r.qdot)
