"""RunBuffers: every array of one run, one row per control step, allocated before the loop.

The simulator fills it, `manipulability.derive` adds the quantities computed after the run,
`metrics` summarises it, `recording` stores it and reads it back. Frames: world unless said;
quaternions [w, x, y, z].
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .rotations import Array


@dataclass
class RunInfo:
    """What was run: written into the recording's properties and the summary."""

    scenario: str
    scenario_path: str
    description: str
    solver: str
    params: dict[str, Any]
    gains: dict[str, float]
    control_rate_hz: float
    joint_lower: list[float]
    joint_upper: list[float]
    velocity_limit: list[float]
    completed: bool = False
    stop_reason: str = ""


@dataclass
class RunBuffers:
    """Shapes with N control steps (only the first `n` rows are filled):

    t (N,) [s]; q, qd (N, 6) measured joint positions [rad] and speeds [rad/s];
    qdot_cmd (N, 6) commanded speeds [rad/s]; tool_p, target_p (N, 3) [m];
    tool_quat, target_quat (N, 4); twist_cmd (N, 6) commanded twist [m/s, rad/s];
    pos_error (N,) [m], rot_error (N,) [rad]; J (N, 6, 6); solver record: ok, status,
    damping (the largest lambda applied), damping_dir (N, 6) (lambda per singular direction),
    alpha, iterations, solve_time_us (controller time per step [us], physics
    excluded); body_p (N, B, 3), body_quat (N, B, 4) for the 3D view.
    Derived after the run: sigma (N, 6) singular values of J (descending), yoshikawa,
    condition (N,), factors (N, 3) = [sin(theta3), sin(theta5), shoulder factor] [-, -, m].
    """

    t: Array
    q: Array
    qd: Array
    qdot_cmd: Array
    tool_p: Array
    tool_quat: Array
    target_p: Array
    target_quat: Array
    twist_cmd: Array
    pos_error: Array
    rot_error: Array
    J: Array
    ok: NDArray[np.bool_]
    status: NDArray[np.int64]
    damping: Array
    damping_dir: Array
    alpha: Array
    iterations: NDArray[np.int64]
    solve_time_us: Array
    body_p: Array
    body_quat: Array
    sigma: Array
    yoshikawa: Array
    condition: Array
    factors: Array
    n: int = 0
    body_names: list[str] = field(default_factory=list)

    @classmethod
    def allocate(cls, steps: int, bodies: int) -> RunBuffers:
        # np.full writes every page now, so the loop never faults in fresh memory and the
        # process's resident size is flat while it runs (np.zeros would map pages lazily).
        def z(shape: int | tuple[int, ...], dtype: type = np.float64) -> NDArray[Any]:
            return np.full(shape, 0, dtype=dtype)

        return cls(
            t=z(steps), q=z((steps, 6)), qd=z((steps, 6)), qdot_cmd=z((steps, 6)),
            tool_p=z((steps, 3)), tool_quat=z((steps, 4)), target_p=z((steps, 3)), target_quat=z((steps, 4)),
            twist_cmd=z((steps, 6)), pos_error=z(steps), rot_error=z(steps), J=z((steps, 6, 6)),
            ok=np.ones(steps, dtype=bool), status=z(steps, dtype=np.int64), damping=z(steps), damping_dir=z((steps, 6)), alpha=np.ones(steps),
            iterations=z(steps, dtype=np.int64), solve_time_us=z(steps),
            body_p=z((steps, bodies, 3)), body_quat=z((steps, bodies, 4)),
            sigma=z((steps, 6)), yoshikawa=z(steps), condition=z(steps), factors=z((steps, 3)),
        )

    def arrays(self) -> dict[str, NDArray[Any]]:
        return {f.name: getattr(self, f.name) for f in dataclasses.fields(self) if isinstance(getattr(self, f.name), np.ndarray)}
