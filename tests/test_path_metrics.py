"""Issue 12's metrics and acceleration limits: the distance to the geometric path against a
brute-force closest point, the acceleration limit of every solver (held, direction of the
change kept), and the new summary keys against their definitions."""

from __future__ import annotations

import numpy as np
import pytest

from controller import scenario, solvers
from controller.analysis import deviation
from controller.errors import ScenarioError
from controller.rotations import exp_so3, matrix_to_quat, quat_to_matrix
from controller.solvers.base import Context, JointLimits, SolverResult
from controller.solvers.safety import Safety, SafetyParams
from controller.summary import metrics

RNG = np.random.default_rng(12)


def _path() -> tuple[np.ndarray, np.ndarray]:
    """A hold, a line, a quarter circle and a rotation in place, sampled every 2 ms."""
    s = np.linspace(0.0, 1.0, 400)
    line = np.column_stack([0.3 * s, 0.1 * s, np.zeros_like(s)])
    th = 0.5 * np.pi * s
    arc = np.column_stack([0.3 + 0.1 * np.sin(th), 0.1 + 0.1 * (1 - np.cos(th)), np.zeros_like(s)])
    hold = np.repeat(arc[-1:], 200, axis=0)
    p = np.concatenate([np.repeat(line[:1], 50, axis=0), line, arc, hold])
    angles = np.concatenate([np.zeros(850), np.linspace(0.0, 1.2, 200)])
    R = exp_so3(angles[:, None] * np.array([0.0, 0.6, 0.8]))
    return p, matrix_to_quat(R)


@pytest.fixture(params=["_Runs", "_Tree"])
def way(request: pytest.FixtureRequest, monkeypatch: pytest.MonkeyPatch) -> str:
    """Both ways of measuring the distance to a polyline: the runs (short paths) and the k-d
    tree (long ones; here on every path)."""
    if request.param == "_Tree":
        monkeypatch.setattr(deviation, "TREE_ABOVE", 0)
    return request.param


def _uses(way: str, path: np.ndarray) -> bool:
    return type(deviation.Polyline(path).distance.__self__).__name__ == way


def _brute_position(x: np.ndarray, p: np.ndarray, refine: int = 200) -> np.ndarray:
    """Nearest point on the densely resampled polyline (refine points per piece), by brute force."""
    u = np.linspace(0.0, 1.0, refine, endpoint=False)[None, :, None]
    dense = (p[:-1, None, :] + u * (p[1:] - p[:-1])[:, None, :]).reshape(-1, 3)
    dense = np.concatenate([dense, p[-1:]])
    return np.array([np.linalg.norm(dense - xi, axis=1).min() for xi in x])


def test_position_deviation_is_the_brute_force_closest_point(way):
    p, _ = _path()
    assert _uses(way, p)
    x = p[RNG.integers(0, len(p), 300)] + RNG.normal(0.0, 2e-3, (300, 3))
    got = deviation.position_deviation(x, p)
    ref = _brute_position(x, p)
    # the brute force's resampling leaves at most half its spacing (0.9 mm / 200 / 2) too much
    np.testing.assert_allclose(got, ref, rtol=0, atol=3e-6)
    assert got.max() > 3e-3  # the points are really off the path


def _exact_position(x: np.ndarray, p: np.ndarray, chunk: int = 25) -> np.ndarray:
    """Distance from each point to the polyline by brute force over every piece, each in closed
    form (the projection onto the segment, clipped to its ends; a zero-length piece is its point)."""
    a, ab = p[:-1], p[1:] - p[:-1]
    ab2 = np.einsum("ij,ij->i", ab, ab)
    out = np.empty(len(x))
    for i in range(0, len(x), chunk):
        xi = x[i : i + chunk, None, :]
        t = np.clip(((xi - a) * ab).sum(-1) / np.where(ab2 > 0.0, ab2, 1.0), 0.0, 1.0)
        d = xi - (a + t[..., None] * ab)
        out[i : i + chunk] = np.sqrt((d * d).sum(-1).min(axis=1))
    return out


