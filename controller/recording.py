"""Writing a run to a Rerun `.rrd` file, and reading one back into RunInfo and RunBuffers.

Everything is sent columnar (`send_columns`) once, after the run, on two timelines: `step`
(the control step) and `sim_time`. The recording properties hold what was run and the run's
own summary; `read` rebuilds the buffers from the recorded series alone, so `metrics.summary`
of a read-back file gives the run's numbers. Entity paths are listed in README.md.
"""

from __future__ import annotations

import json
import os
import uuid
from dataclasses import asdict
from pathlib import Path
from typing import Any

import mujoco
import numpy as np

from .arm import JOINT_NAMES, Arm
from .buffers import RunBuffers, RunInfo
from .errors import RecordingError
from .manipulability import KINDS, events

SCHEMA_VERSION = 1
APPLICATION_ID = "rrc"
JOINT_LABELS = [n.removesuffix("_joint") for n in JOINT_NAMES]
JOINT_COLORS = [(230, 85, 13), (49, 130, 189), (49, 163, 84), (117, 107, 177), (214, 39, 40), (140, 86, 75)]
KIND_COLORS = {"elbow": (230, 85, 13), "wrist": (117, 107, 177), "shoulder": (49, 163, 84)}

# Series: entity path -> (buffer field, column index or None for the whole row, series names).
SERIES: dict[str, tuple[str, Any, list[str]]] = {
    "joints/position": ("q", None, [f"{n} [rad]" for n in JOINT_LABELS]),
    "joints/velocity": ("qd", None, [f"{n} [rad/s]" for n in JOINT_LABELS]),
    "joints/velocity_cmd": ("qdot_cmd", None, [f"{n} cmd [rad/s]" for n in JOINT_LABELS]),
    "tracking/position_error": ("pos_error", None, ["position error [m]"]),
    "tracking/orientation_error": ("rot_error", None, ["orientation error [rad]"]),
    "manipulability/yoshikawa": ("yoshikawa", None, ["Yoshikawa w [-]"]),
    "manipulability/sigma_min": ("sigma", -1, ["sigma_min [-]"]),
    "manipulability/condition": ("condition", None, ["condition number [-]"]),
    "manipulability/sigma": ("sigma", None, [f"sigma_{i + 1} [-]" for i in range(6)]),
    "singularity/factors": ("factors", None, ["elbow sin(theta3) [-]", "wrist sin(theta5) [-]", "shoulder [m]"]),
    "solver/damping": ("damping", None, ["lambda [-]"]),
    "solver/alpha": ("alpha", None, ["alpha [-]"]),
    "solver/status": ("status", None, ["status [code]"]),
    "solver/ok": ("ok", None, ["ok [0/1]"]),
    "solver/iterations": ("iterations", None, ["iterations [-]"]),
    "solver/time_us": ("solve_time_us", None, ["controller time [us]"]),
}


def write(path: str | Path, info: RunInfo, buf: RunBuffers, summary: dict[str, Any], arm: Arm | None = None) -> Path:
    """Write the run to `path`, atomically: a file under the final name is always complete."""
    import rerun as rr

    path = Path(path)
    tmp = path.with_name(f".{path.name}.{uuid.uuid4().hex[:8]}.partial")
    rec = rr.RecordingStream(APPLICATION_ID, recording_id=uuid.uuid4(), send_properties=True)
    try:
        rec.save(tmp, default_blueprint=blueprint())
        rec.send_recording_name(f"{info.scenario} / {info.solver}")
        _properties(rec, info, summary)
        n = buf.n
        steps = np.arange(n)
        times = [rr.TimeColumn("step", sequence=steps), rr.TimeColumn("sim_time", duration=buf.t[:n])]
        for entity, (fname, col, names) in SERIES.items():
            data = getattr(buf, fname)[:n]
            if col is not None:
                data = data[:, col]
            colors = JOINT_COLORS if len(names) == 6 else [KIND_COLORS[k] for k in KINDS] if entity == "singularity/factors" else None
            rec.log(entity, rr.SeriesLines(names=names, colors=colors), static=True)
            rec.send_columns(entity, indexes=times, columns=rr.Scalars.columns(scalars=data.astype(np.float64)))
        for i in range(6):
            rec.log(f"joints/limits/{JOINT_LABELS[i]}", rr.SeriesLines(names=[f"{JOINT_LABELS[i]} limits [rad]"] * 2, colors=[(150, 150, 150)] * 2), static=True)
            rec.send_columns(f"joints/limits/{JOINT_LABELS[i]}", indexes=times,
                             columns=rr.Scalars.columns(scalars=np.tile([info.joint_lower[i], info.joint_upper[i]], (n, 1))))
        rec.log("joints/velocity_limit", rr.SeriesLines(names=["+limit [rad/s]", "-limit [rad/s]"], colors=[(150, 150, 150)] * 2), static=True)
        vmax = float(np.max(info.velocity_limit))
        rec.send_columns("joints/velocity_limit", indexes=times, columns=rr.Scalars.columns(scalars=np.tile([vmax, -vmax], (n, 1))))
        _world(rec, buf, times, arm or Arm())
        for e in events(buf.t[:n], buf.factors[:n]):
            k = int(round(e.t_enter * info.control_rate_hz))
            rec.set_time("step", sequence=k)
            rec.set_time("sim_time", duration=e.t_enter)
            exit_ = f"{e.t_exit:.3f} s" if e.t_exit is not None else "the end of the run"
            rec.log("singularity/events", rr.TextLog(f"{e.kind} singularity from {e.t_enter:.3f} s to {exit_}, min |factor| {e.min_value:.3g}",
                                                     level="WARN", color=KIND_COLORS[e.kind]))
        rec.flush()
        rec.disconnect()
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()
    return path


