"""Targets: each segment's twist is the time derivative of its pose, segments join up, and
every segment type ends where its parameters say."""

from __future__ import annotations

import numpy as np
import pytest

from controller.rotations import exp_so3, log_so3, rpy_to_matrix
from controller.trajectory import Circle, Hold, Line, Move, Profile, Rotate, Trajectory, Twist

P0 = np.array([-0.49, -0.11, 0.43])
R0 = rpy_to_matrix([np.pi, 0.1, np.pi / 2])
SEGMENTS = [
    Line(1.5, by=(0.1, -0.05, 0.02)),
    Line(1.0, to=(-0.3, 0.1, 0.5), profile=Profile("trapezoidal", 0.3)),
    Rotate(1.2, (0.0, 1.0, 1.0), 0.7, "tool"),
    Rotate(1.0, (1.0, 0.0, 0.0), -0.4, "world", Profile("linear")),
    Circle(2.0, 4.0, (0.3, 0.0, 1.0), center_offset=(0.05, 0.02, 0.0)),
    Twist(1.0, (0.02, 0.01, -0.03), (0.2, -0.1, 0.4), "tool"),
    Twist(1.0, (0.02, 0.01, -0.03), (0.2, -0.1, 0.4), "world"),
    Move(1.5, (-0.4, 0.0, 0.4), tuple(map(tuple, rpy_to_matrix([3.0, 0.2, 1.0])))),
    Hold(0.3),
]


@pytest.mark.parametrize("seg", SEGMENTS, ids=lambda s: type(s).__name__)
def test_twist_is_the_derivative_of_the_pose(seg):
    # Central differences of p and R against the reported world twist, inside the segment.
    h = 1e-6
    t = np.linspace(0.05, seg.duration - 0.05, 17)
    a, b, c = seg.sample(t - h, P0, R0), seg.sample(t, P0, R0), seg.sample(t + h, P0, R0)
    v_fd = (c.p - a.p) / (2 * h)
    w_fd = log_so3(c.R @ np.swapaxes(a.R, 1, 2)) / (2 * h)
    np.testing.assert_allclose(b.v, v_fd, atol=1e-6)
    np.testing.assert_allclose(b.w, w_fd, atol=1e-6)


@pytest.mark.parametrize("seg", SEGMENTS, ids=lambda s: type(s).__name__)
def test_segment_starts_at_the_start_pose_and_rotations_stay_orthonormal(seg):
    s = seg.sample(np.array([0.0, seg.duration / 2, seg.duration]), P0, R0)
    np.testing.assert_allclose(s.p[0], P0, atol=1e-12)
    np.testing.assert_allclose(s.R[0], R0, atol=1e-12)
    np.testing.assert_allclose(s.R @ np.swapaxes(s.R, 1, 2), np.broadcast_to(np.eye(3), (3, 3, 3)), atol=1e-12)


def test_end_poses_match_the_parameters():
    line = Line(1.0, to=(-0.3, 0.1, 0.5)).sample(np.array([1.0]), P0, R0)
    np.testing.assert_allclose(line.p[0], [-0.3, 0.1, 0.5], atol=1e-12)
    rot = Rotate(1.0, (0.0, 0.0, 2.0), 0.5, "world").sample(np.array([1.0]), P0, R0)
    np.testing.assert_allclose(rot.R[0], exp_so3(np.array([0.0, 0.0, 0.5])) @ R0, atol=1e-12)
    tool = Rotate(1.0, (1.0, 0.0, 0.0), 0.5, "tool").sample(np.array([1.0]), P0, R0)
    np.testing.assert_allclose(tool.R[0], R0 @ exp_so3(np.array([0.5, 0.0, 0.0])), atol=1e-12)
    full = Circle(1.0, 2 * np.pi, center_offset=(0.1, 0.0, 0.0)).sample(np.linspace(0, 1, 101), P0, R0)
    np.testing.assert_allclose(full.p[-1], P0, atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(full.p - (P0 + [0.1, 0, 0]), axis=1), 0.1, atol=1e-12)
    R1 = rpy_to_matrix([3.0, 0.2, 1.0])
    mv = Move(1.0, (-0.4, 0.0, 0.4), tuple(map(tuple, R1))).sample(np.array([1.0]), P0, R0)
    np.testing.assert_allclose(mv.p[0], [-0.4, 0.0, 0.4], atol=1e-12)
    np.testing.assert_allclose(mv.R[0], R1, atol=1e-12)


