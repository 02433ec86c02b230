"""Motion segments and timing profiles: the target pose and twist as pure functions of time.

Every segment starts where the previous one ended. A segment is evaluated on an array of local
times, so a whole run's targets are computed once, before the control loop. Positions are in
the world frame [m]; rotations map tool to world; twists are world-frame [v; w] of the tool
point ([m/s], [rad/s]).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal, Protocol

import numpy as np

from .rotations import Array, exp_so3, log_so3, skew

ProfileName = Literal["quintic", "trapezoidal", "linear"]
Frame = Literal["world", "tool"]


@dataclass(frozen=True)
class Profile:
    """Scalar timing law s(tau) from 0 to 1 over a segment of `duration` [s].

    quintic: zero velocity and acceleration at both ends. trapezoidal: constant acceleration
    for `accel_fraction` of the duration, cruise, symmetric deceleration. linear: constant rate.
    """

    kind: ProfileName = "quintic"
    accel_fraction: float = 0.25

    def __call__(self, t: Array, duration: float) -> tuple[Array, Array]:
        """s, ds/dt [1/s] at local times t [s] (clipped to [0, duration])."""
        tau = np.clip(np.asarray(t, dtype=float) / duration, 0.0, 1.0)
        if self.kind == "quintic":
            s = tau**3 * (10.0 - 15.0 * tau + 6.0 * tau**2)
            ds = 30.0 * tau**2 * (1.0 - tau) ** 2 / duration
        elif self.kind == "linear":
            s = tau.copy()
            ds = np.full_like(tau, 1.0 / duration)
        else:
            f = self.accel_fraction
            vp = 1.0 / (1.0 - f)  # peak rate in normalised time
            a = vp / f
            s = np.where(
                tau < f,
                0.5 * a * tau**2,
                np.where(tau <= 1.0 - f, 0.5 * a * f**2 + vp * (tau - f), 1.0 - 0.5 * a * (1.0 - tau) ** 2),
            )
            ds = np.where(tau < f, a * tau, np.where(tau <= 1.0 - f, vp, a * (1.0 - tau))) / duration
        # Outside the segment nothing moves.
        ds = np.where((np.asarray(t) < 0) | (np.asarray(t) > duration), 0.0, ds)
        return s, ds


@dataclass
class Samples:
    """Targets at N times: p (N, 3) [m], R (N, 3, 3), v (N, 3) [m/s], w (N, 3) [rad/s]."""

    p: Array
    R: Array
    v: Array
    w: Array


class Segment(Protocol):
    @property
    def duration(self) -> float:
        """[s]"""
        ...

    def sample(self, t: Array, p0: Array, R0: Array) -> Samples:
        """Targets at local times t (N,) for a segment starting at pose (p0, R0)."""
        ...


def _hold(t: Array, p: Array, R: Array) -> Samples:
    n = len(t)
    return Samples(np.tile(p, (n, 1)), np.tile(R, (n, 1, 1)), np.zeros((n, 3)), np.zeros((n, 3)))


@dataclass(frozen=True)
class Line:
    """Straight line to `to` (world, [m]) or by `by` (world offset, [m]); orientation held."""

    duration: float
    to: tuple[float, float, float] | None = None
    by: tuple[float, float, float] | None = None
    profile: Profile = Profile()

    def sample(self, t: Array, p0: Array, R0: Array) -> Samples:
        delta = np.asarray(self.by, float) if self.by is not None else np.asarray(self.to, float) - p0
        s, ds = self.profile(t, self.duration)
        out = _hold(t, p0, R0)
        out.p = p0 + s[:, None] * delta
        out.v = ds[:, None] * delta
        return out


@dataclass(frozen=True)
class Rotate:
    """Rotation by `angle` [rad] about `axis` through the tool point; the axis is given in the
    world frame or in the tool frame at the segment's start. Position held."""

    duration: float
    axis: tuple[float, float, float]
    angle: float
    frame: Frame = "world"
    profile: Profile = Profile()

    def sample(self, t: Array, p0: Array, R0: Array) -> Samples:
        a = np.asarray(self.axis, float)
        a = a / np.linalg.norm(a)
        if self.frame == "tool":
            a = R0 @ a
        s, ds = self.profile(t, self.duration)
        out = _hold(t, p0, R0)
        out.R = exp_so3((s * self.angle)[:, None] * a) @ R0
        out.w = (ds * self.angle)[:, None] * a
        return out