def test_position_deviation_is_exact_on_folded_paths_and_long_pieces(way):
    """A hairpin (out along x, back 1 mm beside it) ending in one long piece among 2 ms samples,
    and points anywhere, the centre of nothing included: the nearest point may be on either leg
    or on the long piece, which a search near the sample of the moment would miss. Against the
    exact distance to every piece (test_position_deviation_is_the_brute_force_closest_point
    checks the pieces' own formula against resampling), to rounding: both are projections of
    numbers ~0.3 m, so they agree to a few eps x 0.3 m ~ 1e-16 m; 1e-12 m allows any order of
    the operations."""
    s = np.linspace(0.0, 1.0, 3000)
    out_leg = np.column_stack([0.3 * s, np.zeros_like(s), np.zeros_like(s)])
    back = np.column_stack([0.3 * s[::-1], np.full_like(s, 1e-3), np.zeros_like(s)])
    p = np.concatenate([out_leg, back, [[0.0, 0.2, 0.0]]])  # the last piece is 0.2 m long
    assert _uses(way, p)
    rng = np.random.default_rng(3)
    x = np.concatenate([p[rng.integers(0, len(p) - 1, 400)] + rng.normal(0.0, 1e-3, (400, 3)),
                        rng.uniform(-0.1, 0.4, (100, 3))])
    got = deviation.position_deviation(x, p)
    legs, long_piece = _exact_position(x, p[:-1]), _exact_position(x, p[-2:])
    np.testing.assert_allclose(got, np.minimum(legs, long_piece), rtol=0, atol=1e-12)
    assert (long_piece < legs - 1e-3).sum() > 10  # some points are nearest to the long piece


def test_rotation_deviation_is_the_brute_force_nearest_orientation(way):
    _, q = _path()
    assert _uses(way, q)
    axis = RNG.normal(size=(200, 3))
    axis /= np.linalg.norm(axis, axis=1, keepdims=True)
    idx = RNG.integers(0, len(q), 200)
    R = np.array([exp_so3(a * 0.01 * RNG.uniform()) @ quat_to_matrix(q[i]) for a, i in zip(axis, idx)])
    tool = matrix_to_quat(R) * RNG.choice([-1.0, 1.0], (200, 1))  # either sign of the same rotation
    got = deviation.rotation_deviation(tool, q)
    # brute force: the rotation angle to orientations resampled 100x finer along the path,
    # which overestimates: the nearest orientation lies up to half a spacing (h) from a
    # resampled one, so ref <= sqrt(got^2 + h^2) (plus the chord's sagitta, 1e-7)
    u = np.linspace(0, 1, 100, endpoint=False)[None, :, None]
    dense = (q[:-1, None, :] + u * (q[1:] - q[:-1])[:, None, :]).reshape(-1, 4)
    dense /= np.linalg.norm(dense, axis=1, keepdims=True)
    ref = np.array([2 * np.arccos(np.clip(np.abs(dense @ t).max(), -1, 1)) for t in tool])
    h = 0.5 * 1.2 / 199 / 100  # the rotation in place: 1.2 rad over 200 samples
    assert np.all(ref >= got - 2e-7)
    assert np.all(ref <= np.sqrt(got**2 + h**2) + 2e-7)
    assert got.max() > 5e-3  # really off the path


@pytest.mark.parametrize("solver", solvers.names())
def test_every_solver_keeps_the_commanded_acceleration_within_the_limits(run_scenario, solver):
    """On the wrist scenario, where the scripted timing asks for far more, the change of the
    commanded qdot between steps (from rest before the first) stays within a_max dt."""
    info, buf, s = run_scenario("wrist_singularity", solver)
    a = np.asarray(info.acceleration_limit)
    np.testing.assert_array_equal(a, scenario.UR5_ACCELERATION)
    qc = buf.qdot_cmd[: buf.n]
    fd = np.abs(np.diff(np.vstack([np.zeros(6), qc]), axis=0)) * info.control_rate_hz  # independent of metrics.qddot
    assert fd.max(axis=0).max() > 0.5 * a.min()  # the limit is approached: the test can fail
    assert np.all(fd <= a * (1 + 1e-9))
    assert s["qddot_peak_rad_s2"] == pytest.approx(fd.max(), rel=1e-12)


