"""Tests of controller.solvers: each solver's defining property against its closed form, the
shared weights and joint-speed safety, the QP's modes, limits and fallbacks, and robustness.

Jacobians are the DH model's at seeded random joint angles (tests/reference_kinematics.py), plus
J = U diag(s) V^T with chosen singular values (random orthogonal U, V) for the adaptive laws and
exactly singular ones. Every tolerance is stated at its assertion.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from controller import scenario, solvers
from controller.errors import ScenarioError, SolverParamError
from controller.solvers import Context, JointLimits, Status
from controller.solvers.adaptive import manipulability_damping
from controller.solvers.linalg import jacobian_derivative
from controller.solvers.qp import available_backends, max_alpha
from controller.solvers.safety import Safety

from .helpers import random_q
from .reference_kinematics import jacobian_explicit
from .reference_solvers import sigma_damping

VMAX = np.full(6, math.pi)
LIMITS = JointLimits(np.full(6, -2 * math.pi), np.full(6, 2 * math.pi), VMAX)
CTX = Context(LIMITS, 0.002)
ALL = solvers.names()
CLOSED_FORM = [n for n in ALL if n != "qp"]
DAMPED = [n for n in CLOSED_FORM if n != "inverse"]


def make(name: str, ctx: Context = CTX, **changes: object) -> solvers.Solver:
    """The solver with `changes`; a closed form without its position-limit step unless asked
    (these tests check the other steps on raw commands of up to ~100 rad/s, which the
    position box at q = 0, 20 (2 pi) rad/s, would clip)."""
    if name != "qp":
        changes.setdefault("position_limits", "off")
    return solvers.make(name, dataclasses.replace(solvers.default_params(name), **changes), ctx)


def orth(rng: np.random.Generator) -> np.ndarray:
    Q, R = np.linalg.qr(rng.normal(size=(6, 6)))
    return Q * np.sign(np.diag(R))


def with_sigma(rng: np.random.Generator, s: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """J = U diag(s) V^T, returned with U and V."""
    U, V = orth(rng), orth(rng)
    return U @ np.diag(s) @ V.T, U, V


def well_conditioned(rng: np.random.Generator, n: int, cond_max: float = 200.0) -> list[np.ndarray]:
    out = []
    while len(out) < n:
        J = jacobian_explicit(random_q(rng, 1, -math.pi, math.pi)[0])
        if np.linalg.cond(J) < cond_max:
            out.append(J)
    return out


def singular_jacobians() -> list[np.ndarray]:
    """Exactly singular UR5 Jacobians (elbow straight, wrist aligned) and a zero matrix."""
    q = np.array([0.3, -1.0, 0.0, -1.2, 0.7, 0.1])      # sin(theta3) = 0
    q2 = np.array([0.3, -1.0, 1.1, -1.2, 0.0, 0.1])     # sin(theta5) = 0
    J3 = jacobian_explicit(q2).copy()
    J3[:, 3] = J3[:, 5]                                  # two identical columns
    return [jacobian_explicit(q), jacobian_explicit(q2), J3, np.zeros((6, 6))]


def near_singular(rng: np.random.Generator) -> list[np.ndarray]:
    base = np.array([0.3, -1.0, 1.1, -1.2, 0.7, 0.1])
    out = []
    for k, d in ((2, 1e-3), (2, 1e-7), (4, 1e-4), (4, 1e-9)):
        q = base.copy()
        q[k] = d
        out.append(jacobian_explicit(q))
    out.append(with_sigma(rng, np.array([2.0, 1.0, 0.5, 0.2, 0.1, 1e-8]))[0])
    return out


@pytest.fixture  # per test: the draws a test sees do not depend on which tests ran before it (xdist order)
def rng() -> np.random.Generator:
    return np.random.default_rng(20240611)


# -------------------------------------------------------------------------- registry and helpers


def test_registry_lists_every_solver() -> None:
    expected = {"inverse", "dls", "dls-manipulability", "dls-sigma", "filtered", "sdls", "qp"}
    assert expected <= set(ALL)


def test_jacobian_derivative_matches_finite_differences(rng: np.random.Generator) -> None:
    h = 1e-6
    for q in random_q(rng, 5, -math.pi, math.pi):
        H = jacobian_derivative(jacobian_explicit(q))
        for j in range(6):
            e = np.zeros(6)
            e[j] = h
            fd = (jacobian_explicit(q + e) - jacobian_explicit(q - e)) / (2 * h)
            assert np.abs(H[j] - fd).max() < 1e-8  # central differences, O(h^2) + rounding


# ----------------------------------------------------------------------------------- inverse


def test_inverse_exact_on_well_conditioned(rng: np.random.Generator) -> None:
    s = make("inverse")
    for J in well_conditioned(rng, 20):
        v = rng.normal(size=6)
        r = s.solve(J, v, np.zeros(6))
        assert r.ok and r.status == Status.OK
        assert np.abs(J @ r.qdot - v).max() < 1e-10 * max(1.0, np.abs(v).max())


def test_inverse_reports_singular() -> None:
    s = make("inverse")
    v = np.array([0.1, -0.2, 0.05, 0.3, 0.1, -0.1])
    for J in singular_jacobians():
        r = s.solve(J, v, np.zeros(6))
        assert not r.ok and r.status == Status.SINGULAR
        assert np.all(r.qdot == 0.0)


# ---------------------------------------------------------------------------------------- dls


@pytest.mark.parametrize("lam", [0.01, 0.08, 0.5])
def test_dls_formula_and_bound(rng: np.random.Generator, lam: float) -> None:
    s = make("dls", damping=lam, speed_scaling="off")
    for J in well_conditioned(rng, 5) + near_singular(rng) + singular_jacobians():
        v = rng.normal(size=6)
        r = s.solve(J, v, np.zeros(6))
        ref = J.T @ np.linalg.solve(J @ J.T + lam**2 * np.eye(6), v)
        assert np.abs(r.qdot - ref).max() < 1e-9 * max(1.0, np.abs(ref).max())
        assert np.linalg.norm(r.qdot) <= np.linalg.norm(v) / (2 * lam) * (1 + 1e-12)
        assert r.damping == lam and np.all(r.damping_dir == lam)


def test_weights_change_the_solution_as_the_weighted_formula_says(rng: np.random.Generator) -> None:
    lam = 0.1
    J = near_singular(rng)[0]
    v = rng.normal(size=6)
    w = np.array([1.0, 2.0, 0.5, 0.3, 0.3, 0.7])
    L = 0.4
    W = w * np.array([1, 1, 1, L, L, L])
    weighted = make("dls", damping=lam, weights=tuple(w), char_length=L, speed_scaling="off").solve(J, v, np.zeros(6)).qdot.copy()
    plain = make("dls", damping=lam, speed_scaling="off").solve(J, v, np.zeros(6)).qdot.copy()
    Jw, vw = W[:, None] * J, W * v
    ref = Jw.T @ np.linalg.solve(Jw @ Jw.T + lam**2 * np.eye(6), vw)
    assert np.abs(weighted - ref).max() < 1e-9 * np.abs(ref).max()
    assert np.abs(weighted - plain).max() > 1e-3 * np.abs(plain).max()  # the weights matter here
    # An exact solve does not depend on W (J_w^-1 v_w = J^-1 v).
    J2 = well_conditioned(rng, 1)[0]
    a = make("inverse", weights=tuple(w), char_length=L).solve(J2, v, np.zeros(6)).qdot.copy()
    assert np.abs(a - np.linalg.solve(J2, v)).max() < 1e-10 * np.abs(a).max()


def test_weights_validated() -> None:
    with pytest.raises(SolverParamError):
        make("dls", weights=(1.0, 1.0, 1.0, 1.0, 1.0, 0.0))
    with pytest.raises(SolverParamError):
        make("dls", weights=(1.0, 1.0, 1.0))


def test_weights_from_scenario_file(tmp_path) -> None:
    text = scenario.resolve("circle").read_text()
    good = tmp_path / "w.toml"
    good.write_text(text + "\n[controller.dls]\nweights = [1, 1, 1, 0.5, 0.5, 0.5]\nchar_length = 0.3\n")
    p = scenario.load(good).controller.params
    assert p.weights == (1.0, 1.0, 1.0, 0.5, 0.5, 0.5) and p.char_length == 0.3
    for bad in ("[1, 1, 1]", "[1, 1, 1, 1, 1, -1]", '"heavy"'):
        f = tmp_path / "bad.toml"
        f.write_text(text + f"\n[controller.dls]\nweights = {bad}\n")
        with pytest.raises(ScenarioError) as exc:
            scenario.load(f)
        assert "weights" in str(exc.value)


# ------------------------------------------------------------------------------ adaptive laws

S_CASES = [
    np.array([2.0, 1.5, 1.0, 0.6, 0.3, 0.2]),    # far: no damping
    np.array([2.0, 1.5, 1.0, 0.6, 0.3, 0.03]),   # inside the thresholds
    np.array([2.0, 1.5, 1.0, 0.04, 0.01, 1e-4]),  # several weak directions
    np.array([2.0, 1.5, 1.0, 0.6, 0.3, 0.0]),    # exactly singular
]


def svd_damped(U: np.ndarray, s: np.ndarray, V: np.ndarray, lam: np.ndarray, v: np.ndarray) -> np.ndarray:
    f = np.divide(s, s**2 + lam**2, out=np.zeros(6), where=(s**2 + lam**2) > 0)
    return V @ (f * (U.T @ v))


@pytest.mark.parametrize("s", S_CASES, ids=["far", "near", "multi", "singular"])
def test_dls_sigma_law(rng: np.random.Generator, s: np.ndarray) -> None:
    lmax, eps = 0.2, 0.1
    J, U, V = with_sigma(rng, s)
    v = rng.normal(size=6)
    r = make("dls-sigma", lambda_max=lmax, epsilon=eps, speed_scaling="off").solve(J, v, np.zeros(6))
    lam2 = lmax**2 * (1 - (s[5] / eps) ** 2) if s[5] < eps else 0.0
    assert r.damping == pytest.approx(math.sqrt(lam2), abs=1e-12)
    assert np.abs(r.qdot - svd_damped(U, s, V, np.full(6, math.sqrt(lam2)), v)).max() < 1e-8 * max(1, np.abs(r.qdot).max())


@pytest.mark.parametrize("s", S_CASES, ids=["far", "near", "multi", "singular"])
def test_dls_manipulability_law(rng: np.random.Generator, s: np.ndarray) -> None:
    lmax, w0 = 0.2, 1e-3
    J, U, V = with_sigma(rng, s)
    v = rng.normal(size=6)
    r = make("dls-manipulability", lambda_max=lmax, w0=w0, speed_scaling="off").solve(J, v, np.zeros(6))
    w = float(np.prod(s))
    lam = lmax * (1 - w / w0) if w < w0 else 0.0
    assert r.damping == pytest.approx(lam, abs=1e-12)
    ref = svd_damped(U, s, V, np.full(6, lam), v)
    assert np.abs(r.qdot - ref).max() < 1e-8 * max(1, np.abs(ref).max())


def test_law_helpers_match_their_formulas() -> None:
    assert manipulability_damping(0.5e-3, 0.2, 1e-3) == pytest.approx(0.1, abs=1e-15)
    assert manipulability_damping(2e-3, 0.2, 1e-3) == 0.0
    assert sigma_damping(0.05, 0.2, 0.1) == pytest.approx(0.2 * math.sqrt(0.75), abs=1e-15)
    assert sigma_damping(0.1, 0.2, 0.1) == 0.0


@pytest.mark.parametrize("s", S_CASES, ids=["far", "near", "multi", "singular"])
def test_filtered_exact_on_well_conditioned_directions(rng: np.random.Generator, s: np.ndarray) -> None:
    lmax, eps = 0.2, 0.1
    J, U, V = with_sigma(rng, s)
    v = rng.normal(size=6)
    r = make("filtered", lambda_max=lmax, epsilon=eps, speed_scaling="off").solve(J, v, np.zeros(6))
    comp = V.T @ r.qdot   # the solution's component along each input singular direction
    exact = (U.T @ v) / np.where(s > 0, s, 1.0)
    good = s >= eps
    assert np.abs(comp[good] - exact[good]).max() < 1e-9 * max(1.0, np.abs(exact[good]).max())
    lam = np.where(s < eps, lmax * np.sqrt(np.clip(1 - (s / eps) ** 2, 0, None)), 0.0)
    assert np.abs(r.damping_dir - lam).max() < 1e-12 and r.damping == pytest.approx(lam.max())
    ref = svd_damped(U, s, V, lam, v)
    assert np.abs(r.qdot - ref).max() < 1e-8 * max(1.0, np.abs(ref).max())


def test_sdls_clamps_and_is_exact_when_unclamped(rng: np.random.Generator) -> None:
    for J in near_singular(rng) + singular_jacobians():
        r = make("sdls", gamma_max=2.0).solve(J, 5 * rng.normal(size=6), np.zeros(6))
        assert np.abs(r.qdot).max() <= 2.0 * (1 + 1e-12)
    # With a generous budget and a small twist no clamp is active: the exact inverse.
    for J in well_conditioned(rng, 5, cond_max=20):
        v = 1e-3 * rng.normal(size=6)
        r = make("sdls", gamma_max=100.0).solve(J, v, np.zeros(6))
        assert np.abs(r.qdot - np.linalg.solve(J, v)).max() < 1e-10 and r.damping == 0.0


# --------------------------------------------------------------------------------- safety


@pytest.mark.parametrize("name", CLOSED_FORM)
def test_uniform_scaling_preserves_direction_and_caps(rng: np.random.Generator, name: str) -> None:
    base = make(name, speed_scaling="off")
    scaled = make(name, speed_scaling="uniform")
    for J in near_singular(rng)[:3]:
        v = 2.0 * rng.normal(size=6)
        a = base.solve(J, v, np.zeros(6))
        if not a.ok:
            continue
        a = a.qdot.copy()
        r = scaled.solve(J, v, np.zeros(6))
        peak = np.abs(a / VMAX).max()
        if peak > 1:
            assert r.status == Status.SCALED
            assert np.abs(r.qdot / VMAX).max() == pytest.approx(1.0, abs=1e-12)
            assert np.abs(r.qdot - a / peak).max() < 1e-12 * np.abs(a).max()  # same direction
        else:
            assert np.array_equal(r.qdot, a)


def _approach_setup(rng: np.random.Generator) -> tuple[np.ndarray, Safety, np.ndarray]:
    """A UR5 pose near the wrist singularity with condition number between the thresholds."""
    q = np.array([0.3, -1.0, 1.1, -1.2, 0.02, 0.1])
    J = jacobian_explicit(q)
    p = dataclasses.replace(solvers.default_params("inverse"), approach="on", cond_slow=20.0, cond_stop=1e5)
    safety = Safety(p, CTX, np.ones(6))
    cond = np.linalg.cond(J)
    assert 20.0 < cond < 1e5
    return J, safety, q


def test_approach_gradient_decides_toward(rng: np.random.Generator) -> None:
    """m . v is the first-order rate of log(cond) under qdot = J^-1 v (finite differences)."""
    J, safety, q = _approach_setup(rng)
    from controller.solvers.base import SolverResult
    from controller.solvers.linalg import SVD

    for _ in range(5):
        v = rng.normal(size=6)
        vw = v.copy()
        safety.slow(J, safety.w[:, None] * J, vw, SVD(), SolverResult())
        m = safety.m
        qdot = np.linalg.solve(J, v)
        h = 1e-7
        rate = (np.log(np.linalg.cond(jacobian_explicit(q + h * qdot))) -
                np.log(np.linalg.cond(jacobian_explicit(q - h * qdot)))) / (2 * h)
        # m is normalised: m . v = rate / |J^-T g|, so compare signs and the normalised rate.
        assert np.sign(m @ v) == np.sign(rate)


def test_approach_scaling_leaves_motion_away_unchanged(rng: np.random.Generator) -> None:
    J, safety, q = _approach_setup(rng)
    plain = make("inverse")
    slowed = make("inverse", approach="on", cond_slow=20.0, cond_stop=1e5)
    away = toward = 0
    for _ in range(40):
        v = rng.normal(size=6)
        a = plain.solve(J, v, q).qdot.copy()
        r = slowed.solve(J, v, q)
        m = slowed.safety.m
        if m @ v <= 0:  # moving away from (or along) the singularity: full speed, exactly
            away += 1
            assert r.status == Status.OK and np.abs(r.qdot - a).max() < 1e-9 * np.abs(a).max()
        else:           # toward: only the component along m is scaled, by alpha
            toward += 1
            assert r.status == Status.SLOWED and 0.0 <= r.alpha < 1.0
            v_exp = v - (1 - r.alpha) * (m @ v) * m
            assert np.abs(r.qdot - np.linalg.solve(J, v_exp)).max() < 1e-9 * np.abs(a).max()
    assert away and toward


def test_approach_scaling_stops_toward_component_at_upper_threshold() -> None:
    q = np.array([0.3, -1.0, 1.1, -1.2, 1e-4, 0.1])
    J = jacobian_explicit(q)
    assert np.linalg.cond(J) > 150
    s = make("inverse", approach="on", cond_slow=30.0, cond_stop=150.0)
    rng = np.random.default_rng(3)
    for _ in range(20):
        v = rng.normal(size=6)
        r = s.solve(J, v, q)
        if r.status == Status.SLOWED:
            assert r.alpha == 0.0
            assert abs(s.safety.m @ (J @ r.qdot)) < 1e-9 * np.abs(J @ r.qdot).max()  # no toward motion left


# ------------------------------------------------------------------------------------------ qp

BACKENDS = available_backends()


def tight_context(rng: np.random.Generator) -> tuple[Context, np.ndarray]:
    q = rng.uniform(-1, 1, size=6)
    lim = JointLimits(q - rng.uniform(0.001, 0.05, 6), q + rng.uniform(0.001, 0.05, 6), np.full(6, 0.5))
    return Context(lim, 0.002), q


def qp_box(ctx: Context, q: np.ndarray, k: float = 20.0, margin: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    lim = ctx.limits
    lo = np.clip(k * (lim.lower + margin - q), -lim.velocity, lim.velocity)
    hi = np.clip(k * (lim.upper - margin - q), -lim.velocity, lim.velocity)
    return lo, hi


@pytest.mark.parametrize("backend", BACKENDS)
def test_qp_inside_bounds_and_optimal(rng: np.random.Generator, backend: str) -> None:
    for _ in range(6):
        ctx, q = tight_context(rng)
        s = make("qp", ctx, backend=backend, priority="weighted", limit_margin=0.0)  # one QP, the box qp_box gives; position-first: test_hard_conditions
        J = jacobian_explicit(random_q(rng, 1, -math.pi, math.pi)[0])
        v = rng.normal(size=6)
        r = s.solve(J, v, q)
        lo, hi = qp_box(ctx, q)
        assert r.ok and np.all(r.qdot >= lo) and np.all(r.qdot <= hi)  # exactly, after clipping
        ref = box_qp_reference(J.T @ J + 0.01**2 * np.eye(6), -J.T @ v, lo, hi)
        P, g = J.T @ J + 0.01**2 * np.eye(6), -J.T @ v

        def f(x: np.ndarray, P: np.ndarray = P, g: np.ndarray = g) -> float:
            return float(0.5 * x @ P @ x + g @ x)

        gap = 2e-3 if backend == "proxqp" else 1e-5  # ProxQP: see below
        assert f(r.qdot) - f(ref) < gap * (1.0 + abs(f(ref)))  # optimal value, relative
        # The minimiser [rad/s]: active-set backends and polished OSQP are near exact, Clarabel
        # (interior point) stops at eps; ProxQP's augmented Lagrangian leaves argmin errors up
        # to ~1e-2 (value gaps ~1e-3) on these tight, partly ill-conditioned boxes even at
        # eps 1e-7, so only its value is checked, loosely: a property of that backend.
        if backend != "proxqp":
            tol = 1e-4 if backend == "clarabel" else 1e-6
            assert np.abs(r.qdot - ref).max() < tol


def box_qp_reference(P: np.ndarray, g: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """min 1/2 x^T P x + g^T x on lo <= x <= hi by enumerating all 3^6 active sets and keeping
    the one that satisfies the KKT conditions (unique: P is positive definite)."""
    import itertools

    for pattern in itertools.product((0, 1, 2), repeat=6):  # free, at lower, at upper
        a = np.array(pattern)
        x = np.where(a == 1, lo, np.where(a == 2, hi, 0.0))
        f = a == 0
        if f.any():
            x[f] = np.linalg.solve(P[np.ix_(f, f)], -(g[f] + P[np.ix_(f, ~f)] @ x[~f]))
        grad = P @ x + g
        tol = 1e-10 * (1 + np.abs(grad).max())
        if (np.all(x[f] >= lo[f] - tol) and np.all(x[f] <= hi[f] + tol)
                and np.all(grad[a == 1] >= -tol) and np.all(grad[a == 2] <= tol)):
            return x
    raise AssertionError("no KKT point found")


@pytest.mark.parametrize("backend", BACKENDS)
def test_qp_equals_damped_ls_when_no_bound_active(rng: np.random.Generator, backend: str) -> None:
    s = make("qp", backend=backend, priority="weighted")
    for J in well_conditioned(rng, 5, cond_max=20):
        v = 0.05 * rng.normal(size=6)
        r = s.solve(J, v, np.zeros(6))
        ref = J.T @ np.linalg.solve(J @ J.T + 0.01**2 * np.eye(6), v)
        assert np.abs(ref).max() < math.pi  # no bound active
        assert r.ok and r.iterations == 0 and np.abs(r.qdot - ref).max() < 1e-12


def test_max_alpha_ratio_test(rng: np.random.Generator) -> None:
    for _ in range(200):
        x = rng.normal(size=6) * 3
        l, u = -rng.uniform(0, 2, 6), rng.uniform(0, 2, 6)
        a = max_alpha(x, l, u)
        assert 0.0 <= a <= 1.0
        assert np.all(a * x >= l - 1e-12) and np.all(a * x <= u + 1e-12)
        if a < 1.0:  # a larger alpha breaks a bound
            b = a + 1e-9
            assert np.any(b * x < l) or np.any(b * x > u)


def test_qp_direction_mode_parallel(rng: np.random.Generator) -> None:
    for _ in range(10):
        ctx, q = tight_context(rng)
        s = make("qp", ctx, mode="direction", alpha_min=0.0)
        J = well_conditioned(rng, 1)[0]
        v = rng.normal(size=6)
        r = s.solve(J, v, q)
        lo, hi = qp_box(ctx, q)
        out = J @ r.qdot
        assert 0.0 <= r.alpha <= 1.0 and np.all(r.qdot >= lo) and np.all(r.qdot <= hi)
        if r.alpha > 0:
            cos = out @ v / (np.linalg.norm(out) * np.linalg.norm(v))
            assert cos > 1 - 1e-6
            assert np.abs(out - r.alpha * v).max() < 1e-9 * np.abs(v).max()


def test_qp_direction_mode_never_stuck(rng: np.random.Generator) -> None:
    s = make("qp", mode="direction", alpha_min=0.02)
    v = np.array([0.3, -0.1, 0.2, 0.0, 0.1, 0.0])
    for J in singular_jacobians()[:3] + near_singular(rng)[:2]:
        r = s.solve(J, v, np.zeros(6))
        assert r.status == Status.DAMPED and r.ok and r.alpha < 0.02
        assert np.linalg.norm(r.qdot) > 0 and np.abs(r.qdot).max() <= math.pi  # moves, inside the box
        assert (J @ r.qdot) @ v > 0  # toward the command where it can


def test_qp_acceleration_limit(rng: np.random.Generator) -> None:
    a_max = 50.0
    s = make("qp", accel_limit=a_max)
    prev = np.zeros(6)
    J = well_conditioned(rng, 1)[0]
    for _ in range(30):
        r = s.solve(J, rng.normal(size=6), np.zeros(6))
        assert np.abs(r.qdot - prev).max() <= a_max * CTX.dt * (1 + 1e-12)
        assert np.abs(r.qdot).max() <= math.pi
        prev = r.qdot.copy()


def test_qp_acceleration_window_yields_to_position_limits() -> None:
    ctx = Context(JointLimits(np.full(6, -1.0), np.full(6, 1.0), VMAX), 0.002)
    s = make("qp", ctx, accel_limit=10.0)
    s.qdot_prev[:] = 3.0  # moving fast toward the upper limit, which is now 0.01 rad away
    q = np.full(6, 0.99)
    r = s.solve(np.eye(6), np.full(6, 3.0), q)
    assert np.all(r.qdot <= 20.0 * 0.01 + 1e-12)  # the position bound wins over the window


def test_qp_fallback_on_failed_solve(rng: np.random.Generator) -> None:
    ctx, q = tight_context(rng)
    s = make("qp", ctx, max_iter=1, eps=1e-12)
    J = jacobian_explicit(random_q(rng, 1, -math.pi, math.pi)[0])
    r = s.solve(J, 5 * rng.normal(size=6), q)
    lo, hi = qp_box(ctx, q)
    assert not r.ok and r.status == Status.FALLBACK
    assert np.all(r.qdot >= lo) and np.all(r.qdot <= hi) and np.isfinite(r.qdot).all()


def test_qp_fallback_on_backend_error(rng: np.random.Generator, monkeypatch: pytest.MonkeyPatch) -> None:
    import qpsolvers

    def boom(*args: object, **kwargs: object) -> None:
        raise RuntimeError("backend exploded")

    monkeypatch.setattr(qpsolvers, "solve_qp", boom)
    ctx, q = tight_context(rng)
    other = next(b for b in BACKENDS if b != "osqp")
    s = make("qp", ctx, backend=other)
    r = s.solve(jacobian_explicit(random_q(rng, 1, -math.pi, math.pi)[0]), 5 * rng.normal(size=6), q)
    lo, hi = qp_box(ctx, q)
    assert not r.ok and r.status == Status.FALLBACK and np.all(r.qdot >= lo) and np.all(r.qdot <= hi)


# ---------------------------------------------------------------------------------- robustness


@pytest.mark.parametrize("name", ALL)
def test_no_nan_anywhere(rng: np.random.Generator, name: str) -> None:
    variants = [{}]
    if name in CLOSED_FORM:
        variants += [{"speed_scaling": "uniform", "approach": "on"}]
    if name == "qp":
        variants += [{"mode": "direction"}, {"accel_limit": 20.0}] + [{"backend": b} for b in BACKENDS if b != "osqp"]
    Js = [jacobian_explicit(q) for q in random_q(rng, 5, -math.pi, math.pi)] + near_singular(rng) + singular_jacobians()
    for changes in variants:
        s = make(name, **changes)
        for J in Js:
            for v in (rng.normal(size=6), np.zeros(6), 10 * rng.normal(size=6)):
                r = s.solve(J, v, rng.uniform(-1, 1, 6))
                assert np.isfinite(r.qdot).all(), (name, changes)
                assert math.isfinite(r.damping) and np.isfinite(r.damping_dir).all()
                if name == "qp":
                    assert np.abs(r.qdot).max() <= math.pi


@pytest.mark.parametrize("name", ALL)
def test_two_solvers_fed_the_same_steps_give_the_same_commands(rng: np.random.Generator, name: str) -> None:
    """A solver's state (warm starts, the previous command, its record) is its own: two built
    alike and fed the same steps return the same numbers, and a result's arrays are not shared."""
    variants = [{}] + ([{"speed_scaling": "uniform", "approach": "on"}] if name in CLOSED_FORM else [{"accel_limit": 20.0}])
    for changes in variants:
        a, b = make(name, **changes), make(name, **changes)
        for J in [jacobian_explicit(q) for q in random_q(rng, 6, -math.pi, math.pi)] + near_singular(rng):
            v, q = 3 * rng.normal(size=6), rng.uniform(-1, 1, 6)
            ra, rb = a.solve(J, v, q), b.solve(J, v, q)
            assert ra.qdot is not rb.qdot, (name, changes)
            assert np.array_equal(ra.qdot, rb.qdot) and np.array_equal(ra.damping_dir, rb.damping_dir), (name, changes)


