"""The QP backends (solvers/qp_backend.py) on seeded random strictly convex QPs, every installed
backend alike: box-constrained problems against the enumeration of all 3^6 active sets, and
problems with a kept equality and one limit row cut through the unconstrained optimum against
the KKT system with that row active (a strictly convex problem whose optimum the row excludes
has its optimum on the row). The persistent OSQP objects are reused from problem to problem,
so a value not updated would show (daqp's workspaces too). Tolerance 1e-5 rad/s, against solver
tolerances of 1e-9; daqp, exact, to 1e-12."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from controller.solvers.qp_backend import Backend, available_backends

from .test_solvers import box_qp_reference

TOL = 1e-5


def _spd(rng: np.random.Generator) -> np.ndarray:
    """A 6x6 positive definite matrix, condition number at most about 100."""
    Q, _ = np.linalg.qr(rng.normal(size=(6, 6)))
    return (Q * rng.uniform(0.1, 10.0, 6)) @ Q.T


def _backend(name: str, rows: int) -> Backend:
    b = Backend(name, 1e-9, 20000)
    b.setup(rows)
    return b


@pytest.mark.parametrize("name", available_backends())
def test_box_qps_match_the_active_set_enumeration(name):
    rng = np.random.default_rng(21)
    be = _backend(name, 0)
    active = 0
    for _ in range(8):
        P, g = _spd(rng), rng.normal(size=6)
        lo, hi = -rng.uniform(0.01, 0.5, 6), rng.uniform(0.01, 0.5, 6)
        x = be.solve(0, P, g, lo, hi, np.zeros((0, 6)), np.zeros(0), None, np.zeros(3))
        ref = box_qp_reference(P, g, lo, hi)
        assert x is not None
        np.testing.assert_allclose(x, ref, atol=TOL, rtol=0)
        active += int(np.any(np.isclose(ref, lo) | np.isclose(ref, hi)))
        if be.persistent:
            assert be.iterations > 0
    assert active >= 4  # most problems have a bound active: the box was tested, not only P^-1 g


@pytest.mark.parametrize("name", available_backends())
def test_a_kept_equality_and_a_cutting_row_match_the_kkt_system(name):
    rng = np.random.default_rng(22)
    be = _backend(name, 1)  # one limit row (stage index 1: and the three kept rows)
    wide = np.full(6, 100.0)
    for _ in range(6):
        P, g = _spd(rng), rng.normal(size=6)
        A, p1 = rng.normal(size=(3, 6)), rng.normal(size=3)
        kkt = np.zeros((9, 9))
        kkt[:6, :6], kkt[:6, 6:], kkt[6:, :6] = P, A.T, A
        free = np.linalg.solve(kkt, np.concatenate([-g, p1]))[:6]  # optimum on the equality alone
        c = rng.normal(size=6)
        c /= np.linalg.norm(c)
        h = float(c @ free) - 0.1  # the row cuts that optimum off
        kkt_row = np.zeros((10, 10))
        E = np.vstack([A, c])
        kkt_row[:6, :6], kkt_row[:6, 6:], kkt_row[6:, :6] = P, E.T, E
        ref = np.linalg.solve(kkt_row, np.concatenate([-g, p1, [h]]))[:6]
        assert np.all(np.abs(ref) < wide)  # the box plays no part
        # daqp's stage 2 works on the equality's null space from a point that holds every row
        anchor = np.linalg.lstsq(np.vstack([A, c]), np.concatenate([p1, [h - 1.0]]), rcond=None)[0]
        basis = np.linalg.svd(A)[2][3:].T
        x = be.solve(1, P, g, -wide, wide, c[None, :], np.array([h]), A, p1, anchor, basis)
        assert x is not None
        np.testing.assert_allclose(x, ref, atol=TOL, rtol=0)
        assert c @ x <= h + TOL and np.allclose(A @ x, p1, atol=TOL)


def test_every_listed_backend_solves_a_box_qp():
    """available_backends() lists each name once, sorted, osqp among them, and only names that
    solve: a separable QP whose answer is its unconstrained minimiser clipped to the box. Only
    daqp and OSQP report iterations (0 for the others)."""
    names = available_backends()
    assert "osqp" in names and names == sorted(set(names))
    P, g = np.diag([2.0, 1.0, 4.0, 1.0, 0.5, 1.0]), -np.ones(6)
    lo, hi = np.full(6, -0.8), np.full(6, 0.8)
    ref = np.clip(np.linalg.solve(P, -g), lo, hi)  # P diagonal: each coordinate on its own
    assert np.any(ref == hi) and np.any(ref < hi)
    for name in names:
        be = _backend(name, 0)
        x = be.solve(0, P, g, lo, hi, np.zeros((0, 6)), np.zeros(0), None, np.zeros(3))
        assert x is not None, name
        np.testing.assert_allclose(x, ref, atol=TOL, rtol=0, err_msg=name)
        assert (be.iterations > 0) if be.persistent else (be.iterations == 0), name


def test_osqp_is_quiet_and_warm_started(capfd):
    """The persistent OSQP objects print nothing and warn nothing (osqp warns on every solve
    that leaves raise_error at its default), and solving the same problem again starts from the
    last answer: its second solve takes fewer iterations than the same object's with warm
    starting switched off (25 against 75 here; OSQP's adapted rho alone also helps a cold start)."""
    rng = np.random.default_rng(23)
    P, g = _spd(rng), 5.0 * rng.normal(size=6)
    lo, hi = np.full(6, -0.1), np.full(6, 0.1)
    warm, cold = _backend("osqp", 0), _backend("osqp", 0)
    cold._stages[0][0].update_settings(warm_starting=False)  # the reference: the same set-up, started cold
    iterations: dict[str, list[int]] = {"warm": [], "cold": []}
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        for _ in range(2):
            for key, be in (("warm", warm), ("cold", cold)):
                x = be.solve(0, P, g, lo, hi, np.zeros((0, 6)), np.zeros(0), None, np.zeros(3))
                assert x is not None
                iterations[key].append(be.iterations)
    assert iterations["warm"][0] == iterations["cold"][0]  # the first solve starts from zero either way
    assert iterations["warm"][1] < iterations["cold"][1]
    out = capfd.readouterr()
    assert out.out == "" and out.err == ""


# joint_limits, step 831 (2026-12-22): task 1 leaves three joints at their bounds and wrist 3's
# column of J_p is zero, so task 2's equality J_p x = p1 meets the box at a degenerate vertex.
# Given as three equalities with the box (the form before the null space), daqp called this one
# infeasible, and its neighbours infeasible or not by the last bit of p1 (step 824 of the
# one-ulp twin run), the soft form then answering up to 7.8e-2 rad/s away: joint_limits/qp
# moved by 3-5 % under a one-ulp change. Recorded J, v, q and the previous command [SI units].
_Q831 = [0.291821309321238, -1.8077409301376803, 1.7474209287377138, -1.4577476168151269, -1.7912031920269533,
         0.2939478423504101]
_V831 = [0.3178977538734776, 0.20763304771079014, -0.08885664625506218, -2.2613357599725457, -0.13341319103201466,
         -0.036934507446804994]
_PREV831 = [0.4610727694020067, -0.23636990860888346, 0.01203779482869205, 0.11985966302964002, -2.8262629709665372,
            0.46326810656775425]
_J831 = [[0.19722073723763098, -0.33672114272746423, 0.058937906392834666, 0.0815843561014353, 0.024012886006593404,
          -1.3877787807814457e-17],
         [-0.3396820534979354, -0.1011501438974243, 0.017704791758423488, 0.024507725569576408, -0.07664087331557423,
          5.551115123125783e-17],
         [7.542456736907241e-17, -0.3820606147638535, -0.4818224367172712, -0.09028582168981683, -0.017967967137672083,
          0.0],
         [0.0, 0.28769700836683715, 0.28769700836683726, 0.28769700836683715, -0.9563904029491318, -0.01364330447558916],
         [2.220446049250313e-16, -0.9577214790202694, -0.9577214790202695, -0.9577214790202695, -0.28729715662291777,
          0.22417950371863754],
         [1.0, 1.1102230246251565e-16, 0.0, 5.134781488891349e-16, -0.052704278224676604, -0.974452364333656]]


def test_task_two_at_a_degenerate_vertex_is_solved_and_continuous():
    """qp on joint_limits' step 831 and on its twelve one-ulp twins (each component of v one ulp
    up and down): every stage solves with the position kept (no failed solve, no soft form:
    three solves, the last with the equality), the answer keeps task 1's tool velocity to 1e-12
    m/s, and the twins' answers are within 1e-9 rad/s of it (a continuous function of the data:
    the one-ulp change moves it by far less; the soft form was 7.8e-2 rad/s away)."""
    from controller import scenario
    from controller.sim.arm import Arm
    from controller.sim.setup import joint_limits
    from controller.solvers import Context, make

    from .reference_qp import ScriptedBackend

    scn = scenario.load("joint_limits")
    limits = joint_limits(scn, Arm(scn.scene))
    J, q, prev = np.array(_J831), np.array(_Q831), np.array(_PREV831)

    def solve(v: np.ndarray) -> tuple[np.ndarray, ScriptedBackend, np.ndarray]:
        s = make("qp", scn.controller.params, Context(limits, 1.0 / scn.controller.control_rate_hz))
        spy = ScriptedBackend(s.backend)
        s.backend = spy  # type: ignore[assignment]
        s.qdot_prev[:] = prev
        x = s.solve(J, v, q).qdot.copy()
        assert [c.keep for c in spy.calls] == [False, True, True] and all(c.answered for c in spy.calls)
        return x, spy, s._p1.copy()

    v0 = np.array(_V831)
    x0, spy, p1 = solve(v0)
    assert float(np.abs(J[:3] @ x0 - p1).max()) <= 1e-12  # task 1's tool velocity, kept
    worst = 0.0
    for i in range(6):
        for direction in (-np.inf, np.inf):
            v = v0.copy()
            v[i] = np.nextafter(v[i], direction)
            worst = max(worst, float(np.abs(solve(v)[0] - x0).max()))
    assert worst <= 1e-9, worst