def test_tool_frame_twist_is_constant_in_the_tool_frame():
    tw = Twist(2.0, (0.02, 0.01, -0.03), (0.2, -0.1, 0.4), "tool")
    s = tw.sample(np.linspace(0.0, 2.0, 9), P0, R0)
    body_v = np.einsum("nji,nj->ni", s.R, s.v)  # R^T v
    body_w = np.einsum("nji,nj->ni", s.R, s.w)
    np.testing.assert_allclose(body_v, np.tile([0.02, 0.01, -0.03], (9, 1)), atol=1e-12)
    np.testing.assert_allclose(body_w, np.tile([0.2, -0.1, 0.4], (9, 1)), atol=1e-12)


@pytest.mark.parametrize("kind", ["quintic", "trapezoidal", "linear"])
def test_profiles_go_from_0_to_1_with_rate_integrating_to_1(kind):
    prof = Profile(kind)  # type: ignore[arg-type]
    t = np.linspace(0.0, 2.0, 20001)
    s, ds = prof(t, 2.0)
    assert s[0] == pytest.approx(0.0, abs=1e-12) and s[-1] == pytest.approx(1.0, abs=1e-12)
    assert np.all(np.diff(s) >= -1e-15)
    assert np.trapezoid(ds, t) == pytest.approx(1.0, abs=1e-6)


def test_trajectory_chains_segments_and_holds_after_the_end():
    traj = Trajectory(tuple(SEGMENTS), P0, R0)
    assert traj.duration == pytest.approx(sum(s.duration for s in SEGMENTS))
    # Continuity across every junction.
    for t in traj.starts[1:-1]:
        a, b = traj.sample(np.array([t - 1e-9])), traj.sample(np.array([t + 1e-9]))
        np.testing.assert_allclose(a.p, b.p, atol=1e-8)
        np.testing.assert_allclose(a.R, b.R, atol=1e-8)
    after = traj.sample(np.array([traj.duration + 1.0]))
    np.testing.assert_allclose(after.p[0], traj.end_pose[0], atol=1e-12)
    assert np.abs(after.v).max() == 0.0 and np.abs(after.w).max() == 0.0


# ---------------------------------------------------------------- timing profiles: their shapes

T = 2.0


def _accel(prof: Profile, t: np.ndarray, h: float = 1e-6) -> np.ndarray:
    """d2s/dt2 by central differences of the profile's own rate."""
    return (prof(t + h, T)[1] - prof(t - h, T)[1]) / (2 * h)


@pytest.mark.parametrize("f", [0.1, 0.25, 0.4, 0.5])
def test_trapezoidal_profile_phases(f):
    """Constant acceleration a = 1/(f (1-f) T^2) for f T, cruise at 1/((1-f) T), symmetric
    deceleration: the closed forms at the phase boundaries and inside each phase."""
    prof = Profile("trapezoidal", f)
    v_peak, a = 1.0 / ((1.0 - f) * T), 1.0 / (f * (1.0 - f) * T**2)
    t1, t2 = f * T, (1.0 - f) * T  # end of acceleration, start of deceleration
    s, ds = prof(np.array([0.0, t1, t2, T]), T)
    np.testing.assert_allclose(s, [0.0, f / (2 * (1 - f)), 1.0 - f / (2 * (1 - f)), 1.0], atol=1e-12)
    np.testing.assert_allclose(ds, [0.0, v_peak, v_peak, 0.0], atol=1e-12)
    inside = lambda lo, hi: np.linspace(lo, hi, 9)[1:-1]  # noqa: E731
    ramp = inside(0.0, t1)
    np.testing.assert_allclose(prof(ramp, T)[1], a * ramp, rtol=1e-12)
    np.testing.assert_allclose(_accel(prof, ramp), a, rtol=1e-6)
    np.testing.assert_allclose(_accel(prof, inside(T - t1, T)), -a, rtol=1e-6)
    if f < 0.5:
        cruise = inside(t1, t2)
        np.testing.assert_allclose(prof(cruise, T)[1], v_peak, rtol=1e-12)
        np.testing.assert_allclose(_accel(prof, cruise), 0.0, atol=1e-6)
    # ds is the derivative of s (the rate and the position agree across the phases).
    t = np.linspace(0.01, T - 0.01, 41)
    h = 1e-6
    np.testing.assert_allclose((prof(t + h, T)[0] - prof(t - h, T)[0]) / (2 * h), prof(t, T)[1], atol=1e-6)


