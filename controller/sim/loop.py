"""The control loop: a scenario in, filled RunBuffers out, in three parts: the set-up
(`setup.prepare`: everything that can be done once), the steps (here), and the after-run work
(`after_run.finish`: what can wait, in one vectorised pass).

Each step reads the state, forms the twist, solves, commands and steps the physics, and
records two rows. The step makes no array data: every array it touches is bound to a local
name before the first step (a view of MjData stays valid: MuJoCo never moves its arrays).
benchmarks/bench_step.py measures its cost.
"""

from __future__ import annotations

import math
import time
from typing import Any

import mujoco
import numpy as np

from ..errors import SolverFailure
from ..timing import step as path_step
from .after_run import Stepped, derive_measures, derive_path_deviation, finish
from .arm import STATE_COLUMNS
from .buffers import CONTROL_COLUMNS, RunBuffers, RunInfo
from .config import Scenario
from .control import ControlLaw
from .robot import Interface
from .setup import Setup, joint_limits, prepare, start_configuration

__all__ = ["derive_measures", "derive_path_deviation", "joint_limits", "run", "start_configuration", "steps"]


def run(scn: Scenario, solver: str | None = None, params: Any = None, *, stop_check: Any = None,
        on_rows: Any = None, rows_every: int = 0) -> tuple[RunInfo, RunBuffers]:
    """Simulate `scn` with `solver` (default: the scenario's) and `params` (its params
    dataclass; default: the scenario's for that solver). `stop_check()` returning a string
    stops the run early with that reason (used for Ctrl-C). `on_rows(buf, n)`, if given, is
    called after every `rows_every` steps, n = rows_every, 2 rows_every, ..., while the run
    goes (for live viewing): rows [0, n) of `buf.state` and `buf.control` are filled (and
    `buf.target_p`, `buf.target_quat` under clock timing); the solver's scalars and the derived
    quantities come after the run. It must only read them."""
    st = prepare(scn, solver, params)
    finish(st, steps(st, stop_check=stop_check, on_rows=on_rows, rows_every=rows_every))
    return st.info, st.buf


