"""Independent references for the QP solver's tests (tests/test_qp_stages.py): small convex QPs
solved by enumerating their active sets, the largest step along a line by linear programming,
and a backend double that records each solve and fails the ones it is told to.

None of this calls controller/solvers/qp.py or qp_backend.py (the double only passes calls on
to the real backend): the references are numpy (KKT systems) and scipy.optimize.linprog.
"""

from __future__ import annotations

import itertools
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from scipy.optimize import linprog

if TYPE_CHECKING:
    from controller.solvers.qp_backend import Backend

EMPTY_ROWS = (np.zeros((0, 6)), np.zeros(0))


def qp_reference(P: np.ndarray, g: np.ndarray, l: np.ndarray, u: np.ndarray,
                 G: np.ndarray | None = None, h: np.ndarray | None = None,
                 A: np.ndarray | None = None, b: np.ndarray | None = None,
                 hint: np.ndarray | None = None) -> np.ndarray:
    """argmin 1/2 x^T P x + g^T x  s.t.  l <= x <= u,  G x <= h,  A x = b  (x (6,), P positive
    definite): the point that satisfies the KKT conditions (unique), found by enumerating which
    bounds and rows are active, each pattern's equality-constrained KKT system solved exactly.
    `hint`, a point near the answer, only orders the search (its near-active set first): the
    returned point is checked against the KKT conditions either way."""
    G, h = (G, h) if G is not None and h is not None else EMPTY_ROWS
    A, b = (A, b) if A is not None and b is not None else EMPTY_ROWS
    patterns: list[tuple[tuple[int, ...], tuple[bool, ...]]] = []
    if hint is not None:
        near = 1e-6 * (1.0 + np.abs(hint).max())
        box = tuple(1 if hint[j] <= l[j] + near else 2 if hint[j] >= u[j] - near else 0 for j in range(6))
        patterns.append((box, tuple(bool(r) for r in (G @ hint >= h - near))))
    patterns += [(box, rows) for box in itertools.product((0, 1, 2), repeat=6)
                 for rows in itertools.product((False, True), repeat=len(h))]
    scale = 1.0 + np.abs(g).max() + np.abs(P).max()
    for box, rows in patterns:
        x = _kkt_point(P, g, l, u, G, h, A, b, np.array(box), np.array(rows, bool), 1e-9 * scale)
        if x is not None:
            return x
    raise AssertionError("no KKT point found")


def _kkt_point(P: np.ndarray, g: np.ndarray, l: np.ndarray, u: np.ndarray, G: np.ndarray, h: np.ndarray,
               A: np.ndarray, b: np.ndarray, box: np.ndarray, rows: np.ndarray, tol: float) -> np.ndarray | None:
    fixed = box != 0
    free = ~fixed
    x = np.where(box == 1, l, np.where(box == 2, u, 0.0))
    E, e = np.vstack([A, G[rows]]), np.concatenate([b, h[rows]])
    nf, ne = int(free.sum()), len(e)
    K = np.zeros((nf + ne, nf + ne))
    K[:nf, :nf] = P[np.ix_(free, free)]
    K[:nf, nf:] = E[:, free].T
    K[nf:, :nf] = E[:, free]
    rhs = np.concatenate([-(g[free] + P[np.ix_(free, fixed)] @ x[fixed]), e - E[:, fixed] @ x[fixed]])
    try:
        sol = np.linalg.solve(K, rhs)
    except np.linalg.LinAlgError:
        return None
    if not np.allclose(K @ sol, rhs, rtol=0, atol=tol):  # a nearly singular pattern
        return None
    x[free] = sol[:nf]
    mult = sol[nf:]
    grad = P @ x + g + E.T @ mult  # the box's multipliers: >= 0 at a lower bound, <= 0 at an upper one
    ok = (np.all(x >= l - tol) and np.all(x <= u + tol) and np.all(G @ x <= h + tol)
          and np.all(mult[len(b):] >= -tol) and np.all(grad[box == 1] >= -tol) and np.all(grad[box == 2] <= tol))
    return x if ok else None


