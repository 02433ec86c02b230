"""The simulated UR arm: MjModel/MjData, joint and site ids, limits, tool pose and Jacobian,
and which arm the model is (its DH table, kinematics.ARMS)."""

from __future__ import annotations

import copy
from functools import lru_cache
from pathlib import Path

import mujoco
import numpy as np

from ..kinematics import UR5, ArmParams, arm_named
from ..rotations import Array
from ..solvers.collision_limit import listing_extension
from .collision import OBSTACLE_RGBA, Obstacle, obstacle_name
from .layout import JOINT_NAMES, STATE_COLUMNS, STATE_SIZE, TOOL_SITE


@lru_cache(maxsize=4)
def compiled_model(path: str) -> mujoco.MjModel:
    """The model compiled from its XML once per process, shared: each Arm takes a copy (far
    cheaper than compiling), so that what one run changes in its model never reaches another;
    readers that change nothing (the recording's body poses) use it as it is."""
    return mujoco.MjModel.from_xml_path(path)


def scene_model(path: str, obstacles: tuple[Obstacle, ...], margin: float = 0.0, step: float = 0.0,
                band: float = 0.0) -> mujoco.MjModel:
    """The scene at `path` with `obstacles` added to the world and, with `margin` > 0 [m], every
    colliding geom given gap = margin / 2 (a pair's gap is the sum of its geoms'): MuJoCo's
    collision detection then lists every pair within `margin` as a contact, inactive (a contact
    is active, with a force, only within the pair's margin, still 0). Set at compile time, as
    MuJoCo bounds each body's geoms with their gaps then. With a control period `step` [s] and
    `band` = d_i - d_s [m] (the damper's band), each moving geom's gap grows by
    max(0, v_g step - band), v_g its speed bound (solvers/collision_limit.py `listing_extension`): a pair that is not listed at
    one step (further than margin plus that) cannot come within d_s by the next; 0 where
    v_g step <= band (the UR5 at 500 Hz: v_g <= 11.6 m/s, 23 mm per step against 40).
    Compiled once per process and arguments; the plain scene without either."""
    if not obstacles and margin == 0.0:
        return compiled_model(path)
    extra = (0.0,) * compiled_model(path).ngeom
    if margin > 0.0 and step > 0.0:
        extra = tuple(listing_extension(compiled_model(path), step, band).tolist())
    return _compiled(path, obstacles, margin, extra)


@lru_cache(maxsize=8)
def _compiled(path: str, obstacles: tuple[Obstacle, ...], margin: float, extra: tuple[float, ...]) -> mujoco.MjModel:
    spec = mujoco.MjSpec.from_file(path)
    if margin > 0.0:  # the scene's geoms, in its model's order (`extra` is by that order), before the obstacles
        for i, g in enumerate(spec.geoms):
            if g.contype or g.conaffinity:
                g.gap = 0.5 * margin + extra[i]
    types = {"box": mujoco.mjtGeom.mjGEOM_BOX, "sphere": mujoco.mjtGeom.mjGEOM_SPHERE, "capsule": mujoco.mjtGeom.mjGEOM_CAPSULE}
    for i, ob in enumerate(obstacles):  # fixed: no extension
        size = list(ob.size) + [0.0] * (3 - len(ob.size))
        spec.worldbody.add_geom(name=obstacle_name(i, ob), type=types[ob.kind], size=size, pos=list(ob.pos),
                                quat=list(ob.quat), rgba=list(OBSTACLE_RGBA), contype=1, conaffinity=1,
                                gap=0.5 * margin)
    return spec.compile()


ARM_TEXT = "rrc_arm"  # <custom><text>: the model's arm, a kinematics.ARMS name (the UR5 without one)
ACCELERATION_NUMERIC = "rrc_acceleration"  # <custom><numeric>: its default acceleration limits [rad/s^2]


def model_arm(m: mujoco.MjModel) -> ArmParams:
    """The arm a model is, from its `rrc_arm` custom text (models/make_models.py writes it);
    the UR5 for a model without one (models/ur5/ur5.xml)."""
    i = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_TEXT, ARM_TEXT)
    if i < 0:
        return UR5
    a = int(m.text_adr[i])
    return arm_named(bytes(m.text_data[a:a + int(m.text_size[i]) - 1]).decode())


def model_acceleration(m: mujoco.MjModel) -> tuple[float, ...] | None:
    """The model's default joint acceleration limits (6,) [rad/s^2] from its `rrc_acceleration`
    custom numeric, None when it has none (the UR5's are sim.config.UR5_ACCELERATION)."""
    i = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_NUMERIC, ACCELERATION_NUMERIC)
    if i < 0:
        return None
    a = int(m.numeric_adr[i])
    return tuple(float(x) for x in m.numeric_data[a:a + int(m.numeric_size[i])])


def scene_arm(scene: str | Path) -> ArmParams:
    """The arm of the scene file `scene` (compiled once per process)."""
    return model_arm(compiled_model(str(scene)))


