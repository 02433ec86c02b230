"""Joint-speed safety shared by the closed-form solvers: uniform scaling and approach scaling.

Uniform scaling (`speed_scaling = "uniform"`): after the solve, if any |qdot_i| exceeds its
limit, the whole qdot is divided by max_i |qdot_i| / limit_i, so the fastest joint runs at
its limit and the direction of qdot (hence of the tool motion, J qdot) is kept. Status SCALED.

Approach scaling (`approach = "on"`), before the solve, on the weighted twist v_w: with
kappa the condition number of J_w,

    s = 1 for kappa <= cond_slow,  (cond_stop - kappa)/(cond_stop - cond_slow) between,  0 above,

and only the part of v_w that drives toward the singularity is multiplied by s.
"Toward" is decided to first order from the kinematics, not from history: the gradient of
log kappa over the joints is

    g_j = u_1^T W dJ/dq_j v_1 / s_1 - u_6^T W dJ/dq_j v_6 / s_6

(u_k, v_k the k-th output and input singular vectors, dJ/dq_j from `linalg.jacobian_derivative`),
so the nominal command qdot = J_w^-1 v_w changes log kappa at the rate g . qdot = m . v_w with
m = J_w^-T g = U diag(1/s) V^T g, the twist direction along which the condition number rises
fastest. Near a singularity m lies along the weakest output direction u_6 (the 1/s_6 factor
dominates). If m . v_w > 0 the command approaches the singularity and its component along
m_hat = m/|m| is scaled: v_w <- v_w - (1 - s) (v_w . m_hat) m_hat, so kappa rises at s times
the nominal rate and stops rising at cond_stop; every other component, and any command with
m . v_w <= 0 (moving away or along), is passed at full speed, so the arm can always leave.
Status SLOWED, `alpha` = s.

Acceleration limiting (whenever the limits have accelerations a_max), last: with qdot_prev the
previous command (zero before the first step: the arm starts at rest) and d = qdot - qdot_prev,
if any |d_i| > a_max_i dt the change is divided by max_i |d_i| / (a_max_i dt), so

    qdot <- qdot_prev + d / max_i(|d_i| / (a_max_i dt)),

which keeps the direction of the change and reaches the limit on the joint that needs most.
Applied after the speed scaling, the result is a convex combination of two commands within
the speed limits, so it is within them too. Status ACCEL.

Position limits (`position_limits = "on"`, the default), last, on the measured q: each joint's
command is clipped to the box qp uses (solvers/qp_box.py) without its speed and acceleration
rows,

    k (q_min + m - q) <= qdot_i <= k (q_max - m - q),   and, with acceleration limits,
    -sqrt(0.8 a_max (q - q_min - m)) <= qdot_i <= sqrt(0.8 a_max (q_max - m - q)),

k = `limit_gain` [1/s], m = `limit_margin` [rad]: a joint closes on its limit exponentially
and brakes for it within its acceleration limit, and one past it comes back. The position
wins over the acceleration window (as in qp): where the arm was too fast toward a limit the
clip asks for more than a_max dt. Far from every limit (a distance above
max(qdot_max / k, qdot_max^2 / (0.8 a_max)) on each joint, with every |qdot_i| within its
speed limit) the box cannot bind and is not computed. Status LIMITED.
"""

from __future__ import annotations

import operator
from collections.abc import Callable
from dataclasses import dataclass

import mujoco
import numpy as np

from ..errors import SolverParamError
from ..rotations import Array
from .base import Context, SolverResult, Status, param
from .linalg import SVD, jacobian_derivative
from .qp_limits import BRAKE_FRACTION


@dataclass(frozen=True)
class SafetyParams:
    speed_scaling: str = param("off", "-", "uniform: scale qdot so the fastest joint is at its speed limit",
                               choices=("off", "uniform"))
    approach: str = param("off", "-", "on: slow the twist component that drives toward a singularity",
                          choices=("off", "on"))
    cond_slow: float = param(30.0, "-", "condition number of J_w where approach scaling starts", positive=True)
    cond_stop: float = param(150.0, "-", "condition number of J_w where the approaching component stops", positive=True)
    position_limits: str = param("on", "-", "on: clip each joint's command to its position-limit box (margin, braking)",
                                 choices=("off", "on"))
    limit_gain: float = param(20.0, "1/s", "k, rate at which a joint may close on its position limit", positive=True)
    limit_margin: float = param(0.002, "rad", "kept clear of each position limit (covers the servo's lag)", minimum=0.0)