def _properties(rec: Any, info: RunInfo, summary: dict[str, Any]) -> None:
    import rerun as rr

    rec.send_property("run", rr.AnyValues(
        schema_version=SCHEMA_VERSION,
        scenario=info.scenario, scenario_path=info.scenario_path, description=info.description,
        solver=info.solver, params_json=json.dumps(info.params, sort_keys=True),
        gains_json=json.dumps(info.gains, sort_keys=True), control_rate_hz=info.control_rate_hz,
        joint_lower=info.joint_lower, joint_upper=info.joint_upper, velocity_limit=info.velocity_limit,
        completed=info.completed, stop_reason=info.stop_reason, steps=summary["steps"],
        summary_json=json.dumps(summary, sort_keys=True),
    ))


def _world(rec: Any, buf: RunBuffers, times: list[Any], arm: Arm) -> None:
    import rerun as rr

    n = buf.n
    rec.log("world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
    m = arm.model
    for b, name in zip(arm.body_ids, buf.body_names):
        base = f"world/robot/{name}"
        for g in np.flatnonzero(m.geom_bodyid == b):
            _geom(rec, f"{base}/geom_{g}", m, int(g))
        rec.send_columns(base, indexes=times, columns=rr.Transform3D.columns(
            translation=buf.body_p[:n, list(arm.body_ids).index(b)],
            quaternion=buf.body_quat[:n, list(arm.body_ids).index(b)][:, [1, 2, 3, 0]]))
    for g in np.flatnonzero(m.geom_bodyid == 0):
        _geom(rec, f"world/static/geom_{g}", m, int(g))
    rec.log("world/tool", rr.TransformAxes3D(0.1), static=True)
    rec.send_columns("world/tool", indexes=times, columns=rr.Transform3D.columns(
        translation=buf.tool_p[:n], quaternion=buf.tool_quat[:n][:, [1, 2, 3, 0]]))
    rec.log("world/target_path", rr.LineStrips3D([buf.target_p[:n]], colors=[(255, 170, 0)], radii=0.002), static=True)
    rec.log("world/tool_path", rr.LineStrips3D([buf.tool_p[:n]], colors=[(0, 160, 255)], radii=0.002), static=True)
    rec.send_columns("world/target", indexes=times, columns=rr.Points3D.columns(positions=buf.target_p[:n]))
    rec.log("world/target", rr.Points3D([[0.0, 0.0, 0.0]], colors=[(255, 170, 0)], radii=0.008), static=True)


def _geom(rec: Any, entity: str, m: Any, g: int) -> None:
    import rerun as rr

    kind = int(m.geom_type[g])
    size = m.geom_size[g]
    color = (np.clip(m.geom_rgba[g], 0, 1) * 255).astype(np.uint8)
    if color[3] == 0:
        return
    rec.log(entity, rr.Transform3D(translation=m.geom_pos[g], quaternion=m.geom_quat[g][[1, 2, 3, 0]]), static=True)
    G = mujoco.mjtGeom
    if kind == G.mjGEOM_CAPSULE:
        prim = rr.Capsules3D(lengths=[2 * size[1]], radii=[size[0]], translations=[[0, 0, -size[1]]], colors=[color])
    elif kind == G.mjGEOM_CYLINDER:
        prim = rr.Cylinders3D(lengths=[2 * size[1]], radii=[size[0]], colors=[color])
    elif kind == G.mjGEOM_SPHERE:
        prim = rr.Ellipsoids3D(half_sizes=[[size[0]] * 3], colors=[color], fill_mode="solid")
    elif kind == G.mjGEOM_ELLIPSOID:
        prim = rr.Ellipsoids3D(half_sizes=[size], colors=[color], fill_mode="solid")
    elif kind == G.mjGEOM_BOX:
        prim = rr.Boxes3D(half_sizes=[size], colors=[color], fill_mode="solid")
    elif kind == G.mjGEOM_PLANE:
        half = [size[0] or 2.0, size[1] or 2.0, 0.001]
        prim = rr.Boxes3D(half_sizes=[half], centers=[[0, 0, -0.001]], colors=[(200, 200, 200, 255)], fill_mode="solid")
    else:
        return
    rec.log(entity, prim, static=True)


def blueprint() -> Any:
    import rerun.blueprint as rrb

    def ts(name: str, *origins: str) -> Any:
        return rrb.TimeSeriesView(name=name, contents=[f"/{o}/**" for o in origins])

    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Spatial3DView(name="3D", origin="/world"),
            rrb.Tabs(
                rrb.Vertical(ts("Manipulability", "manipulability/yoshikawa", "manipulability/sigma_min"),
                             ts("Condition number", "manipulability/condition"), ts("Singularity factors", "singularity/factors"),
                             name="Manipulability"),
                rrb.Vertical(ts("Joint positions", "joints/position", "joints/limits"),
                             ts("Joint velocities", "joints/velocity", "joints/velocity_cmd", "joints/velocity_limit"), name="Joints"),
                rrb.Vertical(ts("Position error", "tracking/position_error"), ts("Orientation error", "tracking/orientation_error"),
                             name="Tracking"),
                rrb.Vertical(ts("Damping and alpha", "solver/damping", "solver/alpha"), ts("Controller time", "solver/time_us"),
                             rrb.TextLogView(name="Events", origin="/singularity/events"), name="Solver"),
            ),
            column_shares=[3, 2],
        ),
        rrb.TimePanel(timeline="sim_time"),
        collapse_panels=True,
    )


