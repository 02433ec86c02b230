"""`dls`: damped least squares with a fixed damping lambda,

    qdot = J_w^T (J_w J_w^T + lambda^2 I)^-1 v_w,   J_w = W J, v_w = W v (see `weights`).

It minimises |J_w qdot - v_w|^2 + lambda^2 |qdot|^2, so |qdot| <= |v_w| / (2 lambda) whatever
J is. The price is a tracking error everywhere, also far from singularities.
"""

from __future__ import annotations

import ctypes
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import cast

import mujoco
import numpy as np

from .. import native
from ..rotations import Array
from .base import Context, SolverResult, Status, param
from .closed_form import ClosedForm, DampedParams
from .linalg import PIVOT_MIN
from .registry import register

SOURCE = Path(__file__).with_name("damped_solve.c")


@dataclass(frozen=True)
class DLSParams(DampedParams):
    damping: float = param(0.05, "m", "lambda, fixed damping", minimum=0.0, search=(0.005, 0.3, "log"))


class DampedSolve:
    """out (6,) = J^T (J J^T + lam^2 I)^-1 v, with its scratch made once.

    Five MuJoCo calls (A = J J^T, its diagonal + lam^2, the Cholesky factor, the solve, J^T y):
    mju_* functions run plain C loops sized for such small matrices and allocate nothing. From
    Python each costs a pybind call of about 0.6 us, more than its arithmetic, so the five are
    one compiled call when `damped_solve.c` builds (controller/native.py; `native` says whether
    it did), with the same numbers bit for bit; the arrays' addresses are taken once per set of
    arrays (the loop passes the same ones every step). A numerically singular A (lam ~ 0 and J
    singular) falls back to least squares. `kernel(J, v, lam2, out)` is the same solve with
    lam^2 given, as a closure over the scratch (no attribute lookups): what the per-step paths
    call. `native_ok=False`: the Python calls only."""

    def __init__(self, native_ok: bool = True) -> None:
        self.A = np.empty((6, 6))
        self._diag = self.A.reshape(-1)[::7]
        self._y = np.empty(6)
        lib = native.load(SOURCE) if native_ok else None
        self.native = lib is not None
        self.kernel = self._bind() if lib is None else self._bind_native(lib)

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
        A, diag, y, singular = self.A, self._diag, self._y, self._singular
        mul_mat_mat_t, chol, chol_solve, mul_mat_t_vec = (mujoco.mju_mulMatMatT, mujoco.mju_cholFactor,
                                                          mujoco.mju_cholSolve, mujoco.mju_mulMatTVec)
        add = np.add

        def kernel(J: Array, v: Array, lam2: float, out: Array) -> Array:
            mul_mat_mat_t(A, J, J)
            add(diag, lam2, out=diag)
            if chol(A, PIVOT_MIN) != 6:
                return singular(J, v, lam2, out)
            chol_solve(y, A, v)
            mul_mat_t_vec(out, J, y)
            return out

        return kernel

    def _bind_native(self, lib: ctypes.CDLL) -> Callable[[Array, Array, float, Array], Array]:
        c = lib.rrc_damped_solve
        c.argtypes, c.restype = [ctypes.c_void_p, ctypes.c_double], ctypes.c_int
        python, singular = self._bind(), self._singular
        A, y = self.A, self._y
        b = _Bound(A=A.ctypes.data, y=y.ctypes.data, pivot_min=PIVOT_MIN)
        at = ctypes.addressof(b)
        bJ = bv = bo = None  # the arrays whose addresses b holds

        def kernel(J: Array, v: Array, lam2: float, out: Array, _keep: object = (A, y, b)) -> Array:
            # _keep: b holds raw addresses; the kernel keeps what they point into alive
            nonlocal bJ, bv, bo
            if J is not bJ or v is not bv or out is not bo:
                if not (_c_array(J, (6, 6)) and _c_array(v, (6,)) and _c_array(out, (6,))):
                    return python(J, v, lam2, out)
                bJ, bv, bo = J, v, out
                b.J, b.v, b.out = J.ctypes.data, v.ctypes.data, out.ctypes.data
            if c(at, lam2):
                return out
            return singular(J, v, lam2, out)

        return kernel


class _Bound(ctypes.Structure):
    """damped_solve.c's Bound."""

    _fields_ = [("J", ctypes.c_void_p), ("v", ctypes.c_void_p), ("out", ctypes.c_void_p), ("A", ctypes.c_void_p),
                ("y", ctypes.c_void_p), ("pivot_min", ctypes.c_double)]


def _c_array(x: Array, shape: tuple[int, ...]) -> bool:
    return x.shape == shape and x.dtype == np.float64 and x.flags.c_contiguous and x.flags.writeable


@register("dls", DLSParams, "damped least squares with fixed damping lambda")
class DLS(ClosedForm):
    def __init__(self, params: DLSParams, context: Context) -> None:
        super().__init__(params, context)
        self.lam = params.damping
        self._solve = DampedSolve()
        self.result.set_damping(self.lam)  # constant: recorded once, not per step
        # With unit weights and no approach scaling (the defaults) the frame of ClosedForm.solve
        # does nothing but call _core: then `solve` is the damped solve and the cap alone.
        if self.unweighted and not self.safety.approach:
            self.solve = self._direct()  # type: ignore[method-assign, assignment]

    def _direct(self) -> Callable[[Array, Array, Array], SolverResult]:
        """`solve` as a closure: the damped kernel, the cap and the acceleration limit, no
        lookups per call."""
        r, kernel, lam2, safety = self.result, self._solve.kernel, self.lam * self.lam, self.safety
        uniform, norm_ok, cap, norm, OK = safety.uniform, safety._norm_ok, safety.cap, mujoco.mju_norm, Status.OK
        accel, limit_change = safety.accel, safety.limit_change

        def solve(J: Array, v: Array, q: Array) -> SolverResult:
            r.ok, r.status, r.alpha = True, OK, 1.0
            kernel(J, v, lam2, r.qdot)
            if uniform and norm(r.qdot) > norm_ok:
                cap(r)
            if accel:
                limit_change(r)
            return r

        return solve

    def _core(self, Jw: Array, vw: Array, r: SolverResult) -> None:
        self._solve(Jw, vw, self.lam, r.qdot)
