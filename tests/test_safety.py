"""solvers/safety.py against references of its own: approach scaling's direction m against a
finite-difference gradient of log cond(W J(q)) and its slow-down factor against the formula in
np.linalg.cond; the speed cap and the acceleration window against the ratio computed here,
exactly at and just past each limit, and under rounding (the limits hold to the bit)."""

from __future__ import annotations

import numpy as np
import pytest

from controller.solvers.base import Context, JointLimits, SolverResult, Status
from controller.solvers.dls import DLS, DLSParams
from controller.solvers.linalg import SVD
from controller.solvers.safety import Safety, SafetyParams

from .reference_kinematics import jacobian_explicit

VMAX = np.array([3.0, 0.25, 3.0, 3.0, 1.0, 3.0])  # [rad/s], unequal: the general path of `cap`
ACC = np.array([13.0, 6.0, 19.4, 19.4, 19.4, 19.4])  # [rad/s^2]
DT = 0.002  # [s]
W = np.array([1.0, 1.3, 0.8, 0.4, 0.6, 0.5])  # unequal task weights: the gradient must carry W
NEAR = {  # UR5 poses near its three singularities [rad]
    "wrist": np.array([0.3, -1.0, 1.1, -1.2, 0.05, 0.1]),
    "elbow": np.array([0.3, -1.0, 0.04, -1.2, 0.7, 0.1]),
    "shoulder": np.array([0.2, -1.3, 2.0, -0.7, 1.1, 0.4]),
}
RNG_SEED = 20261216


def context(velocity: np.ndarray = VMAX, acceleration: np.ndarray | None = None) -> Context:
    return Context(JointLimits(np.full(6, -6.0), np.full(6, 6.0), velocity, acceleration), DT)


def approach(w: np.ndarray, slow: float, stop: float) -> Safety:
    return Safety(SafetyParams(approach="on", cond_slow=slow, cond_stop=stop), context(), w)


def run_slow(safety: Safety, J: np.ndarray, vw: np.ndarray) -> tuple[np.ndarray, SolverResult]:
    """safety.slow on a copy of vw, with every floating-point warning an error (a 0/0 or x/0
    that a guard should have kept out would raise)."""
    out, r = vw.copy(), SolverResult()
    with np.errstate(all="raise"):
        safety.slow(J, safety.w[:, None] * J, out, SVD(), r)
    return out, r


def log_cond(q: np.ndarray, w: np.ndarray) -> float:
    return float(np.log(np.linalg.cond(w[:, None] * jacobian_explicit(q))))


def steepest_twist(q: np.ndarray, w: np.ndarray, h: float = 1e-6) -> np.ndarray:
    """Unit m with m . v_w = d log kappa / dt under qdot = J_w^-1 v_w: J_w^-T grad_q log kappa,
    the gradient by central differences (O(h^2) + rounding / h, ~1e-10 here), normalised."""
    g = np.array([(log_cond(q + h * e, w) - log_cond(q - h * e, w)) / (2 * h) for e in np.eye(6)])
    m = np.linalg.solve((w[:, None] * jacobian_explicit(q)).T, g)
    return m / np.linalg.norm(m)


def log_cond_rate(q: np.ndarray, w: np.ndarray, vw: np.ndarray, h: float = 1e-6) -> float:
    """d log kappa / dt under qdot = J_w^-1 v_w, by central differences along qdot."""
    qdot = np.linalg.solve(w[:, None] * jacobian_explicit(q), vw)
    return (log_cond(q + h * qdot, w) - log_cond(q - h * qdot, w)) / (2 * h)


@pytest.mark.parametrize("pose", sorted(NEAR))
def test_the_approach_direction_is_the_finite_difference_gradient_of_log_cond(pose: str) -> None:
    q = NEAR[pose]
    J = jacobian_explicit(q)
    kappa = np.linalg.cond(W[:, None] * J)
    safety = approach(W, 0.5 * kappa, 2.0 * kappa)
    run_slow(safety, J, np.ones(6))
    np.testing.assert_allclose(safety.m, steepest_twist(q, W), rtol=0, atol=1e-7)


