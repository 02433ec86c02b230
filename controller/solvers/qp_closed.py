"""The QP's closed forms: each mode's answer where no limit binds (the fast path, solvers/qp.py).

One task (weighted mode), the damped answer about the prior p (6,) [rad/s]:

    x = p + J_w^T (J_w J_w^T + lambda^2 I)^-1 (v_w - J_w p)

Two tasks (position first): task 1's tool velocity p1 = J_p x1, x1 = p + J_p^T y with
y = (J_p J_p^T + lambda^2 I)^-1 (v_p - J_p p), so p1 = v_p - lambda^2 y, and the whole rotation:

    x = J_w^-1 [p1; v_r]

Without a prior the two-task answer is a closure over its scratch (`two_tasks_kernel`, eight
MuJoCo and numpy calls: the fast path of every step); J_w J_w^T is formed once, its top-left
block is J_p J_p^T.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import mujoco
import numpy as np

from ..rotations import Array
from .dls import DampedSolve
from .linalg import PIVOT_MIN


class ClosedForms:
    """The closed forms for damping lambda^2 = `lam2` [m^2], with their scratch made once."""

    def __init__(self, lam2: float) -> None:
        self.lam2 = lam2
        self._damped = DampedSolve().kernel
        self._A3, self._y3, self._b3 = np.empty((3, 3)), np.empty(3), np.empty(3)
        self._A6, self._y6 = np.empty((6, 6)), np.empty(6)
        self._rhs, self._t = np.empty(6), np.empty(6)
        self.two_tasks_kernel = self._bind()

    def damped(self, Jw: Array, vw: Array, prior: Array | None, out: Array) -> None:
        """out = the one task's answer (module docstring); prior None: p = 0."""
        if prior is None:
            self._damped(Jw, vw, self.lam2, out)
            return
        t = self._t
        np.dot(Jw, prior, out=t)
        np.subtract(vw, t, out=t)
        self._damped(Jw, t, self.lam2, out)
        out += prior

    def two_tasks(self, Jw: Array, vw: Array, prior: Array | None, out: Array) -> bool:
        """out = the two tasks' answer (module docstring); False (out untouched) where J_w J_w^T
        has no Cholesky factor (J_w singular)."""
        if prior is None:
            return self.two_tasks_kernel(Jw, vw, out)
        A3, y, b, rhs = self._A3, self._y3, self._b3, self._rhs
        Jp = Jw[:3]
        mujoco.mju_mulMatMatT(A3, Jp, Jp)
        A3 += self.lam2 * np.eye(3)
        mujoco.mju_cholFactor(A3, 0.0)
        np.dot(Jp, prior, out=b)
        np.subtract(vw[:3], b, out=b)
        mujoco.mju_cholSolve(y, A3, b)
        mujoco.mju_addScl(rhs[:3], vw[:3], y, -self.lam2)
        rhs[3:] = vw[3:]
        return self._inverse(Jw, rhs, out)

    def _inverse(self, J: Array, b: Array, out: Array) -> bool:
        """out = J^-1 b = J^T (J J^T)^-1 b; False where J J^T has a pivot below PIVOT_MIN."""
        mujoco.mju_mulMatMatT(self._A6, J, J)
        if mujoco.mju_cholFactor(self._A6, PIVOT_MIN) != 6:
            return False
        mujoco.mju_cholSolve(self._y6, self._A6, b)
        mujoco.mju_mulMatTVec(out, J, self._y6)
        return True

    def _bind(self) -> Callable[[Array, Array, Array], bool]:
        """`two_tasks` without a prior, as a closure (no attribute look-up). The views of J_w and
        v_w are made again only when the caller hands over other arrays (the loop hands over
        the same ones at every step)."""
        mul_mat_mat_t, chol, chol_solve, add_scl, mul_mat_t_vec = (
            mujoco.mju_mulMatMatT, mujoco.mju_cholFactor, mujoco.mju_cholSolve, mujoco.mju_addScl, mujoco.mju_mulMatTVec)
        add = np.add
        A3, lam2, rhs, A6, y6 = self._A3, self.lam2, self._rhs, np.empty((6, 6)), np.empty(6)
        lam2_I3 = lam2 * np.eye(3)
        A6_p = A6[:3, :3]
        e = np.zeros(6)  # [y; 0]: rhs = v_w - lambda^2 e in one call, [p1; v_r] (v_r - lambda^2 0 is v_r exactly)
        y3 = e[:3]
        views: list[Any] = [None, None, None]  # J_w, v_w, v_p

        def kernel(Jw: Array, vw: Array, x: Array) -> bool:
            if vw is not views[1] or Jw is not views[0]:
                views[:] = Jw, vw, vw[:3]
            mul_mat_mat_t(A6, Jw, Jw)
            add(A6_p, lam2_I3, out=A3)  # J_p J_p^T + lambda^2 I
            chol(A3, 0.0)
            chol_solve(y3, A3, views[2])
            add_scl(rhs, vw, e, -lam2)
            if chol(A6, PIVOT_MIN) != 6:
                return False
            chol_solve(y6, A6, rhs)
            mul_mat_t_vec(x, Jw, y6)
            return True

        return kernel
