"""Every QP that qp solves in the bundled runs (solvers/qp_backend.py, daqp by default), against
an independent reference: the active-set enumeration of tests/reference_qp.py (numpy KKT
systems). Each answer's KKT residual (primal infeasibility; the least stationarity residual over
multipliers of the right signs, scaled) is at most 1e-9, and the answer is within 1e-9 rad/s of
the reference point or, where the problem leaves the answer ill-determined (a collision row
parallel to the position rows that task 2 keeps: the feasible set is a sliver; task 2's soft
form, whose P spans 1e-4 to 1e4), optimal to 1e-9 by a certificate: the duality gap at its own
multipliers, f(x) - d(m) >= f(x) - f*, at most 1e-9 (1 + |f(x)|), and the KKT conditions on
its own active set. (Not the reference's objective: on a sliver the reference may break a row
and the equality by rounding, 5e-13 measured, which multipliers of ~1e4 turn into an objective
3e-9 below the feasible optimum.) Task 2's QPs with the position kept are judged on the
equality's null space (kkt_residual_kept: the same conditions, their multipliers eliminated). A solve
that fails is allowed only for task 2 with the position kept (the soft form answers then,
docs/solvers.md), and no step of a run fails.

The solves are recorded by wrapping Backend.solve for the duration of the runs; the runs are
the full bundled scenarios with their own solver settings and qp."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from controller import scenario, sim
from controller.solvers import qp_backend

from .reference_qp import kkt_residual, qp_reference_near

TOL = 1e-9
BUNDLED = [p.stem for p in scenario.bundled()]


def _recorded_run(name: str, monkeypatch: pytest.MonkeyPatch) -> list[tuple[Any, ...]]:
    calls: list[tuple[Any, ...]] = []
    real = qp_backend.Backend.solve

    def recording(self, i, P, g, l, u, G, h, keep, p1, anchor=None, basis=None):  # type: ignore[no-untyped-def]
        x = real(self, i, P, g, l, u, G, h, keep, p1, anchor, basis)
        calls.append((P.copy(), g.copy(), l.copy(), u.copy(), G.copy(), h.copy(),
                      None if keep is None else keep.copy(), p1.copy(), None if x is None else x.copy()))
        return x

    monkeypatch.setattr(qp_backend.Backend, "solve", recording)
    scn = scenario.load(name, solver="qp")
    info, buf = sim.run(scn, "qp")
    assert info.completed, info.stop_reason
    assert buf.ok[:buf.n].all()  # no step fell back
    return calls


def _feasible(l: np.ndarray, u: np.ndarray, G: np.ndarray, h: np.ndarray) -> bool:
    """Whether some x has l <= x <= u and G x <= h (linprog, HiGHS, its own tolerance 1e-7)."""
    from scipy.optimize import linprog

    a = np.isfinite(h)
    res = linprog(np.zeros(6), A_ub=G[a] if a.any() else None, b_ub=h[a] if a.any() else None,
                  bounds=list(zip(l, u)), method="highs")
    return bool(res.status == 0)


def kkt_residual_kept(P: np.ndarray, g: np.ndarray, l: np.ndarray, u: np.ndarray, G: np.ndarray, h: np.ndarray,
                      A: np.ndarray, b: np.ndarray, x: np.ndarray, box: np.ndarray, rows: np.ndarray) -> float:
    """reference_qp.kkt_residual for a QP with the equality A x = b, its multipliers eliminated:
    stationarity on the equality's null space, N^T (P x + g) + (C N)^T m = 0, with N an
    orthonormal basis from numpy's SVD of A and C the active rows and bounds (m of the right
    signs, bvls). The same conditions; where a row is nearly in A's span (table_reach: |G N| ~
    1e-8 |G|) the full system's multipliers reach 1e6 and its residual's rounding 1e-9, here
    they stay of the gradient's size."""
    from scipy.optimize import lsq_linear

    N = np.linalg.svd(A)[2][len(A):].T
    fixed = [j for j in range(6) if box[j]]
    C = np.vstack([G[rows], np.eye(6)[fixed]]) @ N
    lo = np.r_[np.zeros(int(rows.sum())), [-np.inf if box[j] == 1 else 0.0 for j in fixed]]
    hi = np.r_[np.full(int(rows.sum()), np.inf), [0.0 if box[j] == 1 else np.inf for j in fixed]]
    grad = N.T @ (P @ x + g)
    if len(C):
        m = lsq_linear(C.T, -grad, bounds=(lo, hi), method="bvls", tol=1e-15).x
        grad = grad + C.T @ m
    primal = max(0.0, float(np.max(l - x)), float(np.max(x - u)), float(np.max(G @ x - h)) if len(h) else 0.0,
                 float(np.abs(A @ x - b).max()))
    return max(primal, float(np.abs(grad).max()) / (1.0 + float(np.abs(P @ x).max()) + float(np.abs(g).max())))


