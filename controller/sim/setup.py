"""A run's set-up: everything its steps need, made once before the loop.

`prepare(scenario)` builds the arm (its scene, obstacles and collision margin), the limits
(the model's, tightened by the scenario's), the start pose (checked), the solver, the path's
samples at every nominal step, the path-timing plan when it is asked for, the buffers and the
run's information.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from .. import kinematics, solvers
from ..errors import ScenarioError
from ..rotations import Array, matrix_to_quat
from ..solvers.collision_limit import CollisionLimit
from ..timing import law as path_law
from ..trajectory import Trajectory
from .arm import Arm
from .buffers import RunBuffers, RunInfo
from .config import Scenario, Start


@dataclass
class Setup:
    """What the loop reads. `path_p` (M, 3) [m], `path_quat` (M, 4) [w, x, y, z] and
    `path_twist` (M, 6) [m/s; rad/s] are the path at the M nominal steps `times` (M,) [s];
    `plan` is path timing's (None under clock timing); `buf` holds `plan.max_steps` or M rows."""

    scenario: Scenario
    solver_name: str
    arm: Arm
    limits: solvers.JointLimits
    solver: solvers.Solver
    dt: float
    substeps: int
    trajectory: Trajectory
    times: Array
    path_p: Array
    path_quat: Array
    path_twist: Array
    plan: path_law.Plan | None
    buf: RunBuffers
    info: RunInfo
    q0: Array  # (6,) [rad] the start configuration
    rows: CollisionLimit | None = None  # the solver's collision rows (avoidance on), their `active` count per step


def joint_limits(scn: Scenario, arm: Arm) -> solvers.JointLimits:
    """The model's limits, tightened by the scenario's."""
    lim = scn.limits
    lo = np.maximum(arm.lower, lim.position_lower) if lim.position_lower else arm.lower.copy()
    hi = np.minimum(arm.upper, lim.position_upper) if lim.position_upper else arm.upper.copy()
    vel = np.minimum(arm.velocity_limit, lim.velocity) if lim.velocity else arm.velocity_limit.copy()
    acc = np.asarray(lim.acceleration, float) if lim.acceleration is not None else None
    return solvers.JointLimits(lo, hi, vel, acc)


def branch_text(b: kinematics.Branch) -> str:
    """A branch as a scenario file writes it: `shoulder left, elbow up, wrist noflip`."""
    return f"shoulder {b.shoulder}, elbow {b.elbow}, wrist {b.wrist}"


def start_q(start: Start, arm: kinematics.ArmParams = kinematics.UR5) -> np.ndarray | None:
    """The start's joint angles (6,) [rad]: its `q`, or the closed-form IK of its tool pose on
    its branch, for `arm` (its DH table; None when the pose is out of reach there)."""
    if start.q is not None:
        return np.asarray(start.q, float)
    if start.position is None or start.rotation is None or start.branch is None:
        return None
    T = np.eye(4)
    T[:3, :3] = np.asarray(start.rotation)
    T[:3, 3] = start.position
    return kinematics.ik(T, start.branch, q_ref=np.zeros(6), arm=arm)


def start_configuration(scn: Scenario, limits: solvers.JointLimits,
                        arm: kinematics.ArmParams = kinematics.UR5) -> np.ndarray:
    """Joint angles (6,) [rad] at the start of `arm` (its DH table), checked against the limits (the loader checked
    them already, with line numbers, for a scenario it read: scenario.start_check)."""
    s = scn.start
    if s.q is None and (s.position is None or s.rotation is None or s.branch is None):
        raise ScenarioError("needs joint angles or a tool pose", file=scn.path, field="start",
                            expected="start.q = [6 angles] or start.position = [x, y, z] with rpy or quat")
    field = "start.q" if s.q is not None else "start.position"
    q0 = start_q(s, arm)
    if q0 is None:
        assert s.position is not None and s.branch is not None
        raise ScenarioError("is not reachable by the arm on the chosen branch", file=scn.path, field=field,
                            value=list(s.position), has_value=True,
                            expected=f"a tool pose within the {arm.label}'s reach (about {arm.reach_m:g} m from the shoulder) on the branch "
                                     f"{branch_text(s.branch)}")
    bad = np.flatnonzero((q0 < limits.lower) | (q0 > limits.upper))
    if bad.size:
        i = int(bad[0])
        raise ScenarioError(f"joint {i + 1} starts outside its limits", file=scn.path, field=f"{field}[{i}]" if s.q else field,
                            value=float(q0[i]), has_value=True, expected=f"[{limits.lower[i]:.4f}, {limits.upper[i]:.4f}] rad")
    return q0