def test_quintic_profile_shape():
    """s = 10 tau^3 - 15 tau^4 + 6 tau^5: zero rate and acceleration at both ends, peak rate
    15/(8 T) at mid-time, peak acceleration 10/(sqrt(3) T^2) at tau = (3 - sqrt 3)/6."""
    prof = Profile("quintic")
    s, ds = prof(np.array([0.0, T / 2, T]), T)
    np.testing.assert_allclose(s, [0.0, 0.5, 1.0], atol=1e-12)
    np.testing.assert_allclose(ds, [0.0, 15.0 / (8.0 * T), 0.0], atol=1e-12)
    h = 1e-5
    np.testing.assert_allclose(_accel(prof, np.array([h, T / 2, T - h]), h), 0.0, atol=1e-4)
    t = np.linspace(0.0, T, 20001)
    assert prof(t, T)[1].max() == pytest.approx(15.0 / (8.0 * T), rel=1e-9)
    tau_star = (3.0 - np.sqrt(3.0)) / 6.0
    assert _accel(prof, np.array([tau_star * T]))[0] == pytest.approx(10.0 / (np.sqrt(3.0) * T**2), rel=1e-6)
    assert np.abs(_accel(prof, t[1:-1])).max() == pytest.approx(10.0 / (np.sqrt(3.0) * T**2), rel=1e-4)


def test_linear_profile_and_every_profile_outside_its_segment():
    prof = Profile("linear")
    t = np.linspace(0.0, T, 11)
    s, ds = prof(t, T)
    np.testing.assert_allclose(s, t / T, atol=1e-15)
    np.testing.assert_allclose(ds, 1.0 / T, rtol=1e-15)
    for kind in ("quintic", "trapezoidal", "linear"):
        s, ds = Profile(kind)(np.array([-0.5, -1e-9, T + 1e-9, T + 3.0]), T)  # type: ignore[arg-type]
        np.testing.assert_allclose(s, [0.0, 0.0, 1.0, 1.0], atol=1e-9)
        assert np.all(ds == 0.0), kind


# ---------------------------------------------------------------- segments: what their fields mean


def test_circle_about_an_absolute_centre_and_a_non_unit_normal():
    """The centre as a point, the normal of any length: the radius is the distance of the start
    point from the axis, the angle turned is `angle` about the unit normal."""
    c = P0 + np.array([0.05, 0.03, 0.0])
    n = np.array([0.0, 0.0, 3.0])
    seg = Circle(1.0, np.pi / 2, n, center=tuple(c))
    t = np.linspace(0.0, 1.0, 11)
    s = seg.sample(t, P0, R0)
    np.testing.assert_allclose(np.linalg.norm(s.p - c, axis=1), np.linalg.norm(P0 - c), atol=1e-12)
    np.testing.assert_allclose(s.p[-1], c + exp_so3(np.array([0.0, 0.0, np.pi / 2])) @ (P0 - c), atol=1e-12)
    # every sample on the arc at the profile's fraction of the angle (a normal scaled by its
    # norm, 9 pi / 2 = pi / 2 at the end, would turn too far in between)
    frac, _ = seg.profile(t, 1.0)
    for k in range(len(t)):
        want = c + exp_so3(np.array([0.0, 0.0, frac[k] * np.pi / 2])) @ (P0 - c)
        np.testing.assert_allclose(s.p[k], want, atol=1e-12, err_msg=f"sample {k}")
    np.testing.assert_allclose(s.p[:, 2], P0[2], atol=1e-12)