def steps(st: Setup, *, stop_check: Any = None, on_rows: Any = None, rows_every: int = 0) -> Stepped:
    """Run the control steps of `st` until the path's end (or a stop), writing rows into
    `st.buf` and the outcome into `st.info`."""
    scn, arm, buf, info, name = st.scenario, st.arm, st.buf, st.info, st.solver_name
    # a plan feasible at the scripted timing has s_dot = 1 and nothing fed forward: clock
    # timing's loop, step for step
    plan = st.plan if st.plan is not None and not st.plan.feasible_at_nominal else None
    ctl, dt = scn.controller, st.dt
    max_steps = len(buf.t) if plan is not None else len(st.path_p)
    # A step is recorded as two row copies: the arm's sensor block (q, qd, tool pose: MuJoCo
    # fills it) and `row`, where the law writes e and v, mj_jacSite writes J and the solver's
    # qdot and damping are copied. The solver's scalars go into Python lists (Stepped).
    m, d, site = arm.model, arm.data, arm.site
    sensors = arm.state
    q, p = sensors[slice(*STATE_COLUMNS["q"])], sensors[slice(*STATE_COLUMNS["tool_p"])]
    row = np.zeros(buf.control.shape[1])
    cols = CONTROL_COLUMNS
    J = row[slice(*cols["J"])].reshape(6, 6)
    Jp, Jr = J[:3], J[3:]
    qdot, damping_dir, ctrl = row[slice(*cols["qdot_cmd"])], row[slice(*cols["damping_dir"])], arm.ctrl
    law_out = row[cols["error"][0]:cols["twist_cmd"][1]]  # [e | v], adjacent in the row
    # The robot interface's imperfections ([robot]); None for the ideal one: then the loop is the plain one.
    robot = None if scn.robot.ideal else Interface(scn.robot, m, d, site, max_steps, st.substeps)
    noisy = robot is not None and robot.noisy
    # what the controller measures: with noise, the interface's q and the pose and J at it
    q_ctl, p_ctl, conj_ctl = (robot.q, robot.p, robot.quat_conj) if robot is not None and noisy else (q, p, arm.tool_quat_conj)
    law = ControlLaw(ctl.gain_position, ctl.gain_orientation, p_ctl, conj_ctl, out=law_out)
    # the per-step target rows as lists of views: indexing one makes no array data
    target_p, target_q, target_v = list(st.path_p), list(st.path_quat * [1.0, -1.0, -1.0, -1.0]), list(st.path_twist)
    state_rows, control_rows = buf.state, buf.control
    out = Stepped(0, [True] * max_steps, [0] * max_steps, [0.0] * max_steps, [1.0] * max_steps, [0] * max_steps)
    l_ok, l_status, l_damping, l_alpha, l_iter = out.ok, out.status, out.damping, out.alpha, out.iterations
    b_time = buf.solve_time_us
    solve, twist, law_v = st.solver.solve, law.twist, law.v
    step1, step2, mj_step, jac = mujoco.mj_step1, mujoco.mj_step2, mujoco.mj_step, mujoco.mj_jacSite
    norm, copyto, isfinite = mujoco.mju_norm, np.copyto, math.isfinite
    more = range(st.substeps - 1)
    # a solver whose damping never changes (base.Solver): its damping_dir in the row once
    damping_fixed = bool(getattr(st.solver, "damping_fixed", False))
    if damping_fixed:
        copyto(damping_dir, st.solver.result.damping_dir)  # type: ignore[attr-defined]
    clock = time.perf_counter
    # Path timing (controller/timing/law.py, step.py): u = s / dt, the reference's position on
    # the nominal grid, advances by s_dot per step; the planned joint velocity is the solver's
    # prior (every solver takes one: solvers/base.py), and the servo gets the lead that its
    # planned acceleration needs (ideal interface: the model's servo).
    lead: Any = None
    if plan is not None:
        servo = None if robot is not None else path_step.Servo(m, m.actuator_gainprm[:6, 0].copy(), m.dof_damping[:6].copy())
        pstep = path_step.PathStep(plan, st.limits.velocity, st.limits.acceleration, ctl.gain_position, dt, q=q_ctl,
                                   e=law.e, qdot=qdot, twist=law.twist_scaled, servo=servo, rows=st.rows,
                                   box=path_step.solver_box(st.limits, getattr(st.solver, "params", None)),
                                   solver_keeps_limits=bool(getattr(st.solver, "keeps_speed_and_acceleration", False)))
        reference, finish_step = pstep.reference, pstep.finish
        out.u, out.s_dot = pstep.u_log, pstep.sd_log
        lead = pstep.lead if servo is not None else None
    add = np.add
    done = False  # path timing: the path's end reached
    n = 0
    rows_at = rows_every if on_rows is not None and rows_every > 0 else -1  # -1: never
    try:
        for k in range(max_steps):
            # mj_step1 computes everything that depends on positions and velocities (the
            # sensors too); mj_step2 after the command finishes the same physics step.
            step1(m, d)
            if noisy:
                robot.measure(k, q, Jp, Jr)  # type: ignore[union-attr]  # noisy implies an interface
            else:
                jac(m, d, Jp, Jr, site)
            t0 = clock()
            try:
                if plan is None:
                    v = twist(target_p[k], target_q[k], target_v[k])
                    res = solve(J, v, q_ctl)
                    copyto(qdot, res.qdot)
                else:
                    prior = reference()  # the law's twist on the reference too, into law_v
                    res = solve(J, law_v, q_ctl, prior)
                    copyto(qdot, res.qdot)
                    done = finish_step(res.status, res.box_clear)  # guards qdot (the row's) in place
            except Exception as exc:  # any solver bug becomes a clean stop
                raise SolverFailure(f"step {k} (t = {k * dt:.3f} s): solver {name} raised {type(exc).__name__}: {exc}") from exc
            b_time[k] = clock() - t0  # [s] for now: a numpy store keeps no float object alive
            if not isfinite(norm(qdot)):  # NaN or inf anywhere
                raise SolverFailure(f"step {k} (t = {k * dt:.3f} s): solver {name} returned a non-finite command")
            if not damping_fixed:
                copyto(damping_dir, res.damping_dir)
            state_rows[k] = sensors
            control_rows[k] = row
            l_ok[k], l_status[k], l_alpha[k], l_iter[k] = res.ok, res.status, res.alpha, res.iterations
            if not damping_fixed:
                l_damping[k] = res.damping
            n = k + 1
            if n == rows_at:  # the one check a step pays for live viewing
                on_rows(buf, n)
                rows_at += rows_every
            if robot is None:
                if lead is None:
                    copyto(ctrl, qdot)
                else:  # path timing: the lead on top of the command; the actuators clamp it to
                    # the speed limits (their ctrlrange, Arm.set_velocity_limit)
                    add(qdot, lead, out=ctrl)
                step2(m, d)
                for _ in more:
                    mj_step(m, d)
            else:  # the command queued, the servo's reference moved toward it every physics step
                robot.command(k, qdot)
                robot.servo(ctrl)
                step2(m, d)
                for _ in more:
                    robot.servo(ctrl)
                    mj_step(m, d)
            if done:
                info.completed = True
                break
            if stop_check is not None and (reason := stop_check()):
                info.stop_reason = f"step {k} (t = {k * dt:.3f} s): {reason}"
                break
        else:
            if plan is None:
                info.completed = True
            else:
                s_at = float(pstep.u_log[n - 1]) * dt
                where = next((nm for nm, a, b in info.segments if a <= s_at < b), "the end")
                info.stop_reason = (f"path timing: the path's end not reached in {max_steps * dt:.2f} s (twice the planned "
                                    f"{plan.duration:.2f} s + 2 s): s = {s_at:.3f} of {st.trajectory.duration:.3f} s, in {where}")
    except SolverFailure as exc:
        info.stop_reason = str(exc)
    out.n = n
    if damping_fixed:
        out.damping[:n] = [float(st.solver.result.damping)] * n  # type: ignore[attr-defined]
    return out
