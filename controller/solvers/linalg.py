"""Small dense linear algebra shared by the solvers: a per-step SVD cache, the SVD-form
damped solve, and the derivative of the geometric Jacobian with respect to the joints."""

from __future__ import annotations

from functools import cache
from typing import Any

import numpy as np

from ..rotations import Array


@cache
def lapack() -> Any:
    """scipy.linalg.lapack, imported on first use: importing scipy.linalg takes about 0.16 s,
    which a command whose solver needs no LAPACK (dls) should not pay at start-up."""
    from scipy.linalg import lapack as module

    return module


class SVD:
    """J_w = U diag(s) V^T, computed at most once per step (`reset` at the step's start).

    LAPACK's dgesdd is called directly: it is what `np.linalg.svd` runs (same factors, bit for
    bit) without its Python wrapper, which costs about as much again as the factorisation.
    Its Fortran-ordered factors are copied into the C-ordered U, s, Vt made once, so that the
    products below keep the memory layout (and so the rounding) they always had."""

    def __init__(self) -> None:
        self.U = np.zeros((6, 6))
        self.s = np.zeros(6)
        self.Vt = np.zeros((6, 6))
        self.valid = False
        self._y = np.zeros(6)

    def reset(self) -> None:
        self.valid = False

    def compute(self, Jw: Array) -> SVD:
        if not self.valid:
            U, s, Vt, info = lapack().dgesdd(Jw)
            if info != 0:  # no convergence or a NaN: numpy raises LinAlgError, as before
                U, s, Vt = np.linalg.svd(Jw)
            self.U[:], self.s[:], self.Vt[:] = U, s, Vt
            self.valid = True
        return self

    def solve(self, f: Array, v: Array, out: Array) -> Array:
        """out = V diag(f) U^T v: with f_i = 1/s_i the inverse, with s_i/(s_i^2 + lambda_i^2)
        the damped solution with per-direction damping lambda_i."""
        np.dot(self.U.T, v, out=self._y)
        self._y *= f
        np.dot(self.Vt.T, self._y, out=out)
        return out


def damped_factors(s: Array, lam: Array, out: Array) -> Array:
    """out_i = s_i / (s_i^2 + lam_i^2), and 0 where both are 0 (the pseudo-inverse's choice).

    Six scalars: a Python loop over lists costs a fraction of the five numpy calls over
    6-vectors it replaces, and IEEE arithmetic gives the same bits either way."""
    f = []
    for si, li in zip(s.tolist(), lam.tolist()):
        den = si * si + li * li
        f.append(si / den if den > 0.0 else 0.0)
    out[:] = f
    return out


def jacobian_derivative(J: Array) -> Array:
    """H (6, 6, 6), H[j] = dJ/dq_j, for a chain of revolute joints ordered base to tip, from
    its geometric Jacobian alone (rows [linear; angular], columns Jv_i = z_i x (p - p_i), z_i):

        j <= i:  dJv_i/dq_j = z_j x Jv_i,   dz_i/dq_j = z_j x z_i
        j >  i:  dJv_i/dq_j = z_i x Jv_j,   dz_i/dq_j = 0

    (joint j moves the axis z_i and the point p - p_i of every later joint i rigidly, and a
    later joint j moves only the tool point, by Jv_j). Any frame, as long as both blocks of J
    are in the same one."""
    Jv, z = J[:3].T, J[3:].T  # (6, 3): one row per joint
    zxv = np.cross(z[:, None, :], Jv[None, :, :])  # [a, b] = z_a x Jv_b
    zxz = np.cross(z[:, None, :], z[None, :, :])   # [a, b] = z_a x z_b
    upper = np.triu(np.ones((6, 6), bool))          # [j, i]: j <= i
    H = np.empty((6, 6, 6))
    lin = np.where(upper[:, :, None], zxv, zxv.transpose(1, 0, 2))  # (j, i, 3)
    ang = np.where(upper[:, :, None], zxz, 0.0)
    H[:, :3, :] = lin.transpose(0, 2, 1)
    H[:, 3:, :] = ang.transpose(0, 2, 1)
    return H
