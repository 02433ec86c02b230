"""A run's after-run work: what the steps left for one vectorised pass.

The solver's per-step scalars into their arrays, the error norms, s and s_dot (and, in path
timing, the reference at each step's s), MuJoCo's divergence warnings, the distance to the
path, the measures of J, the clearance and contacts.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from ..analysis import deviation, manipulability
from ..kinematics import UR5, ArmParams, branch_of
from ..timing import jointpath
from ..timing import law as path_law
from . import collision, verdicts
from .buffers import RunBuffers
from .setup import Setup

BAD_STATE_WARNINGS = (mujoco.mjtWarning.mjWARN_BADQPOS, mujoco.mjtWarning.mjWARN_BADQVEL, mujoco.mjtWarning.mjWARN_BADQACC)


@dataclass
class Stepped:
    """What the steps produced besides the buffers' rows: the number of steps n, the solver's
    scalars per step (lists, cheaper per step than numpy scalar writes) and, in path timing,
    u = s / dt and s_dot per step (lists of at least n)."""

    n: int
    ok: list[bool]
    status: list[int]
    damping: list[float]
    alpha: list[float]
    iterations: list[int]
    u: list[float] | None = None
    s_dot: list[float] | None = None


def finish(st: Setup, done: Stepped) -> None:
    """Complete `st.buf` (rows [0, n)) and `st.info` after the steps."""
    buf, info, n = st.buf, st.info, done.n
    # MuJoCo resets the state when it meets a NaN or huge position, velocity or acceleration,
    # and counts a warning: then the run's later steps are not the physics the commands asked for.
    bad = [(w, st.arm.data.warning[w].number) for w in BAD_STATE_WARNINGS if st.arm.data.warning[w].number]
    if bad:
        info.completed = False
        info.stop_reason = (info.stop_reason + "; " if info.stop_reason else "") + (
            "the simulation diverged: MuJoCo reset the state (" + ", ".join(f"{w.name} x {c}" for w, c in bad) + ")")
    buf.n = n
    buf.ok[:n] = done.ok[:n]
    buf.status[:n] = done.status[:n]
    buf.damping[:n] = done.damping[:n]
    buf.alpha[:n] = done.alpha[:n]
    buf.iterations[:n] = done.iterations[:n]
    buf.solve_time_us[:n] *= 1e6  # [s] -> [us]
    # |e_p|, |e_r| summed in the order x, y, z; float_power squares with pow(), as the
    # per-step code (`x ** 2` of a float64 scalar) did, where np.square can differ by an ulp.
    e2 = np.float_power(buf.error[:n], 2.0)
    buf.pos_error[:n] = np.sqrt(e2[:, 0] + e2[:, 1] + e2[:, 2])
    buf.rot_error[:n] = np.sqrt(e2[:, 3] + e2[:, 4] + e2[:, 5])
    if st.plan is None or done.u is None or done.s_dot is None:
        buf.s[:n] = st.times[:n]
        buf.s_dot[:n] = 1.0
    else:
        u_k = np.asarray(done.u[:n], float)
        buf.s[:n] = u_k * st.dt
        buf.s_dot[:n] = done.s_dot[:n]
        rows = st.plan.reference(u_k)
        buf.target_p[:n] = rows[:, slice(*path_law.COLUMNS["p"])]
        qt = rows[:, slice(*path_law.COLUMNS["quat_conj"])] * [1.0, -1.0, -1.0, -1.0]
        buf.target_quat[:n] = qt / np.linalg.norm(qt, axis=1, keepdims=True)
    derive_path_deviation(buf, st.path_p, st.path_quat)
    derive_measures(buf, st.arm.kin)
    dist = collision.Distances(st.arm.model)
    clearance, per_pair = dist.sweep(buf.q[:n])
    labels = [collision.pair_label(st.arm.model, a, b) for a, b in dist.pairs]
    buf.clearance[:n] = clearance
    info.collisions = [c.as_dict() for c in collision.contacts(buf.t[:n], per_pair, labels)]
    info.near_contacts = verdicts.near_contacts(buf.t[:n], clearance, per_pair, labels,
                                                st.scenario.collision.safety_distance
                                                - st.scenario.checks.clearance_tolerance)
    info.branch_departures = _branch_changes(st, buf)


def _branch_changes(st: Setup, buf: RunBuffers) -> list[dict[str, object]]:
    """sim/verdicts.branch_changes against the joint path at each step's s: the plan's in path
    timing where it planned one; otherwise (clock timing, or a plan feasible at the scripted
    timing, which keeps no joint path) the joint path is made only when the arm's labels
    changed at all."""
    n = buf.n
    if n < 2:
        return []
    q = buf.q[:n]
    kin = st.arm.kin
    held = verdicts.branch_signs(q, kin)
    first = held[np.argmax(held != 0.0, axis=0), np.arange(3)]
    if not np.any((held != 0.0) & (held != first)):
        return []  # the arm kept every label it had: nothing to compare
    s = buf.s[:n]
    if st.plan is not None and not st.plan.feasible_at_nominal:
        rows = st.plan.reference(s / st.dt)
        q_path = rows[:, slice(*path_law.COLUMNS["q"])].copy()
        fed = np.asarray(st.plan.feed)[np.minimum((s / st.dt).astype(int), len(st.plan.feed) - 1)] > 0.0
        q_path[~fed] = np.nan
    else:
        path = jointpath.joint_path(st.trajectory, st.q0, branch_of(st.q0, kin), st.dt, kin, st.limits.lower,
                                    st.limits.upper)
        q_path = np.column_stack([np.interp(s, path.s, path.q[:, j]) for j in range(6)])
        q_path[np.interp(s, path.s, path.valid.astype(float)) < 1.0] = np.nan
    return verdicts.branch_changes(buf.t[:n], q, q_path, kin)


def derive_path_deviation(buf: RunBuffers, path_p: np.ndarray, path_quat: np.ndarray) -> None:
    """buf.path_error and path_rot_error from the tool's poses and the path's samples
    (positions (M, 3), orientations (M, 4))."""
    n = buf.n
    if n:
        buf.path_error[:n] = deviation.position_deviation(buf.tool_p[:n], path_p)
        buf.path_rot_error[:n] = deviation.rotation_deviation(buf.tool_quat[:n], path_quat)


def derive_measures(buf: RunBuffers, arm: ArmParams = UR5) -> None:
    """Fill the buffers' measures of J (singular values, Yoshikawa's measure, condition number)
    and singularity factors (of `arm`) for rows [0, n), in one vectorised pass after the run."""
    n = buf.n
    m = manipulability.measures(buf.J[:n])
    buf.sigma[:n] = m.sigma
    buf.yoshikawa[:n] = m.yoshikawa
    buf.condition[:n] = m.condition
    buf.factors[:n] = manipulability.factors(buf.q[:n], arm)