def least_squares_qp(J: np.ndarray, v: np.ndarray, lam: float) -> tuple[np.ndarray, np.ndarray]:
    """(P, g) of min |J x - v|^2 + lam^2 |x|^2 written as 1/2 x^T P x + g^T x (halved)."""
    return J.T @ J + lam**2 * np.eye(6), -J.T @ v


def line_step(x0: np.ndarray, dx: np.ndarray, l: np.ndarray, u: np.ndarray,
              G: np.ndarray | None = None, h: np.ndarray | None = None) -> float:
    """The largest beta in [0, 1] with l <= x0 + beta dx <= u and G (x0 + beta dx) <= h, by
    linprog; -1 when no beta is feasible."""
    G, h = (G, h) if G is not None and h is not None else EMPTY_ROWS
    A_ub = np.concatenate([dx, -dx, G @ dx])[:, None]
    b_ub = np.concatenate([u - x0, x0 - l, h - G @ x0])
    res = linprog([-1.0], A_ub=A_ub, b_ub=b_ub, bounds=[(0.0, 1.0)], method="highs")
    return float(res.x[0]) if res.status == 0 else -1.0


def box_without_window(lower: np.ndarray, upper: np.ndarray, vmax: np.ndarray, q: np.ndarray,
                       k: float, margin: float) -> tuple[np.ndarray, np.ndarray]:
    """The per-joint box with no acceleration limit (solvers/qp_box.py's docstring)."""
    return (np.clip(k * (lower + margin - q), -vmax, vmax), np.clip(k * (upper - margin - q), -vmax, vmax))


@dataclass
class Call:
    stage: int  # the backend's stage index
    P: np.ndarray
    g: np.ndarray
    keep: bool  # an equality keep x = p1 was given
    rows: int  # limit rows handed over
    failed: bool  # failed on purpose (`fail`)
    answered: bool = True  # False: the real backend returned None
    x: np.ndarray | None = None  # the real backend's answer


class ScriptedBackend:
    """Stands in for QP.backend: passes each solve to the real backend `real` and records it,
    except those `fail(call_index, call)` selects, which it answers as a failed backend would:
    None ("none"), an exception ("raise") or NaNs ("nan"), reporting `FAILED_ITERATIONS`; or
    "after": the real backend solves it (its persistent state moves on as after a real failure)
    and None is returned."""

    FAILED_ITERATIONS = 7

    def __init__(self, real: Backend, fail: Callable[[int, Call], bool] = lambda i, c: False, how: str = "none") -> None:
        self.real, self.fail, self.how = real, fail, how
        self.persistent = real.persistent
        self.calls: list[Call] = []
        self.iterations = 0

    def setup(self, rows: int) -> None:
        self.real.setup(rows)

    def solve(self, i: int, P: np.ndarray, g: np.ndarray, l: np.ndarray, u: np.ndarray, G: np.ndarray,
              h: np.ndarray, keep: np.ndarray | None, p1: np.ndarray, anchor: np.ndarray | None = None,
              basis: np.ndarray | None = None) -> np.ndarray | None:
        call = Call(i, P.copy(), g.copy(), keep is not None, len(h), False)
        self.calls.append(call)
        if self.fail(len(self.calls) - 1, call):
            call.failed = True
            if self.how == "after":
                self.real.solve(i, P, g, l, u, G, h, keep, p1, anchor, basis)
            self.iterations = self.FAILED_ITERATIONS
            if self.how == "raise":
                raise RuntimeError("backend exploded")
            return np.full(6, np.nan) if self.how == "nan" else None
        x = self.real.solve(i, P, g, l, u, G, h, keep, p1, anchor, basis)
        self.iterations = self.real.iterations
        call.answered, call.x = x is not None, None if x is None else x.copy()
        return x