def test_acceleration_limiting_keeps_the_direction_of_the_change():
    a = np.array([13.0, 6.0, 19.4, 19.4, 19.4, 19.4])
    dt = 0.002
    ctx = Context(JointLimits(np.full(6, -6.3), np.full(6, 6.3), np.full(6, np.pi), a), dt)
    safety = Safety(SafetyParams(), ctx, np.ones(6))
    r = SolverResult()
    prev = np.zeros(6)
    for _ in range(200):
        want = RNG.uniform(-np.pi, np.pi, 6) * RNG.choice([0.001, 0.1, 1.0])
        r.qdot[:] = want
        safety.limit_change(r)
        safety.remember(r.qdot)
        d_want, d_got = want - prev, r.qdot - prev
        ratio = np.max(np.abs(d_want) / (a * dt))
        if ratio <= 1.0:
            np.testing.assert_array_equal(r.qdot, want)
        else:
            np.testing.assert_allclose(d_got, d_want / ratio, rtol=1e-12, atol=1e-15)
            assert np.max(np.abs(d_got) / (a * dt)) == pytest.approx(1.0, abs=1e-12)
        prev = r.qdot.copy()


def test_acceleration_limits_parse_off_and_reject_bad_values(tmp_path):
    base = scenario.load("circle")
    assert base.limits.acceleration == scenario.UR5_ACCELERATION
    assert scenario.load("circle", {"limits.acceleration": '"off"'}).limits.acceleration is None
    got = scenario.load("circle", {"limits.acceleration": "[1, 2, 3, 4, 5, 6]"}).limits.acceleration
    assert got == (1.0, 2.0, 3.0, 4.0, 5.0, 6.0)
    for bad, field in (("[1, 2, 3]", "limits.acceleration"), ("[1, 2, 3, 4, 5, -6]", "limits.acceleration[5]"),
                       ('"fast"', "limits.acceleration")):
        with pytest.raises(ScenarioError) as exc:
            scenario.load("circle", {"limits.acceleration": bad})
        assert exc.value.field == field
    with pytest.raises(ScenarioError) as exc:
        scenario.load("circle", {"controller.timing": '"wall"'})
    assert exc.value.field == "controller.timing" and "'clock', 'path'" in str(exc.value)


def test_summary_keys_against_their_definitions(run_scenario):
    info, buf, s = run_scenario("wrist_singularity", "dls")
    scn = scenario.load("wrist_singularity")
    n = buf.n
    assert s["nominal_duration_s"] == pytest.approx(scn.duration, abs=1e-12) and s["timing"] == "clock"
    assert s["path_deviation_max_m"] == pytest.approx(buf.path_error[:n].max())
    assert s["path_deviation_rms_m"] == pytest.approx(np.sqrt(np.mean(buf.path_error[:n] ** 2)))
    assert s["path_rot_deviation_max_rad"] == pytest.approx(buf.path_rot_error[:n].max())
    assert s["qdot_measured_peak_rad_s"] == pytest.approx(np.abs(buf.qd[:n]).max())
    # clock timing: the path's distance is never more than the distance to the moving target
    assert np.all(buf.path_error[:n] <= buf.pos_error[:n] + 1e-9)
    assert np.array_equal(buf.s[:n], buf.t[:n]) and np.all(buf.s_dot[:n] == 1.0)
    # the wrist scenario at clock timing leaves the path by millimetres, in the line segment
    assert s["path_deviation_max_m"] > 1e-3
    assert s["path_not_followed"] and all(e["segment"] == "segments[1] (line)" for e in s["path_not_followed"])
    assert metrics.table(s).count("off the path") == len(s["path_not_followed"])