def test_dls_without_damping_on_a_singular_jacobian_is_the_pseudo_inverse() -> None:
    """lambda = 0 and J singular: J J^T has no Cholesky factor; the least-squares fallback gives
    the minimum-norm solution J^+ v."""
    s = make("dls", damping=0.0, speed_scaling="off")
    rng = np.random.default_rng(5)
    for J in singular_jacobians():
        v = rng.normal(size=6)
        r = s.solve(J, v, np.zeros(6))
        ref = np.linalg.pinv(J, rcond=1e-10) @ v
        assert np.abs(r.qdot - ref).max() < 1e-6 * max(1.0, np.abs(ref).max())  # rad/s


@pytest.fixture(scope="module")
def circle_run() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The circle scenario run with `inverse`: every step's J, commanded twist and qdot."""
    from controller import sim

    info, buf = sim.run(scenario.load("circle"), "inverse", None)
    assert info.completed
    n = buf.n
    return buf.J[:n].copy(), buf.twist_cmd[:n].copy(), buf.qdot_cmd[:n].copy()


@pytest.mark.parametrize("name", [n for n in DAMPED if n != "dls"])
def test_adaptive_defaults_undamped_on_circle(circle_run: tuple[np.ndarray, np.ndarray, np.ndarray], name: str) -> None:
    """With default parameters every adaptive solver gives inverse's qdot (1e-9 rad/s) at every
    step of circle.toml, so the closed-loop runs coincide: no damping far from singularities."""
    Js, vs, qd = circle_run
    s = make(name)
    worst = 0.0
    for J, v, ref in zip(Js, vs, qd):
        r = s.solve(J, v, np.zeros(6))
        assert r.damping == 0.0 and r.status == Status.OK
        worst = max(worst, float(np.abs(r.qdot - ref).max()))
    assert worst < 1e-9