# ---------------------------------------------------------------- reading back


def read(path: str | Path) -> tuple[RunInfo, RunBuffers, dict[str, Any]]:
    """RunInfo, the RunBuffers rebuilt from the recorded series, and the run's own summary."""
    from rerun.chunk import RrdReader

    path = Path(path)
    if not path.is_file():
        raise RecordingError(f"{path}: no such file")
    try:
        store = RrdReader(str(path)).store()
        chunks = list(store.stream())
    except Exception as exc:
        raise RecordingError(f"{path}: not a readable Rerun recording ({type(exc).__name__}: {exc})") from None
    props: dict[str, Any] = {}
    series: dict[str, list[tuple[np.ndarray, np.ndarray]]] = {}
    for ch in chunks:
        rb = ch.to_record_batch()
        names = rb.schema.names
        ep = ch.entity_path.lstrip("/")
        if ep == "__properties/run":
            for nm in names:
                if nm != "rerun.controls.RowId":
                    vals = rb.column(nm).to_pylist()[0]
                    props[nm] = vals
        elif not ch.is_static and "Scalars:scalars" in names and ep in SERIES:
            steps = np.asarray(rb.column("step").to_pylist(), dtype=np.int64)
            vals = np.asarray(rb.column("Scalars:scalars").to_pylist(), dtype=np.float64)
            series.setdefault(ep, []).append((steps, vals))
    if "schema_version" not in props:
        raise RecordingError(f"{path}: not a recording written by rrc (no run properties)")
    version = int(_scalar(props["schema_version"]))
    if version != SCHEMA_VERSION:
        raise RecordingError(f"{path}: schema version {version}; this rrc reads version {SCHEMA_VERSION}")
    info = RunInfo(
        scenario=_scalar(props["scenario"]), scenario_path=_scalar(props["scenario_path"]),
        description=_scalar(props["description"]), solver=_scalar(props["solver"]),
        params=json.loads(_scalar(props["params_json"])), gains=json.loads(_scalar(props["gains_json"])),
        control_rate_hz=float(_scalar(props["control_rate_hz"])), joint_lower=list(props["joint_lower"]),
        joint_upper=list(props["joint_upper"]), velocity_limit=list(props["velocity_limit"]),
        completed=bool(_scalar(props["completed"])), stop_reason=_scalar(props["stop_reason"]),
    )
    n = int(_scalar(props["steps"]))
    buf = RunBuffers.allocate(n, 0)
    buf.n = n
    buf.t[:] = np.arange(n) * (1.0 / info.control_rate_hz)
    for entity, (fname, col, _) in SERIES.items():
        parts = series.get(entity)
        if not parts:
            raise RecordingError(f"{path}: series {entity} is missing (truncated file?)")
        steps = np.concatenate([p[0] for p in parts])
        vals = np.concatenate([p[1] for p in parts])
        if len(steps) != n or set(np.unique(steps)) != set(range(n)):
            raise RecordingError(f"{path}: series {entity} has {len(steps)} rows, expected {n} (truncated file?)")
        order = np.argsort(steps, kind="stable")
        vals = vals[order]
        target = getattr(buf, fname)
        if col is not None:
            target[:, col] = vals[:, 0]
        else:
            target[:] = vals.reshape(target.shape).astype(target.dtype)
    return info, buf, json.loads(_scalar(props["summary_json"]))


def _scalar(v: Any) -> Any:
    return v[0] if isinstance(v, list) and len(v) == 1 else v


def info_dict(info: RunInfo) -> dict[str, Any]:
    return asdict(info)
