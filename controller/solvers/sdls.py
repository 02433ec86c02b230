"""`sdls`: selectively damped least squares (Buss and Kim 2005), in velocity form.

With J_w = sum_i sigma_i u_i v_i^T and alpha_i = u_i^T v_w, each singular direction gives the
joint velocity phi_i = alpha_i v_i / sigma_i. Buss and Kim bound how far it may go by how much
tool motion it buys: with the tool's two blocks (linear rows 0-2, angular rows 3-5, both in m
after weighting) as their "end effectors",

    N_i = |u_i[0:3]| + |u_i[3:6]|                           (size of the wanted output, 1..sqrt 2)
    M_i = (1/sigma_i) sum_j |v_ij| (|J_w[0:3, j]| + |J_w[3:6, j]|)   (its worst-case output)
    gamma_i = gamma_max min(1, N_i / M_i)

and qdot = clamp(sum_i clamp(phi_i, gamma_i), gamma_max), where clamp(x, g) scales x so that
max_j |x_j| <= g. A direction is damped only when its joint motion would be large for the
tool motion it produces, i.e. near a singularity; |qdot_j| <= gamma_max always. The damping
recorded per direction is the equivalent lambda_i with sigma_i/(sigma_i^2 + lambda_i^2) =
c_i/sigma_i, c_i the clamp factor of that direction (before the final clamp): lambda_i = sigma_i sqrt(1/c_i - 1).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..rotations import Array
from .base import Context, SolverResult, param
from .closed_form import ClosedForm, DampedParams
from .registry import register


@dataclass(frozen=True)
class SDLSParams(DampedParams):
    gamma_max: float = param(20.0, "rad/s", "largest joint speed any direction (and the sum) may command", positive=True)


@register("sdls", SDLSParams, "selectively damped least squares: per-direction joint-speed clamping (Buss-Kim)")
class SDLS(ClosedForm):
    def __init__(self, params: SDLSParams, context: Context) -> None:
        super().__init__(params, context)
        self.gmax = params.gamma_max
        self._phi = np.zeros(6)
        self._colnorm = np.zeros(6)

    def _core(self, Jw: Array, vw: Array, r: SolverResult) -> None:
        svd = self.svd.compute(Jw)
        s, U, Vt = svd.s, svd.U, svd.Vt
        cn = self._colnorm
        cn[:] = np.sqrt((Jw[:3] ** 2).sum(axis=0)) + np.sqrt((Jw[3:] ** 2).sum(axis=0))
        q = r.qdot
        q[:] = 0.0
        lam = r.damping_dir
        phi = self._phi
        for i in range(6):
            si = s[i]
            if si <= 1e-12 * s[0] or si == 0.0:
                lam[i] = s[0]  # the direction is dropped; any lambda >> sigma_i says so
                continue
            a = float(U[:, i] @ vw)
            N = math.hypot(*U[:3, i]) + math.hypot(*U[3:, i])
            M = float(np.abs(Vt[i]) @ cn) / si
            gamma = self.gmax * min(1.0, N / M)
            np.multiply(Vt[i], a / si, out=phi)
            peak = float(np.abs(phi).max())
            c = gamma / peak if peak > gamma else 1.0
            lam[i] = si * math.sqrt(1.0 / c - 1.0)
            q += c * phi
        peak = float(np.abs(q).max())
        if peak > self.gmax:
            q *= self.gmax / peak
        r.damping = float(lam.max())
