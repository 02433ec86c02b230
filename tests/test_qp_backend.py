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