@pytest.mark.parametrize("pose", sorted(NEAR))
def test_only_the_toward_component_is_slowed_by_the_ramp_of_the_condition_number(pose: str) -> None:
    """s = (cond_stop - kappa) / (cond_stop - cond_slow), kappa = np.linalg.cond(W J); a twist
    with m . v_w > 0 loses (1 - s) of its component along m, so log kappa rises at s times
    the nominal rate (checked by finite differences along qdot = J_w^-1 v_w); any other twist
    is passed bit for bit."""
    q = NEAR[pose]
    J = jacobian_explicit(q)
    Jw = W[:, None] * J
    kappa = np.linalg.cond(Jw)
    slow, stop = 0.7 * kappa, 1.9 * kappa
    s_ref = (stop - kappa) / (stop - slow)
    m = steepest_twist(q, W)
    safety = approach(W, slow, stop)
    rng = np.random.default_rng(RNG_SEED)
    toward = away = 0
    for _ in range(12):
        vw = rng.normal(size=6)
        out, r = run_slow(safety, J, vw)
        if m @ vw > 0:
            toward += 1
            assert r.status == Status.SLOWED and r.alpha == pytest.approx(s_ref, rel=1e-9)
            np.testing.assert_allclose(out, vw - (1 - s_ref) * (m @ vw) * m, rtol=0, atol=1e-7 * np.abs(vw).max())
            assert log_cond_rate(q, W, out) == pytest.approx(s_ref * log_cond_rate(q, W, vw), rel=1e-5, abs=1e-6)
        else:
            away += 1
            assert r.status == Status.OK and r.alpha == 1.0
            np.testing.assert_array_equal(out, vw)
    assert toward and away


def test_below_cond_slow_nothing_is_touched_and_at_cond_stop_the_toward_part_is_removed() -> None:
    q = NEAR["wrist"]
    J = jacobian_explicit(q)
    kappa = np.linalg.cond(W[:, None] * J)
    vw = steepest_twist(q, W) + 0.3  # m . v_w = 1 + 0.3 sum(m) >= 1 - 0.3 sqrt(6) > 0
    out, r = run_slow(approach(W, 1.01 * kappa, 10 * kappa), J, vw)
    np.testing.assert_array_equal(out, vw)
    assert (r.status, r.alpha) == (Status.OK, 1.0)
    safety = approach(W, 0.2 * kappa, 0.99 * kappa)  # past cond_stop: s = 0
    out, r = run_slow(safety, J, vw)
    m = steepest_twist(q, W)
    assert (r.status, r.alpha) == (Status.SLOWED, 0.0) and m @ vw > 0.1
    assert abs(m @ out) < 1e-7 * np.abs(vw).max()
    np.testing.assert_allclose(out - vw, -(m @ vw) * m, rtol=0, atol=1e-7)


def test_at_exactly_cond_slow_the_twist_is_not_slowed() -> None:
    """`kappa <= cond_slow` passes the twist: with cond_slow set to the kappa of the SVD the
    solver takes (linalg.SVD, the same bits), neither v_w nor -v_w is slowed; one ulp lower the
    ramp begins (s = 1 - 1 ulp / (cond_stop - cond_slow)) and the one of them that points toward
    the singularity is SLOWED."""
    J = jacobian_explicit(NEAR["wrist"])
    sv = SVD().compute(W[:, None] * J).s
    kappa = sv[0] / sv[5]
    vw = np.array([0.1, -0.2, 0.3, 0.4, -0.5, 0.6])
    for sign in (1.0, -1.0):
        out, r = run_slow(approach(W, kappa, 2 * kappa), J, sign * vw)
        np.testing.assert_array_equal(out, sign * vw)
        assert (r.status, r.alpha) == (Status.OK, 1.0)
    statuses = []
    for sign in (1.0, -1.0):
        out, r = run_slow(approach(W, np.nextafter(kappa, 0.0), 2 * kappa), J, sign * vw)
        statuses.append(r.status)
        assert r.alpha == pytest.approx(1.0, abs=1e-15)
        np.testing.assert_allclose(out, sign * vw, rtol=0, atol=1e-15)
    assert sorted(statuses) == [Status.OK, Status.SLOWED]


def test_a_rank_one_jacobian_is_slowed_to_a_stop() -> None:
    """J_w with one nonzero column: sigma_1 > 0 and sigma_2..6 = 0 exactly, kappa infinite, s = 0.
    It is not the zero Jacobian: of v_w and -v_w, the one with a toward component loses it."""
    J = np.zeros((6, 6))
    J[:, 0] = [0.3, 0.1, -0.2, 0.0, 0.6, 0.8]
    assert np.linalg.matrix_rank(J) == 1
    vw = np.array([0.1, 0.2, -0.3, 0.4, 0.5, -0.6])
    statuses = []
    for sign in (1.0, -1.0):
        safety = approach(np.ones(6), 30.0, 150.0)
        out, r = run_slow(safety, J, sign * vw)
        statuses.append(r.status)
        if r.status == Status.SLOWED:
            assert r.alpha == 0.0 and abs(safety.m @ out) < 1e-15
        else:
            np.testing.assert_array_equal(out, sign * vw)
    assert sorted(statuses) == [Status.OK, Status.SLOWED]