def prepare(scn: Scenario, solver: str | None = None, params: Any = None) -> Setup:
    """The set-up of a run of `scn` with `solver` (default: the scenario's) and `params` (its
    params dataclass; default: the scenario's for that solver)."""
    col = scn.collision  # avoidance lists pairs out to d_i, further at low rates (arm.scene_model)
    arm = Arm(scn.scene, obstacles=scn.obstacles, margin=col.detection_distance if col.on else 0.0,
              step=1.0 / scn.controller.control_rate_hz, band=col.detection_distance - col.safety_distance)
    limits = joint_limits(scn, arm)
    arm.set_velocity_limit(limits.velocity)  # the scenario's speed limits are the actuators' too
    q0 = start_configuration(scn, limits, arm.kin)
    name = solver or scn.controller.solver
    if params is None:
        params = scn.controller.params if name == scn.controller.solver else solvers.default_params(name)
    ctl = scn.controller
    dt = 1.0 / ctl.control_rate_hz
    solver_obj = solvers.make(name, params, solvers.Context(limits, dt))
    rows = None
    if scn.collision.on:  # the QP adds the rows; a closed-form solver slows what breaks them
        rows = CollisionLimit(arm.model, arm.data, scn.collision, step=dt)
        solver_obj.add_limit(rows)

    arm.reset(q0)
    traj = Trajectory(scn.segments, arm.p.copy(), arm.R.copy())
    steps = int(round(traj.duration / dt)) + 1
    times = np.arange(steps, dtype=np.float64) * dt  # exact: the step counts are far below 2**53
    target = traj.sample(times)
    target_quat = matrix_to_quat(target.R)
    target_twist = np.concatenate([target.v, target.w], axis=1)
    plan = (path_law.plan(traj, q0, limits.velocity, limits.acceleration, dt, target, target_quat, limits.lower,
                          limits.upper, arm=arm.kin, gain=ctl.gain_position) if ctl.timing == "path" else None)
    max_steps = plan.max_steps if plan is not None else steps
    buf = RunBuffers.allocate(max_steps)
    buf.t[:] = np.arange(max_steps, dtype=np.float64) * dt
    buf.target_p[:steps] = target.p
    buf.target_quat[:steps] = target_quat
    info = RunInfo(
        scenario=scn.name, scenario_path=scn.path, description=scn.description, solver=name,
        params=solvers.params_dict(params),
        gains={"position": ctl.gain_position, "orientation": ctl.gain_orientation},
        control_rate_hz=ctl.control_rate_hz, joint_lower=limits.lower.tolist(),
        joint_upper=limits.upper.tolist(), velocity_limit=limits.velocity.tolist(),
        timing=ctl.timing, nominal_duration_s=traj.duration,
        acceleration_limit=None if limits.acceleration is None else limits.acceleration.tolist(),
        segments=[(f"segments[{i}] ({type(seg).__name__.lower()})", float(a), float(b))
                  for i, (seg, a, b) in enumerate(zip(scn.segments, traj.starts[:-1], traj.starts[1:]))],
        obstacles=[o.as_dict() for o in scn.obstacles], robot={} if scn.robot.ideal else scn.robot.as_dict(),
        checks={**scn.checks.as_dict(), "safety_distance": scn.collision.safety_distance},
        unplanned=[] if plan is None else [{"s_from": a, "s_to": b, "reason": why} for a, b, why in plan.unplanned],
        arm=arm.kin.name,
    )
    return Setup(scn, name, arm, limits, solver_obj, dt, ctl.substeps, traj, times, target.p, target_quat, target_twist,
                 plan, buf, info, q0, rows)
