"""The QP's per-joint box (solvers/qp_box.py), on seeded random joint positions, limits and
previous commands: without acceleration limits it is the closed form of its docstring, joint by
joint; with them the box is never empty, holds the speed limits, lies inside the acceleration
window wherever the window meets the position and speed bounds, and never asks a joint to brake
harder than the limit allows before its position limit."""

from __future__ import annotations

import math

import numpy as np
import pytest

from controller.solvers.base import JointLimits
from controller.solvers.qp_box import JointBox

DT = 0.002  # [s]
K = 20.0  # [1/s]
MARGIN = 0.002  # [rad]


def _case(rng: np.random.Generator) -> tuple[JointLimits, np.ndarray]:
    lower = rng.uniform(-3.0, -0.5, 6)
    upper = rng.uniform(0.5, 3.0, 6)
    vmax = rng.uniform(0.5, 3.2, 6)
    q = rng.uniform(lower - 0.05, upper + 0.05)  # some past their limits: a joint must come back
    return JointLimits(lower, upper, vmax, rng.uniform(2.0, 20.0, 6)), q


def test_without_acceleration_limits_the_box_is_its_closed_form():
    rng = np.random.default_rng(11)
    for _ in range(200):
        lim, q = _case(rng)
        box = JointBox(JointLimits(lim.lower, lim.upper, lim.velocity), DT, K, MARGIN, accel_limit=0.0)
        assert not box.accel
        l, u = box.bounds(q, rng.normal(size=6))  # the previous command plays no part
        for j in range(6):
            lo, hi = lim.lower[j] + MARGIN, lim.upper[j] - MARGIN
            v = lim.velocity[j]  # both ends clipped to [-v, v]: a joint far past a limit comes back at v
            assert l[j] == pytest.approx(min(v, max(-v, K * (lo - q[j]))), rel=1e-12, abs=1e-15)
            assert u[j] == pytest.approx(max(-v, min(v, K * (hi - q[j]))), rel=1e-12, abs=1e-15)


def test_the_margin_is_at_most_a_quarter_of_a_narrow_range():
    narrow = JointLimits(np.full(6, -0.001), np.full(6, 0.001), np.ones(6))
    box = JointBox(narrow, DT, K, MARGIN, 0.0)
    np.testing.assert_allclose(box.lo, -0.0005, rtol=1e-12)
    np.testing.assert_allclose(box.hi, 0.0005, rtol=1e-12)


def test_with_acceleration_limits_the_box_holds_every_limit_it_can():
    rng = np.random.default_rng(12)
    in_window = collapsed = 0
    for _ in range(400):
        lim, q = _case(rng)
        box = JointBox(lim, DT, K, MARGIN, accel_limit=0.0)
        assert box.accel
        a = np.asarray(lim.acceleration)
        qp = rng.uniform(-1.5, 1.5, 6) * lim.velocity  # the previous command, sometimes beyond the speed limit
        l, u = (x.copy() for x in box.bounds(q, qp))
        l0, u0 = (x.copy() for x in box.bounds(q, qp, accel=False))
        assert np.all(l <= u) and np.all(l0 <= u0)
        assert np.all(l >= -lim.velocity) and np.all(u <= lim.velocity)
        assert np.all(l >= l0) and np.all(u <= u0)  # the window only narrows the box
        da = a * DT
        for j in range(6):
            w_lo, w_hi = qp[j] - da[j], qp[j] + da[j]
            if w_lo <= u0[j] and w_hi >= l0[j]:  # the window meets the box: the box is inside it
                in_window += 1
                assert w_lo - 1e-12 <= l[j] and u[j] <= w_hi + 1e-12
            else:  # it does not: the box collapses to the end of [l0, u0] nearest the window
                collapsed += 1
                end = u0[j] if w_lo > u0[j] else l0[j]
                assert l[j] == u[j] == end
            # Toward a limit at distance d, a joint at the box's speed stops within d at a / 2.
            d_hi, d_lo = box.hi[j] - q[j], q[j] - box.lo[j]
            if d_hi > 0 and u0[j] > 0:
                assert u0[j] ** 2 / a[j] <= d_hi * (1 + 1e-12)  # v^2 / (2 (a/2)) <= d
            if d_lo > 0 and l0[j] < 0:
                assert l0[j] ** 2 / a[j] <= d_lo * (1 + 1e-12)
    assert in_window > 100 and collapsed > 10  # both branches ran


@pytest.mark.parametrize("accel_limit", [0.0, 5.0])
def test_bounds_reuse_their_arrays(accel_limit):
    lim = JointLimits(np.full(6, -math.pi), np.full(6, math.pi), np.ones(6))
    box = JointBox(lim, DT, K, MARGIN, accel_limit)
    l1, u1 = box.bounds(np.zeros(6), np.zeros(6))
    l2, u2 = box.bounds(np.full(6, 0.1), np.zeros(6))
    assert l1 is l2 and u1 is u2  # the hot loop makes no array


def test_an_acceleration_limit_below_one_is_a_limit():
    """accel_limit = 0.5 rad/s^2 (any value > 0 is a limit): the window is qdot_prev +- a dt."""
    lim = JointLimits(np.full(6, -math.pi), np.full(6, math.pi), np.full(6, 3.0))
    box = JointBox(lim, DT, K, MARGIN, accel_limit=0.5)
    assert box.accel
    prev = np.linspace(-0.2, 0.2, 6)
    l, u = box.bounds(np.zeros(6), prev)  # far from the position limits: only the window binds
    np.testing.assert_allclose(l, prev - 0.5 * DT, rtol=0, atol=1e-15)
    np.testing.assert_allclose(u, prev + 0.5 * DT, rtol=0, atol=1e-15)