def duality_gap(P: np.ndarray, g: np.ndarray, l: np.ndarray, u: np.ndarray, G: np.ndarray, h: np.ndarray,
                A: np.ndarray | None, b: np.ndarray | None, x: np.ndarray, near: float = 1e-9) -> float:
    """f(x) - d(m) for min f = 1/2 x^T P x + g^T x s.t. l <= x <= u, G x <= h, A x = b, with m the
    multipliers of the constraints within `near` of active at x (right signs; the least
    stationarity residual r = P x + g + E^T m, scipy's bvls). By weak duality d(m) <= f* for any
    such m, so f(x) <= f* + gap for a feasible x; gap = r^T P^-1 r / 2 + sum m_i (slack_i),
    which has no cancellation of the large multipliers of nearly dependent rows."""
    from scipy.optimize import lsq_linear

    grad = P @ x + g
    eq = [] if A is None or b is None else list(zip(A, b))
    ineq = [(G[i], h[i]) for i in range(len(h)) if G[i] @ x >= h[i] - near]
    ineq += [(-np.eye(6)[j], -l[j]) for j in range(6) if x[j] <= l[j] + near]
    ineq += [(np.eye(6)[j], u[j]) for j in range(6) if x[j] >= u[j] - near]
    rows = eq + ineq
    if not rows:
        return float(0.5 * grad @ np.linalg.solve(P, grad))
    E, rhs = np.array([a for a, _ in rows]), np.array([c for _, c in rows])
    lo = np.r_[np.full(len(eq), -np.inf), np.zeros(len(ineq))]
    m = lsq_linear(E.T, -grad, bounds=(lo, np.full(len(rows), np.inf)), method="bvls", tol=1e-15).x
    r = grad + E.T @ m
    slack = (rhs - E @ x)[len(eq):]
    return float(0.5 * r @ np.linalg.solve(P, r) + m[len(eq):] @ slack)


@pytest.mark.parametrize("name", BUNDLED)
def test_every_qp_of_the_bundled_runs_is_kkt_exact(name: str, monkeypatch: pytest.MonkeyPatch) -> None:
    calls = _recorded_run(name, monkeypatch)
    worst_dx = worst_kkt = worst_gap = 0.0
    failed = sliver = 0
    for P, g, l, u, G, h, keep, p1, x in calls:
        if x is None:
            # Only task 2 with the position kept may fail, or a problem with no feasible point
            # (the acceleration window against a collision row: the step is then relaxed).
            assert keep is not None or not _feasible(l, u, G, h), name
            failed += 1
            continue
        active = np.isfinite(h)  # inactive limit rows are G = 0, h = inf: no constraint
        Ga, ha, b = G[active], h[active], None if keep is None else p1
        ref, box, rows = qp_reference_near(P, g, l, u, Ga, ha, keep, b, x)
        dx = float(np.abs(x - ref).max())
        if dx > TOL:  # another point of a sliver: the KKT conditions on its own active set
            box = np.where(x <= l + TOL, 1, np.where(x >= u - TOL, 2, 0))
            rows = Ga @ x >= ha - TOL
        residual = kkt_residual if keep is None else kkt_residual_kept
        worst_kkt = max(worst_kkt, residual(P, g, l, u, Ga, ha, keep, b, x, box, rows))
        if dx > TOL:
            fx = 0.5 * x @ P @ x + g @ x
            gap = duality_gap(P, g, l, u, Ga, ha, keep, b, x)
            assert gap <= TOL * (1.0 + abs(fx)), (name, dx, gap)
            worst_gap = max(worst_gap, gap / (1.0 + abs(fx)))
            sliver += 1
        else:
            worst_dx = max(worst_dx, dx)
    print(f"{name}: {len(calls)} QPs, {failed} failed (task 2 kept, or infeasible), max KKT residual {worst_kkt:.2e}, "
          f"max |x - ref| {worst_dx:.2e} rad/s, {sliver} on a sliver (duality gap {worst_gap:.1e} of 1 + |f|)")
    assert worst_kkt <= TOL
    if name in ("joint_limits", "table_reach", "self_collision", "boundary_reach"):
        assert len(calls) > 100  # the QPs ran: bounds or rows bind in these scenarios