def qp_reference_near(P: np.ndarray, g: np.ndarray, l: np.ndarray, u: np.ndarray, G: np.ndarray, h: np.ndarray,
                      A: np.ndarray | None, b: np.ndarray | None, hint: np.ndarray,
                      near: float = 1e-7) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """As `qp_reference`, for QPs with many rows: the active sets tried are the subsets of the
    constraints within `near` of active at `hint` (largest first; the full enumeration only if
    none holds). Returns the KKT point and its pattern (box: 0 free, 1 lower, 2 upper; rows:
    active or not); the point is checked against the KKT conditions either way."""
    A, b = (A, b) if A is not None and b is not None else EMPTY_ROWS
    scale = 1.0 + np.abs(g).max() + np.abs(P).max()
    box_near = [j for j in range(6) if hint[j] <= l[j] + near or hint[j] >= u[j] - near]
    rows_near = [i for i in range(len(h)) if G[i] @ hint >= h[i] - near]
    cand = box_near + [6 + i for i in rows_near]
    for k in range(len(cand), -1, -1):
        for subset in itertools.combinations(cand, k):
            box = np.zeros(6, int)
            rows = np.zeros(len(h), bool)
            for c in subset:
                if c < 6:
                    box[c] = 1 if abs(hint[c] - l[c]) <= abs(hint[c] - u[c]) else 2
                else:
                    rows[c - 6] = True
            x = _kkt_point(P, g, l, u, G, h, A, b, box, rows, 1e-9 * scale)
            if x is not None:
                return x, box, rows
    x = qp_reference(P, g, l, u, G, h, A, b)
    return x, np.zeros(6, int), np.zeros(len(h), bool)


def kkt_residual(P: np.ndarray, g: np.ndarray, l: np.ndarray, u: np.ndarray, G: np.ndarray, h: np.ndarray,
                 A: np.ndarray | None, b: np.ndarray | None, x: np.ndarray, box: np.ndarray, rows: np.ndarray) -> float:
    """The KKT residual of x with the active set (box, rows) of the reference point: the
    largest of its primal infeasibility [rad/s] and, scaled by 1 + |P x| + |g| (inf-norms), the
    least stationarity residual |P x + g + E^T m| over multipliers m of the right signs (free for
    the equalities, >= 0 for the rows, <= 0 at a lower bound and >= 0 at an upper one: a bounded
    least-squares problem, scipy's lsq_linear), which covers dual feasibility as well and stays
    meaningful where the active constraints are nearly dependent (an equality through a corner
    of the box). Inactive constraints have no multiplier (complementarity)."""
    from scipy.optimize import lsq_linear

    A, b = (A, b) if A is not None and b is not None else EMPTY_ROWS
    grad = P @ x + g
    fixed = [j for j in range(6) if box[j]]
    E = np.vstack([A, G[rows], np.eye(6)[fixed]])
    lo = np.r_[np.full(len(b), -np.inf), np.zeros(int(rows.sum())), [-np.inf if box[j] == 1 else 0.0 for j in fixed]]
    hi = np.r_[np.full(len(b), np.inf), np.full(int(rows.sum()), np.inf), [0.0 if box[j] == 1 else np.inf for j in fixed]]
    if len(E):
        res = lsq_linear(E.T, -grad, bounds=(lo, hi), method="bvls", tol=1e-15)
        stat = float(np.abs(grad + E.T @ res.x).max())
    else:
        stat = float(np.abs(grad).max())
    primal = max(0.0, float(np.max(l - x)), float(np.max(x - u)),
                 float(np.max(G @ x - h)) if len(h) else 0.0, float(np.abs(A @ x - b).max()) if len(b) else 0.0)
    scale = 1.0 + float(np.abs(P @ x).max()) + float(np.abs(g).max())
    return max(primal, stat / scale)