@dataclass(frozen=True)
class Circle:
    """Arc of `angle` [rad] (2 pi: a full circle) about the world axis `normal` through the
    centre `center` (world, [m]) or `center_offset` (from the start point, [m]); orientation
    held. Positive angles turn counter-clockwise about `normal`."""

    duration: float
    angle: float
    normal: tuple[float, float, float] = (0.0, 0.0, 1.0)
    center: tuple[float, float, float] | None = None
    center_offset: tuple[float, float, float] | None = None
    profile: Profile = Profile()

    def sample(self, t: Array, p0: Array, R0: Array) -> Samples:
        n = np.asarray(self.normal, float)
        n = n / np.linalg.norm(n)
        c = np.asarray(self.center, float) if self.center is not None else p0 + np.asarray(self.center_offset, float)
        s, ds = self.profile(t, self.duration)
        rot = exp_so3((s * self.angle)[:, None] * n)
        r = rot @ (p0 - c)
        out = _hold(t, p0, R0)
        out.p = c + r
        out.v = (ds * self.angle)[:, None] * np.cross(n, r)
        return out


@dataclass(frozen=True)
class Twist:
    """Constant twist for `duration` [s]: `linear` [m/s] and `angular` [rad/s] of the tool point,
    expressed in the world frame or in the (moving) tool frame."""

    duration: float
    linear: tuple[float, float, float]
    angular: tuple[float, float, float]
    frame: Frame = "world"

    def sample(self, t: Array, p0: Array, R0: Array) -> Samples:
        tt = np.clip(np.asarray(t, float), 0.0, self.duration)
        active = (np.asarray(t) >= 0) & (np.asarray(t) <= self.duration)
        v = np.asarray(self.linear, float)
        w = np.asarray(self.angular, float)
        if self.frame == "world":
            p = p0 + tt[:, None] * v
            R = exp_so3(tt[:, None] * w) @ R0
            vw = np.tile(v, (len(tt), 1))
            ww = np.tile(w, (len(tt), 1))
        else:
            # Body twist: R' = R [w], p' = R v, so R = R0 exp([w] t), p = p0 + R0 V(t) v.
            Rb = exp_so3(tt[:, None] * w)
            R = R0 @ Rb
            th = np.linalg.norm(w)
            K = skew(w)
            if th < 1e-12:
                V = tt[:, None, None] * np.eye(3)
            else:
                a = ((1.0 - np.cos(th * tt)) / th**2)[:, None, None]
                b = ((tt - np.sin(th * tt) / th) / th**2)[:, None, None]
                V = tt[:, None, None] * np.eye(3) + a * K + b * (K @ K)
            p = p0 + (R0 @ V @ v)
            vw = R @ v
            ww = R @ w
        return Samples(p, R, vw * active[:, None], ww * active[:, None])


@dataclass(frozen=True)
class Move:
    """Point-to-point move to a pose: straight line in position, constant-axis rotation (slerp)
    in orientation, both on one timing profile."""

    duration: float
    position: tuple[float, float, float]
    rotation: tuple[tuple[float, float, float], ...]  # 3x3, tool to world
    profile: Profile = Profile()

    def sample(self, t: Array, p0: Array, R0: Array) -> Samples:
        p1 = np.asarray(self.position, float)
        R1 = np.asarray(self.rotation, float)
        u = log_so3(R0.T @ R1)  # in the start tool frame
        s, ds = self.profile(t, self.duration)
        out = _hold(t, p0, R0)
        out.p = p0 + s[:, None] * (p1 - p0)
        out.v = ds[:, None] * (p1 - p0)
        out.R = R0 @ exp_so3(s[:, None] * u)
        out.w = ds[:, None] * (R0 @ u)
        return out


@dataclass(frozen=True)
class Hold:
    """Stay at the current pose for `duration` [s]."""

    duration: float

    def sample(self, t: Array, p0: Array, R0: Array) -> Samples:
        return _hold(t, p0, R0)


class Trajectory:
    """Segments played one after another from a start pose (p0 (3,), R0 (3, 3))."""

    def __init__(self, segments: tuple[Segment, ...], p0: Array, R0: Array) -> None:
        self.segments = segments
        self.starts = np.concatenate([[0.0], np.cumsum([s.duration for s in segments])])
        self.duration = float(self.starts[-1])
        # Each segment's start pose is the previous one's end pose.
        self._poses: list[tuple[Array, Array]] = []
        p, R = np.asarray(p0, float), np.asarray(R0, float)
        for seg in segments:
            self._poses.append((p, R))
            end = seg.sample(np.array([seg.duration]), p, R)
            p, R = end.p[0], end.R[0]
        self.end_pose = (p, R)

    def sample(self, t: Array) -> Samples:
        """Targets at absolute times t (N,) [s]; after the last segment the final pose holds."""
        t = np.asarray(t, float)
        out = _hold(t, *self.end_pose)
        idx = np.searchsorted(self.starts, t, side="right") - 1
        for i, seg in enumerate(self.segments):
            mask = idx == i
            if not mask.any():
                continue
            part = seg.sample(t[mask] - self.starts[i], *self._poses[i])
            out.p[mask], out.R[mask], out.v[mask], out.w[mask] = part.p, part.R, part.v, part.w
        return out