class Safety:
    """Applies the options of `SafetyParams`; `weights` is the diagonal of W (6,)."""

    def __init__(self, p: SafetyParams, context: Context, weights: Array) -> None:
        if p.approach == "on" and not p.cond_stop > p.cond_slow:
            raise SolverParamError("cond_stop", "must be above cond_slow", value=p.cond_stop, has_value=True,
                                   expected=f"a condition number > cond_slow = {p.cond_slow}")
        self.uniform = p.speed_scaling == "uniform"
        self.approach = p.approach == "on"
        self.c_slow, self.c_stop = p.cond_slow, p.cond_stop
        self.vmax = np.asarray(context.limits.velocity, float)
        self._neg_vmax = -self.vmax
        # Equal limits (the common case): the fastest joint is the largest |qdot_i|, no divide.
        self._vmax_uniform = float(self.vmax[0]) if np.all(self.vmax == self.vmax[0]) else 0.0
        # |qdot|_2 >= max_i |qdot_i|: a 2-norm below the smallest limit (less a margin for the
        # rounding of the norm) proves that no joint is over, in one call.
        self._norm_ok = float(self.vmax.min()) * (1.0 - 1e-9)
        self._t = np.zeros(6)
        self.w = weights
        self.m = np.zeros(6)
        self._g = np.zeros(6)
        acc = context.limits.acceleration
        self.accel = acc is not None
        self.prev = np.zeros(6)  # the last command [rad/s]
        self._da = np.asarray(acc, float) * context.dt if acc is not None else np.full(6, np.inf)  # [rad/s] per step
        self._neg_da = -self._da
        self._d = np.zeros(6)
        # as in `cap`: a change whose 2-norm is below the smallest window holds on every joint
        self._da_norm_ok = float(self._da.min()) * (1.0 - 1e-9)
        self.limit_change = self._bind_limit_change()
        self.position = p.position_limits == "on"
        self.keep_position = self._bind_keep_position(p, context)

    def slow(self, J: Array, Jw: Array, vw: Array, svd: SVD, r: SolverResult) -> None:
        """Approach scaling of vw (6,) in place; J the unweighted Jacobian, Jw = W J, svd its SVD
        (computed here unless already this step)."""
        svd.compute(Jw)
        s = svd.s
        if s[0] == 0.0:  # J_w = 0: no direction to slow (and no gradient to take)
            return
        kappa = s[0] / s[5] if s[5] > 0 else np.inf
        if kappa <= self.c_slow:
            return
        scale = min(max((self.c_stop - kappa) / (self.c_stop - self.c_slow), 0.0), 1.0)
        Hw = jacobian_derivative(J) * self.w[None, :, None]
        u1, v1, u6, v6 = svd.U[:, 0], svd.Vt[0], svd.U[:, 5], svd.Vt[5]
        s6 = max(s[5], 1e-12 * s[0])
        g = self._g
        g[:] = np.einsum("r,jrc,c->j", u1, Hw, v1) / s[0] - np.einsum("r,jrc,c->j", u6, Hw, v6) / s6
        m = self.m
        np.dot(svd.Vt, g, out=m)
        m /= np.maximum(s, 1e-12 * s[0])
        m[:] = svd.U @ m
        norm = float(np.linalg.norm(m))
        if norm == 0.0 or not np.isfinite(norm):
            return
        m /= norm
        c = float(m @ vw)
        if c > 0.0:
            vw -= (1.0 - scale) * c * m
            r.status = Status.SLOWED
            r.alpha = scale

    def cap(self, r: SolverResult) -> None:
        """Uniform scaling of r.qdot to the joint speed limits."""
        if mujoco.mju_norm(r.qdot) <= self._norm_ok:  # the common case; False for NaN too
            return
        # ratio = max_i |qdot_i| / limit_i, taken over a Python list: a numpy reduction over six
        # numbers costs several times more. Dividing by one positive limit commutes with the max.
        if self._vmax_uniform:
            ratio = max(map(abs, r.qdot.tolist())) / self._vmax_uniform
        else:
            ratio = max(map(abs, np.divide(r.qdot, self.vmax, out=self._t).tolist()))
        if ratio > 1.0:
            r.qdot /= ratio
            np.clip(r.qdot, self._neg_vmax, self.vmax, out=r.qdot)  # rounding: the cap holds exactly
            r.alpha /= ratio
            if r.status == Status.OK or r.status == Status.SLOWED:
                r.status = Status.SCALED

    def _bind_keep_position(self, p: SafetyParams, context: Context) -> Callable[..., None]:
        """`keep_position(q, r, capped=False)`: clip r.qdot to the position-limit box at q (6,)
        [rad] (see the module docstring); `capped`: the caller knows every |qdot_i| within its
        speed limit exactly (the uniform cap was the last change), so that where q is far
        enough from every limit for the box to hold +-vmax nothing is left to test. A closure
        over its arrays: it runs every step."""
        lim = context.limits
        lower, upper = np.asarray(lim.lower, float), np.asarray(lim.upper, float)
        # the margin at most a quarter of the range, as qp's box (a narrower range keeps a box)
        margin = np.minimum(p.limit_margin, 0.25 * (upper - lower))
        lo, hi, k = lower + margin, upper - margin, float(p.limit_gain)
        acc = lim.acceleration
        brake_a = BRAKE_FRACTION * np.asarray(acc, float) if acc is not None else None
        neg_brake_a = -brake_a if brake_a is not None else np.zeros(6)
        negative = np.negative
        reach = self.vmax / k
        if brake_a is not None:
            reach = np.maximum(reach, self.vmax ** 2 / brake_a)
        safe_lo, safe_hi = (lo + reach).tolist(), (hi - reach).tolist()
        l, u, t = np.zeros(6), np.zeros(6), np.zeros(6)
        norm_ok, LIMITED = self._norm_ok, Status.LIMITED
        subtract, maximum, minimum, sqrt, multiply, clip, norm = (np.subtract, np.maximum, np.minimum, np.sqrt, np.multiply,
                                                                 np.clip, mujoco.mju_norm)

        vlist, neg_vlist = self.vmax.tolist(), (-self.vmax).tolist()
        lt, le = operator.lt, operator.le  # map() over them runs the six comparisons in C

        def keep_position(q: Array, r: SolverResult, capped: bool = False) -> None:
            qdot = r.qdot
            ql = q.tolist()
            if all(map(lt, safe_lo, ql)) and all(map(lt, ql, safe_hi)):
                r.box_clear = True
                if capped or norm(qdot) <= norm_ok:
                    return  # the box cannot bind (the common case)
                ql = qdot.tolist()
                if all(map(le, neg_vlist, ql)) and all(map(le, ql, vlist)):
                    return
            else:
                r.box_clear = False
            subtract(lo, q, out=l)  # <= 0 inside: -distance to the lower limit
            subtract(hi, q, out=u)  # >= 0 inside
            if brake_a is not None:
                maximum(u, 0.0, out=t)
                multiply(t, brake_a, out=t)
                sqrt(t, out=t)
                multiply(u, k, out=u)
                minimum(u, t, out=u)
                minimum(l, 0.0, out=t)
                multiply(t, neg_brake_a, out=t)
                sqrt(t, out=t)
                negative(t, out=t)
                multiply(l, k, out=l)
                maximum(l, t, out=l)
            else:
                multiply(u, k, out=u)
                multiply(l, k, out=l)
            before = qdot.tolist()
            clip(qdot, l, u, out=qdot)
            if qdot.tolist() != before:
                r.status = LIMITED

        return keep_position

    def remember(self, qdot: Array) -> None:
        """Keep qdot (6,) [rad/s], the command sent, as the centre of the next acceleration window."""
        np.copyto(self.prev, qdot)

    def _bind_limit_change(self) -> Callable[[SolverResult], None]:
        """`limit_change(r)`: scale the change of r.qdot since the last command (`prev`, which
        the solver sets to the command it returns, after every later step) to the acceleration
        limits, keeping its direction (see the module docstring). A closure over its arrays: it
        runs every step."""
        d, prev, t, da, neg_da, ok = self._d, self.prev, self._t, self._da, self._neg_da, self._da_norm_ok
        subtract, divide, add, clip, norm, ACCEL = np.subtract, np.divide, np.add, np.clip, mujoco.mju_norm, Status.ACCEL

        def limit_change(r: SolverResult) -> None:
            qdot = r.qdot
            subtract(qdot, prev, out=d)
            if not norm(d) <= ok:  # also for NaN: the ratio below is then NaN
                ratio = max(map(abs, divide(d, da, out=t).tolist()))
                if ratio > 1.0:
                    divide(d, ratio, out=d)
                    clip(d, neg_da, da, out=d)  # rounding: the window holds exactly
                    add(prev, d, out=qdot)
                    r.status = ACCEL

        return limit_change