def test_a_zero_twist_or_a_zero_jacobian_is_passed_without_a_warning() -> None:
    """Nothing moves toward the singularity with v_w = 0 (m . v_w = 0 is not > 0); with J_w = 0
    there is no direction at all, and with a Jacobian whose gradient vanishes (no angular
    rows: dJ/dq = 0) m = 0: both return before dividing by zero."""
    q = NEAR["elbow"]
    J = jacobian_explicit(q)
    safety = approach(W, 1.0, 1e6)
    out, r = run_slow(safety, J, np.zeros(6))
    assert np.abs(safety.m).max() > 0.0  # the direction was computed
    np.testing.assert_array_equal(out, np.zeros(6))
    assert (r.status, r.alpha) == (Status.OK, 1.0)
    for J0 in (np.zeros((6, 6)), np.vstack([J[:3], np.zeros((3, 6))])):
        fresh = approach(W, 1.0, 1e6)
        out, r = run_slow(fresh, J0, np.ones(6))
        np.testing.assert_array_equal(out, np.ones(6))
        assert (r.status, r.alpha) == (Status.OK, 1.0)


@pytest.mark.parametrize("pose", ["elbow", "wrist"])
def test_at_a_singularity_the_direction_is_finite_and_scale_free(pose: str) -> None:
    """sigma_6 ~ 1e-17 sigma_1 (rounding): kappa is infinite for practical purposes, s = 0, and
    m is still a finite unit twist, whose toward part is removed. kappa(c W J) = kappa(W J), so
    m does not depend on a uniform scale c of the weights (the floors on sigma_6 are relative
    to sigma_1). At the elbow m is the weakest output direction u_6 (the 1/sigma_6^2 term
    dominates). At the wrist that term vanishes (moving along the null direction keeps the
    wrist aligned) and m comes from d sigma_6 / dq, whose sign at sigma_6 = 0 (a kink, like
    |x|) follows the arbitrary relative sign of u_6 and v_6: there m is compared up to sign."""
    q = {"elbow": np.array([0.3, -1.0, 0.0, -1.2, 0.7, 0.1]), "wrist": np.array([0.3, -1.0, 1.1, -1.2, 0.0, 0.1])}[pose]
    J = jacobian_explicit(q)
    ms = []
    for c in (1.0, 1e-3, 1e3):
        safety = approach(c * W, 30.0, 150.0)
        vw = np.ones(6)
        out, r = run_slow(safety, J, vw)
        m = safety.m.copy()
        assert np.linalg.norm(m) == pytest.approx(1.0, abs=1e-12)
        if m @ vw > 0:
            assert (r.status, r.alpha) == (Status.SLOWED, 0.0) and abs(m @ out) < 1e-12
        ms.append(m)
    u6 = np.linalg.svd(W[:, None] * J)[0][:, 5]
    for m in ms[1:]:
        if pose == "elbow":
            np.testing.assert_allclose(m, ms[0], rtol=0, atol=1e-9)
        else:
            # At the wrist m is made of terms divided by the floor on sigma_6, 1e-12 sigma_1
            # (safety.py), whose numerators a backward-stable SVD gives only to ~n eps sigma_1
            # (n = 6): m is reproducible across weight scales to n eps / 1e-12 = 1.3e-3 (measured
            # 5e-5 to 1.2e-4 depending on the CPU's kernels), against 1.7 for the other sign.
            tol = 6 * np.finfo(float).eps / 1e-12
            assert min(np.abs(m - ms[0]).max(), np.abs(m + ms[0]).max()) < tol
    along = np.linalg.norm(ms[0] - (ms[0] @ u6) * u6)
    assert along < 1e-10 if pose == "elbow" else along > 0.99


# ----------------------------------------------------------------------------- the speed cap


