"""The control loop: a scenario in, filled RunBuffers out.

Everything that can be done once is done before the loop: the targets of every step are
sampled from the trajectory in one vectorised call, the solver is built and warmed, and the
buffers are allocated. Each step then reads the state, forms the twist, solves, commands and
steps the physics, and writes one row.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from . import kinematics, manipulability, solvers
from .arm import Arm
from .buffers import RunBuffers, RunInfo
from .control import ControlLaw
from .errors import ScenarioError, SolverFailure
from .rotations import matrix_to_quat
from .scenario import Scenario
from .trajectory import Trajectory


def joint_limits(scn: Scenario, arm: Arm) -> solvers.JointLimits:
    """The model's limits, tightened by the scenario's."""
    lim = scn.limits
    lo = np.maximum(arm.lower, lim.position_lower) if lim.position_lower else arm.lower.copy()
    hi = np.minimum(arm.upper, lim.position_upper) if lim.position_upper else arm.upper.copy()
    vel = np.minimum(arm.velocity_limit, lim.velocity) if lim.velocity else arm.velocity_limit.copy()
    return solvers.JointLimits(lo, hi, vel)


def start_configuration(scn: Scenario, limits: solvers.JointLimits) -> np.ndarray:
    """Joint angles (6,) [rad] at the start, checked against the limits."""
    s = scn.start
    if s.q is not None:
        q0 = np.asarray(s.q, float)
        field = "start.q"
    else:
        T = np.eye(4)
        T[:3, :3] = np.asarray(s.rotation)
        T[:3, 3] = s.position
        q0 = kinematics.ik(T, s.branch, q_ref=np.zeros(6))
        field = "start.position"
        if q0 is None:
            raise ScenarioError("is not reachable by the arm on the chosen branch", file=scn.path, field=field,
                                value=list(s.position), has_value=True,
                                expected=f"a tool pose within reach (about 0.85 m from the shoulder) on branch {s.branch}")
    bad = np.flatnonzero((q0 < limits.lower) | (q0 > limits.upper))
    if bad.size:
        i = int(bad[0])
        raise ScenarioError(f"joint {i + 1} starts outside its limits", file=scn.path, field=f"{field}[{i}]" if s.q else field,
                            value=float(q0[i]), has_value=True, expected=f"[{limits.lower[i]:.4f}, {limits.upper[i]:.4f}] rad")
    return q0


def run(scn: Scenario, solver: str | None = None, params: Any = None, *, stop_check: Any = None) -> tuple[RunInfo, RunBuffers]:
    """Simulate `scn` with `solver` (default: the scenario's) and `params` (its params
    dataclass; default: the scenario's for that solver). `stop_check()` returning a string
    stops the run early with that reason (used for Ctrl-C)."""
    arm = Arm()
    limits = joint_limits(scn, arm)
    q0 = start_configuration(scn, limits)
    name = solver or scn.controller.solver
    if params is None:
        params = scn.controller.params if name == scn.controller.solver else solvers.default_params(name)
    ctl = scn.controller
    dt = 1.0 / ctl.control_rate_hz
    substeps = ctl.substeps
    solver_obj = solvers.make(name, params, solvers.Context(limits, dt))
    law = ControlLaw(ctl.gain_position, ctl.gain_orientation)

    arm.reset(q0)
    traj = Trajectory(scn.segments, arm.p.copy(), arm.R.copy())
    steps = int(round(traj.duration / dt)) + 1
    times = np.arange(steps) * dt
    target = traj.sample(times)
    target_quat = matrix_to_quat(target.R)
    target_twist = np.concatenate([target.v, target.w], axis=1)

    buf = RunBuffers.allocate(steps, len(arm.body_ids))
    buf.body_names = arm.body_names
    buf.t[:] = times
    buf.target_p[:] = target.p
    buf.target_quat[:] = target_quat
    info = RunInfo(
        scenario=scn.name, scenario_path=scn.path, description=scn.description, solver=name,
        params=solvers.params_dict(params),
        gains={"position": ctl.gain_position, "orientation": ctl.gain_orientation},
        control_rate_hz=ctl.control_rate_hz, joint_lower=limits.lower.tolist(),
        joint_upper=limits.upper.tolist(), velocity_limit=limits.velocity.tolist(),
    )
    data = arm.data
    body_ids = arm.body_ids
    J = arm.J
    clock = time.perf_counter
    try:
        for k in range(steps):
            arm.sense()
            t0 = clock()
            v = law.twist(arm.p, arm.R, target.p[k], target_quat[k], target_twist[k])
            try:
                res = solver_obj.solve(J, v, arm.q)
            except Exception as exc:  # any solver bug becomes a clean stop
                raise SolverFailure(f"step {k} (t = {times[k]:.3f} s): solver {name} raised {type(exc).__name__}: {exc}") from exc
            qdot = res.qdot
            elapsed = clock() - t0
            if not np.isfinite(qdot).all():
                raise SolverFailure(f"step {k} (t = {times[k]:.3f} s): solver {name} returned a non-finite command")
            # One row of the buffers.
            buf.q[k] = arm.q
            buf.qd[k] = arm.qd
            buf.qdot_cmd[k] = qdot
            buf.tool_p[k] = arm.p
            buf.tool_quat[k] = law.quat
            buf.twist_cmd[k] = v
            buf.pos_error[k] = np.sqrt(law.e[0] ** 2 + law.e[1] ** 2 + law.e[2] ** 2)
            buf.rot_error[k] = np.sqrt(law.e[3] ** 2 + law.e[4] ** 2 + law.e[5] ** 2)
            buf.J[k] = J
            buf.ok[k] = res.ok
            buf.status[k] = res.status
            buf.damping[k] = res.damping
            buf.alpha[k] = res.alpha
            buf.iterations[k] = res.iterations
            buf.solve_time_us[k] = elapsed * 1e6
            buf.body_p[k] = data.xpos[body_ids]
            buf.body_quat[k] = data.xquat[body_ids]
            buf.n = k + 1
            arm.act(qdot, substeps)
            if not np.isfinite(data.qpos[:6]).all() or not np.isfinite(data.qvel[:6]).all():
                raise SolverFailure(f"step {k} (t = {times[k]:.3f} s): the simulation diverged (non-finite state)")
            if stop_check is not None and (reason := stop_check()):
                info.stop_reason = f"step {k} (t = {times[k]:.3f} s): {reason}"
                break
        else:
            info.completed = True
    except SolverFailure as exc:
        info.stop_reason = str(exc)
    manipulability.derive(buf)
    return info, buf
