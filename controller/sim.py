"""The control loop: a scenario in, filled RunBuffers out.

Everything that can be done once is done before the loop: the targets of every step are
sampled from the trajectory in one vectorised call, the solver is built and warmed, and the
buffers are allocated. Each step then reads the state, forms the twist, solves, commands and
steps the physics, and writes one row; what can wait (the error norms) is computed after the
loop in one vectorised pass. Every array the step touches is bound to a local name before the
loop, so that the step allocates no array data (only the target rows' views, a few hundred
bytes); benchmarks/bench_step.py measures its cost.
"""

from __future__ import annotations

import math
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
    q0: np.ndarray | None
    if s.q is not None:
        q0 = np.asarray(s.q, float)
        field = "start.q"
    else:
        if s.position is None or s.rotation is None or s.branch is None:
            raise ScenarioError("needs joint angles or a tool pose", file=scn.path, field="start",
                                expected="start.q = [6 angles] or start.position = [x, y, z] with rpy or quat")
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
    times = np.arange(steps, dtype=np.float64) * dt  # exact: the step counts are far below 2**53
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
    # The loop body touches only these names: arrays and views made once, here (a view of
    # MjData stays valid: MuJoCo never moves its arrays), so that a step allocates nothing.
    q, qd, p, R, J = arm.q, arm.qd, arm.p, arm.R_flat, arm.J
    bodies = slice(int(arm.body_ids[0]), int(arm.body_ids[-1]) + 1)  # consecutive ids: a view, not a copy
    body_xpos, body_xquat = arm.data.xpos[bodies], arm.data.xquat[bodies]
    target_p = target.p
    # The law's e per step (the error norms are taken after the loop); np.full touches every
    # page now, as RunBuffers.allocate does, so memory stays flat during the run.
    error = np.full((steps, 6), 0.0)
    zero6 = np.zeros(6)  # x . 0 is 0 when every x_i is finite and NaN otherwise: one call
    b_q, b_qd, b_qdot, b_tool_p, b_tool_quat, b_twist = buf.q, buf.qd, buf.qdot_cmd, buf.tool_p, buf.tool_quat, buf.twist_cmd
    b_J, b_ok, b_status, b_damping, b_alpha, b_iter = buf.J, buf.ok, buf.status, buf.damping, buf.alpha, buf.iterations
    b_damping_dir = buf.damping_dir
    b_time, b_body_p, b_body_quat = buf.solve_time_us, buf.body_p, buf.body_quat
    tool_quat, e = law.quat, law.e
    solve, twist, sense, act = solver_obj.solve, law.twist, arm.sense, arm.act
    clock = time.perf_counter
    n = 0
    try:
        for k in range(steps):
            sense()
            t0 = clock()
            v = twist(p, R, target_p[k], target_quat[k], target_twist[k])
            try:
                res = solve(J, v, q)
            except Exception as exc:  # any solver bug becomes a clean stop
                raise SolverFailure(f"step {k} (t = {times[k]:.3f} s): solver {name} raised {type(exc).__name__}: {exc}") from exc
            qdot = res.qdot
            elapsed = clock() - t0
            if not math.isfinite(qdot.dot(zero6)):
                raise SolverFailure(f"step {k} (t = {times[k]:.3f} s): solver {name} returned a non-finite command")
            # One row of the buffers.
            b_q[k] = q
            b_qd[k] = qd
            b_qdot[k] = qdot
            b_tool_p[k] = p
            b_tool_quat[k] = tool_quat
            b_twist[k] = v
            error[k] = e
            b_J[k] = J
            b_ok[k] = res.ok
            b_status[k] = res.status
            b_damping[k] = res.damping
            b_damping_dir[k] = res.damping_dir
            b_alpha[k] = res.alpha
            b_iter[k] = res.iterations
            b_time[k] = elapsed
            b_body_p[k] = body_xpos
            b_body_quat[k] = body_xquat
            n = k + 1
            act(qdot, substeps)
            if not (math.isfinite(q.dot(zero6)) and math.isfinite(qd.dot(zero6))):
                raise SolverFailure(f"step {k} (t = {times[k]:.3f} s): the simulation diverged (non-finite state)")
            if stop_check is not None and (reason := stop_check()):
                info.stop_reason = f"step {k} (t = {times[k]:.3f} s): {reason}"
                break
        else:
            info.completed = True
    except SolverFailure as exc:
        info.stop_reason = str(exc)
    buf.n = n
    b_time[:n] *= 1e6  # [s] -> [us]
    # |e_p|, |e_r| summed in the order x, y, z; float_power squares with pow(), as the
    # per-step code (`x ** 2` of a float64 scalar) did, where np.square can differ by an ulp.
    e2 = np.float_power(error[:n], 2.0)
    buf.pos_error[:n] = np.sqrt(e2[:, 0] + e2[:, 1] + e2[:, 2])
    buf.rot_error[:n] = np.sqrt(e2[:, 3] + e2[:, 4] + e2[:, 5])
    manipulability.derive(buf)
    return info, buf