def test_the_cap_holds_to_the_bit_under_rounding() -> None:
    """qdot / ratio can land an ulp past the limit (with equal limits: with unequal ones the
    division by |qdot_k / v_k| happens to round inside); the cap is exact (|qdot_i| <= v_i with
    no tolerance) and keeps the direction to rounding. The draws include such overshoots on
    both signs (counted from the division done here)."""
    rng = np.random.default_rng(RNG_SEED)
    over = {1: 0, -1: 0}
    for velocity in (VMAX, np.full(6, np.pi)):
        safety = Safety(SafetyParams(speed_scaling="uniform"), context(velocity), np.ones(6))
        for _ in range(1500):
            qdot = rng.uniform(-1, 1, 6) * rng.choice([2.0, 10.0, 100.0])
            ratio = np.abs(qdot / velocity).max()
            if ratio <= 1.0:  # inside: see the next test
                continue
            plain = qdot / ratio
            over[1] += bool(np.any(plain > velocity))
            over[-1] += bool(np.any(plain < -velocity))
            r = SolverResult(qdot=qdot.copy())
            safety.cap(r)
            assert np.all(np.abs(r.qdot) <= velocity)
            np.testing.assert_allclose(r.qdot, plain, rtol=0, atol=4e-16 * velocity.max())
            assert r.alpha == pytest.approx(1.0 / ratio, rel=1e-15) and r.status == Status.SCALED
    assert over[1] and over[-1]


def test_at_the_limit_nothing_changes_and_just_past_it_the_cap_applies() -> None:
    for velocity in (VMAX, np.full(6, 2.0)):
        safety = Safety(SafetyParams(speed_scaling="uniform"), context(velocity), np.ones(6))
        at = np.array([velocity[0], 0.0, 0.0, 0.0, 0.0, 0.0])  # |qdot_0| / v_0 = 1 exactly
        at[2] = -0.5 * velocity[2]
        r = SolverResult(qdot=at.copy())
        safety.cap(r)
        np.testing.assert_array_equal(r.qdot, at)
        assert (r.status, r.alpha) == (Status.OK, 1.0)
        for j in range(6):  # one joint 5e-10 past its limit, the others at rest: the 2-norm is within 1e-9 of it
            past = np.zeros(6)
            past[j] = -velocity[j] * (1 + 5e-10)
            r = SolverResult(qdot=past.copy())
            safety.cap(r)
            assert r.qdot[j] == -velocity[j] and r.status == Status.SCALED


# ------------------------------------------------------------------------ the acceleration window


def test_the_acceleration_window_keeps_the_direction_of_the_change() -> None:
    """d = qdot - qdot_prev; past the window a_max dt the change is divided by
    max_i |d_i| / (a_max_i dt), status ACCEL; within it the command is passed bit for bit."""
    safety = Safety(SafetyParams(), context(acceleration=ACC), np.ones(6))
    window = ACC * DT
    rng = np.random.default_rng(RNG_SEED)
    prev, over, inside = np.zeros(6), 0, 0
    for _ in range(600):
        want = prev + rng.uniform(-1, 1, 6) * window * rng.choice([0.5, 1.5, 20.0])
        r = SolverResult(qdot=want.copy())
        safety.limit_change(r)
        safety.remember(r.qdot)
        d_want, d_got = want - prev, r.qdot - prev
        ratio = np.abs(d_want / window).max()
        if ratio > 1.0:
            over += 1
            # prev + d and the difference taken here each round once at |prev|'s scale
            np.testing.assert_allclose(d_got, d_want / ratio, rtol=0, atol=4 * np.spacing(np.abs(prev).max() + 1))
            assert r.status == Status.ACCEL
        else:
            inside += 1
            np.testing.assert_array_equal(r.qdot, want)
            assert r.status == Status.OK
        np.testing.assert_array_equal(safety.prev, r.qdot)
        prev = r.qdot.copy()
    assert over and inside


def test_from_rest_the_window_holds_to_the_bit_under_rounding() -> None:
    """From rest (the first command) qdot = d exactly, so the window |qdot_i| <= a_max_i dt
    holds with no tolerance, though d / ratio can land an ulp past it (counted here, both signs)."""
    window = ACC * DT
    rng = np.random.default_rng(RNG_SEED)
    over = {1: 0, -1: 0}
    for _ in range(1500):
        safety = Safety(SafetyParams(), context(acceleration=ACC), np.ones(6))
        want = rng.uniform(-1, 1, 6) * window * rng.choice([2.0, 20.0])
        ratio = np.abs(want / window).max()
        if ratio <= 1.0:
            continue
        plain = want / ratio
        over[1] += bool(np.any(plain > window))
        over[-1] += bool(np.any(plain < -window))
        r = SolverResult(qdot=want.copy())
        safety.limit_change(r)
        safety.remember(r.qdot)
        assert np.all(np.abs(r.qdot) <= window) and r.status == Status.ACCEL
        np.testing.assert_allclose(r.qdot, plain, rtol=0, atol=4e-16 * window.max())
    assert over[1] and over[-1]