class Arm:
    """One MuJoCo instance of a UR arm's scene; `kin` is the arm's DH table (kinematics.ArmParams).

    The model's first six qpos/qvel entries are the arm's joints in JOINT_NAMES order and its
    actuators are velocity servos (ctrl in [rad/s]) named like the joints. `p` (3,) and `R`
    (3, 3) (tool to world) are views into MjData, valid after the kinematics. `state` (23,) is
    the model's sensor block (STATE_COLUMNS): q (6), qd (6), tool position (3), tool orientation
    (4), the world's orientation in the tool frame (4), its conjugate; MuJoCo fills it with the
    kinematics (mj_step1, mj_forward). `tool_quat_conj` is a view of its last four entries.
    """

    def __init__(self, scene: str | Path, obstacles: tuple[Obstacle, ...] = (), margin: float = 0.0, step: float = 0.0,
                 band: float = 0.0) -> None:
        # scene: the model's MJCF file (the scenario says which)
        # obstacles: collision.Obstacle, fixed geoms added to the world; margin [m]: collision
        # pairs within it listed as (inactive) contacts, for collision avoidance, further by what
        # a geom can travel in one control period `step` [s] beyond the damper's `band` [m]
        # (scene_model)
        self.model = copy.copy(scene_model(str(scene), obstacles, margin, step, band))
        self.data = mujoco.MjData(self.model)
        m = self.model
        jids = [m.joint(n).id for n in JOINT_NAMES]
        if [int(m.jnt_qposadr[j]) for j in jids] != list(range(6)) or [int(m.jnt_dofadr[j]) for j in jids] != list(range(6)):
            raise ValueError("the model's arm joints must be its first six qpos and dofs, in UR order")
        if [m.actuator(n).id for n in JOINT_NAMES] != list(range(6)):
            raise ValueError("the model's actuators must be the six joint velocity servos, in UR order")
        self.site = m.site(TOOL_SITE).id
        self.kin = model_arm(m)  # its DH table
        self.lower = m.jnt_range[jids, 0].copy()
        self.upper = m.jnt_range[jids, 1].copy()
        self.velocity_limit = m.actuator_ctrlrange[:6, 1].copy()
        self.ctrl = self.data.ctrl[:6]
        self.p = self.data.site_xpos[self.site]
        self.R = self.data.site_xmat[self.site].reshape(3, 3)
        self._check_sensors()
        self.state = self.data.sensordata[:STATE_SIZE]
        self.tool_quat_conj = self.state[slice(*STATE_COLUMNS["tool_quat_conj"])]

    def _check_sensors(self) -> None:
        m = self.model
        S = mujoco.mjtSensor
        want = ([(S.mjSENS_JOINTPOS, mujoco.mjtObj.mjOBJ_JOINT, m.joint(n).id) for n in JOINT_NAMES]
                + [(S.mjSENS_JOINTVEL, mujoco.mjtObj.mjOBJ_JOINT, m.joint(n).id) for n in JOINT_NAMES]
                + [(S.mjSENS_FRAMEPOS, mujoco.mjtObj.mjOBJ_SITE, self.site), (S.mjSENS_FRAMEQUAT, mujoco.mjtObj.mjOBJ_SITE, self.site),
                   (S.mjSENS_FRAMEQUAT, mujoco.mjtObj.mjOBJ_BODY, 0)])
        ref = [(-1, -1)] * 14 + [(int(mujoco.mjtObj.mjOBJ_SITE), self.site)]
        got = [(int(m.sensor_type[i]), int(m.sensor_objtype[i]), int(m.sensor_objid[i])) for i in range(min(m.nsensor, len(want)))]
        got_ref = [(int(m.sensor_reftype[i]) if m.sensor_refid[i] >= 0 else -1, int(m.sensor_refid[i])) for i in range(len(got))]
        if (got != [(int(t), int(o), int(i)) for t, o, i in want] or got_ref != ref
                or int(m.sensor_adr[len(want) - 1]) + 4 != STATE_SIZE):
            raise ValueError("the model's first sensors must be jointpos and jointvel of the six arm joints (UR order), "
                             "framepos and framequat of site tool0, and framequat of the world body relative to tool0")
        if np.any(m.sensor_noise[: len(want)] != 0):
            raise ValueError("the arm's state sensors must have no noise")

    def set_velocity_limit(self, velocity: Array) -> None:
        """Make the servos enforce joint speed limits velocity (6,) [rad/s]: their ctrlrange
        becomes [-velocity, velocity], so a command beyond it is clamped by the actuator."""
        v = np.asarray(velocity, float)
        if v.shape != (6,) or not np.all(v > 0):
            raise ValueError("velocity limits must be 6 positive numbers [rad/s]")
        self.model.actuator_ctrlrange[:6, 0] = -v
        self.model.actuator_ctrlrange[:6, 1] = v
        self.model.actuator_ctrllimited[:6] = 1  # whatever the scene said: the clamp is what the loop relies on
        self.velocity_limit = v.copy()

    def reset(self, q: Array) -> None:
        """Place the arm at rest at q (6,) [rad] and compute its kinematics."""
        mujoco.mj_resetData(self.model, self.data)
        self.data.qpos[:6] = q
        self.data.ctrl[:6] = 0.0
        mujoco.mj_forward(self.model, self.data)