@pytest.mark.parametrize("frame", ["world", "tool"])
def test_a_twist_stops_outside_its_segment(frame):
    """Before 0 the pose is the start, after `duration` the end; the twist is zero outside."""
    tw = Twist(1.0, (0.02, 0.01, -0.03), (0.2, -0.1, 0.4), frame)  # type: ignore[arg-type]
    s = tw.sample(np.array([-0.5, 0.0, 1.0, 1.5]), P0, R0)
    np.testing.assert_allclose(s.p[0], P0, atol=1e-15)
    np.testing.assert_allclose(s.R[0], R0, atol=1e-15)
    np.testing.assert_allclose(s.p[3], s.p[2], atol=1e-15)
    np.testing.assert_allclose(s.R[3], s.R[2], atol=1e-15)
    assert np.all(s.v[[0, 3]] == 0.0) and np.all(s.w[[0, 3]] == 0.0)
    assert np.all(np.isfinite(s.v)) and np.all(np.isfinite(s.w))


def test_a_world_twist_is_constant_in_the_world_and_a_tool_twist_without_rotation_moves_straight():
    t = np.linspace(0.0, 1.0, 5)
    world = Twist(1.0, (0.02, 0.01, -0.03), (0.2, -0.1, 0.4), "world").sample(t, P0, R0)
    np.testing.assert_allclose(world.v, np.tile([0.02, 0.01, -0.03], (5, 1)), atol=1e-15)
    np.testing.assert_allclose(world.w, np.tile([0.2, -0.1, 0.4], (5, 1)), atol=1e-15)
    np.testing.assert_allclose(world.p, P0 + t[:, None] * [0.02, 0.01, -0.03], atol=1e-15)
    straight = Twist(1.0, (0.02, 0.01, -0.03), (0.0, 0.0, 0.0), "tool").sample(t, P0, R0)
    np.testing.assert_allclose(straight.p, P0 + t[:, None] * (R0 @ [0.02, 0.01, -0.03]), atol=1e-15)
    np.testing.assert_allclose(straight.R, np.broadcast_to(R0, (5, 3, 3)), atol=1e-15)


def test_trajectory_samples_each_segment_from_its_own_start_and_takes_the_next_at_a_junction():
    """At an absolute time in segment i, the targets are segment i's at the local time from its
    start pose; at a junction time exactly, the segment that starts there."""
    segs = (Twist(0.5, (0.02, 0.0, 0.0), (0.0, 0.0, 0.0)), Twist(0.5, (0.0, -0.03, 0.0), (0.0, 0.0, 0.5)),
            Line(0.5, by=(0.0, 0.0, 0.05), profile=Profile("linear")))
    traj = Trajectory(segs, P0, R0)
    starts = [(P0, R0)]
    for seg in segs[:-1]:
        end = seg.sample(np.array([seg.duration]), *starts[-1])
        starts.append((end.p[0], end.R[0]))
    t = np.array([0.1, 0.5, 0.7, 1.0, 1.3])
    got = traj.sample(t)
    for k, tk in enumerate(t):
        i = int(np.searchsorted(traj.starts, tk, side="right") - 1)
        want = segs[i].sample(np.array([tk - traj.starts[i]]), *starts[i])
        np.testing.assert_allclose(got.p[k], want.p[0], atol=1e-15)
        np.testing.assert_allclose(got.v[k], want.v[0], atol=1e-15)
        np.testing.assert_allclose(got.w[k], want.w[0], atol=1e-15)
    np.testing.assert_allclose(got.v[1], [0.0, -0.03, 0.0], atol=1e-15)  # t = 0.5: the second twist's
    np.testing.assert_allclose(got.v[3], [0.0, 0.0, 0.1], atol=1e-15)  # t = 1.0: the line's (0.05 m in 0.5 s)