def test_at_the_window_nothing_changes_and_just_past_it_the_window_applies() -> None:
    window = ACC * DT
    for j in range(6):
        safety = Safety(SafetyParams(), context(acceleration=ACC), np.ones(6))
        assert safety.accel
        at = np.zeros(6)
        at[j] = window[j]  # from rest: |d_j| / window_j = 1 exactly
        at[(j + 1) % 6] = -0.5 * window[(j + 1) % 6]
        r = SolverResult(qdot=at.copy())
        safety.limit_change(r)
        safety.remember(r.qdot)
        np.testing.assert_array_equal(r.qdot, at)
        assert r.status == Status.OK
        fresh = Safety(SafetyParams(), context(acceleration=ACC), np.ones(6))
        past = np.zeros(6)  # from rest, one joint 5e-10 past its window: the 2-norm is within 1e-9 of it
        past[j] = -window[j] * (1 + 5e-10)
        r = SolverResult(qdot=past.copy())
        fresh.limit_change(r)
        assert r.qdot[j] == -window[j] and r.status == Status.ACCEL


def test_without_acceleration_limits_and_for_nan_the_window_passes_the_command() -> None:
    """Without a_max the window is infinite (`accel` False: the solvers skip it, and a call
    changes nothing); a NaN command is passed on unchanged (the caller reports it), not raised."""
    free = Safety(SafetyParams(), context(), np.ones(6))
    assert not free.accel
    big = np.array([50.0, -40.0, 30.0, 0.0, 1e6, -1e6])
    r = SolverResult(qdot=big.copy())
    free.limit_change(r)
    np.testing.assert_array_equal(r.qdot, big)
    assert r.status == Status.OK
    for safety in (free, Safety(SafetyParams(), context(acceleration=ACC), np.ones(6))):
        nan = np.array([0.0, np.nan, 0.0, 0.0, 0.0, 0.0])
        r = SolverResult(qdot=nan.copy())
        safety.limit_change(r)
        safety.remember(r.qdot)
        np.testing.assert_array_equal(r.qdot, nan)
        assert r.status == Status.OK


def test_after_a_position_clip_the_next_window_is_about_the_command_sent() -> None:
    """dls with acceleration and position limits, joint 0 driven into its limit and back: every
    step's change from the command actually returned the step before is within a_max dt, except
    on the steps the position box clipped (the position wins there, as in qp), and when the twist
    turns away from the limit, joint 0 reverses within |qdot_0| / (a_max dt) + 1 steps of the
    command sent at the turn. With the window centred on the command before the clip (2 rad/s
    into the limit while the box sent less), it would take some 77 steps (2 / (a_max dt))."""

    limits = JointLimits(np.array([-0.3, -6.0, -6.0, -6.0, -6.0, -6.0]), np.array([0.3, 6.0, 6.0, 6.0, 6.0, 6.0]),
                         np.full(6, 3.0), ACC)
    solver = DLS(DLSParams(damping=0.02), Context(limits, DT))
    window = ACC * DT
    rng = np.random.default_rng(RNG_SEED)
    q = np.array([0.0, -1.0, 1.2, -1.5, -1.3, 0.2])
    prev, clipped, left = np.zeros(6), 0, []
    turned_at, sign, allowed = -1, 1.0, []
    for k in range(1500):
        if k and k % 250 == 0:
            turned_at, sign = k, -sign
            allowed.append(int(np.ceil(abs(prev[0]) / window[0])) + 1)
        J = jacobian_explicit(q)
        v = J[:, 0] * 2.0 * sign + rng.normal(0.0, 0.02, 6)  # joint 0's own motion, past the limit
        r = solver.solve(J, v, q)
        if r.status == Status.LIMITED:
            clipped += 1
        else:
            assert (np.abs(r.qdot - prev) / window).max() <= 1 + 1e-9, k
        if turned_at >= 0 and r.qdot[0] * sign > 0:  # moving away from the limit it was at
            left.append(k - turned_at)
            turned_at = -1
        prev = r.qdot.copy()
        q = q + r.qdot * DT
    assert clipped > 50  # the limit was reached every time
    assert len(left) == 5 and all(n <= a for n, a in zip(left, allowed)), (left, allowed)
