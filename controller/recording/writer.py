"""Writing one run to a `.rrd` file: `Recorder.begin` before the run, `finish` after.

Everything per step is sent columnar once, after the run, on one timeline, `sim_time`, as
Arrow record batches of many entities' columns that Rerun splits into one chunk per entity
(`arrow.Batch`: one batch for the time series at every step, one for the 3D view, one for the
static data of the run). The run itself is stored as it is: its buffers (`buffers_batch`,
`__run/buffers`) and its RunInfo (`info_json` in the `run` properties), which `rrc inspect`
reads; the series are a view of them. What does not depend on the run (the geometry, the
styles) is made into chunks once per process (`scene`); the blueprint is made per file
(`run_layout`: the views it uses, the time selection on its first event, the camera). The
per-step 3D quantities come vectorised from `derived`. The properties also hold the schema
version, whether the run completed and why it stopped, and the run's own summary; a last
property (`end`) marks a file written to the end. The functions that turn a run into batches
(`series_batches`, `world_batch`, `events_batch`, `paths`) are also what the overlays of
`compare` and `sweep` write with. Layout: docs/recording-format.md.
"""

from __future__ import annotations

import dataclasses
import json
import os
import threading
import uuid
from pathlib import Path
from typing import Any

import numpy as np

from .. import files
from ..analysis.manipulability import events as singularity_events
from ..analysis.manipulability import thresholds
from ..errors import RecordingError
from ..kinematics import arm_named
from ..rotations import Array
from ..sim.buffers import RunBuffers, RunInfo
from . import arrow, collisions, scene
from . import live as live_rows
from .derived import (
    active_limits,
    block_svd,
    body_poses,
    branches,
    events,
    factor_ratio,
    near_contacts,
    path_offsets,
    quat_xyzw,
    weakest_twist,
    world_steps,
)
from .reader import BUFFERS, stored_fields
from .schema import (
    DEVIATION_COLOR,
    DEVIATION_MAGNIFICATION,
    DEVIATION_MAX_LENGTH,
    ELLIPSOID_SCALE,
    JOINT_AXIS_LENGTH,
    ROT_ELLIPSOID_SCALE,
    SCHEMA_VERSION,
    SERIES,
    TARGET_COLOR,
    TOOL_COLOR,
    WEAKEST_ANGULAR_SCALE,
    WEAKEST_LINEAR_SCALE,
    Series,
)
from .world import motion, robot_poses

# Seconds shown either side of the first singular stretch by the time selection a file opens with.
SELECTION_MARGIN = 0.25
EYE_ELEVATION_DEG = 50.0  # the 3D view's camera above the path's centre: high enough that the arm, level with the path, does not hide it


def write(path: str | Path, info: RunInfo, buf: RunBuffers, summary: dict[str, Any]) -> Path:
    """Write the run (complete or not: `info.completed`, `info.stop_reason`) to `path`,
    atomically: a file under the final name is always whole. The same as
    `Recorder.begin(path, background=False).finish(info, buf, summary)`."""
    return Recorder.begin(path, background=False).finish(info, buf, summary)


class Recorder:
    """A recording written in two halves around the run, so that its fixed cost overlaps with it.

    `begin(path)`, before the run, starts a background thread that opens the stream to a
    temporary file beside `path`, and sends everything that does not depend on the run (the
    static geometry, the glyph and series styles), as chunks built once per process; Rerun
    encodes and writes them on its own threads while the run goes. `finish(info, buf, summary)`,
    after the run, waits for that thread, sends the per-step columns, the properties, events,
    blueprint and end marker, closes the file and renames it to `path`. `abort()` discards it
    (no file is left). With `background=False` the first half runs in `begin`.

    With `live` (an `arrow.Live`), a second stream of the same recording goes to that viewer:
    `live_hook` gives sim.run the hook that sends it the run's rows as they come
    (`live.Progress`), and `finish` sends it the rest of the file's chunks. The file is the
    same with or without a viewer.
    """

    def __init__(self, path: str | Path, live: Any = None, arm: str = "ur5") -> None:
        self.path = Path(path)
        self.arm = arm  # the arm whose geometry the recording draws (kinematics.ARMS name)
        self.tmp = files.partial_name(self.path)
        self.live = live
        self.progress: live_rows.Progress | None = None
        self._stream: arrow.Stream | None = None
        self._live_stream: arrow.Stream | None = None
        self._error: BaseException | None = None
        self._thread: threading.Thread | None = None

    @classmethod
    def begin(cls, path: str | Path, *, background: bool = True, live: Any = None, arm: str = "ur5") -> Recorder:
        r = cls(path, live, arm)
        if background:
            r._thread = threading.Thread(target=r._open, name="rrc-recording-begin", daemon=True)
            r._thread.start()
        else:
            r._open()
        return r

    def _open(self) -> None:
        try:
            static = scene.static_chunks(self.arm)
            rid = uuid.uuid4()
            self._stream = arrow.Stream(self.tmp, recording_id=rid)
            self._stream.send(static)
            if self.live is not None:
                self._live_stream = live_rows.open_stream(self.live, rid, self.arm)
        except BaseException as exc:
            self._error = exc

    def live_hook(self, rate_hz: float, clock_timing: bool) -> dict[str, Any]:
        """sim.run's keyword arguments that stream the run's rows to the live viewer while it
        goes (`on_rows`, `rows_every`); none without a viewer. rate_hz: the control rate [Hz];
        clock_timing: the target of each step is known during the run."""
        if self.live is None:
            return {}
        self.progress = live_rows.Progress(rate_hz, clock_timing, arm=self.arm)
        return {"on_rows": self._on_rows, "rows_every": self.progress.every}

    def _on_rows(self, buf: RunBuffers, n: int) -> None:
        assert self.progress is not None
        if self.progress.stream is None:
            self.progress.stream = self._live_stream  # None while the viewer's stream is being opened
        self.progress(buf, n)

    def _join(self) -> None:
        if self._thread is not None:
            self._thread.join()
            self._thread = None

    def finish(self, info: RunInfo, buf: RunBuffers, summary: dict[str, Any]) -> Path:
        """Write the run to the file begun, and rename it to `path`; returns `path`."""
        try:
            self._join()
            if self._error is not None or self._stream is None:
                raise RecordingError(f"{self.path}: could not start the recording: {self._error}") from self._error
            out = self._stream
            live = self._live_stream
            skip: frozenset[str] = frozenset()
            if live is not None:  # the viewer gets the rows it has not had yet, then every other chunk
                if self.progress is None:
                    self.progress = live_rows.Progress(info.control_rate_hz, info.timing == "clock", arm=info.arm)
                self.progress.stream = live
                self.progress.finish(buf)
                skip = self.progress.entities

            def send(*batches: arrow.Batch) -> None:
                for b in batches:
                    chunks = b.chunks()
                    out.send(chunks)
                    if live is not None:
                        live.send([c for c in chunks if c.entity_path.lstrip("/") not in skip])

            extra = extras(info, buf)
            # The series first: Rerun encodes them on its own threads while the 3D data, then
            # the properties, are made (measured faster than sending everything at the end).
            send(*series_batches(info, buf, extra))
            static = arrow.Batch(None, 1)
            paths(static, buf)
            deviation_path(static, buf, info.control_rate_hz)
            send(*world_batch(buf, info.control_rate_hz, static, info.arm), static)
            props = arrow.Batch(None, 1)
            props.add_values("__properties/run", **properties(info, summary))
            send(props, buffers_batch(buf))
            name = f"{info.scenario} / {info.solver}" + ("" if info.completed else " (incomplete)")
            near = near_contacts(info, buf)
            ev = events_batch(info, buf, "events", summary.get("warnings", ()), near=near)
            marks = collisions.marks(info, buf, near)
            layout = run_layout(info, buf, extra, near)
            for stream in (out, live) if live is not None else (out,):
                stream.name(name)
                if ev is not None:
                    stream.send_batches(ev)
                for step, entity, archetypes in marks:
                    stream.log_at(step, info.control_rate_hz, entity, *archetypes)
                stream.blueprint(scene.blueprint(layout), active=stream is live)
            out.flush()  # everything else is written before the end marker
            end = arrow.Batch(None, 1)
            end.add_values("__properties/end", steps=buf.n, series=len(SERIES))
            send(end)
            out.flush()
            out.close()
            self._stream = None
            if live is not None:
                live.close()
                self._live_stream = None
            _rename(self.tmp, self.path)
        finally:
            self.abort()
        return self.path

    def abort(self) -> None:
        """Discard the recording (if `finish` has not renamed it): close the stream, remove the file."""
        self._join()
        for stream in (self._stream, self._live_stream):
            if stream is not None:
                try:
                    stream.close()
                except Exception:
                    pass
        self._stream = self._live_stream = None
        if self.tmp.exists():
            self.tmp.unlink()


def _rename(tmp: Path, path: Path) -> None:
    """Give the finished file its name. An existing file of that name is removed first: renaming
    over it makes ext4 (auto_da_alloc) write the new file's data out before the rename returns,
    some milliseconds for a recording. A file under the final name is still always whole (never
    the partial one); between the two calls there is briefly none."""
    try:
        path.unlink()
    except (FileNotFoundError, IsADirectoryError, PermissionError):
        pass
    os.replace(tmp, path)


# ---------------------------------------------------------------- a run as batches


def extras(info: RunInfo, buf: RunBuffers) -> dict[str, Array]:
    """The series values that are not buffer columns, computed once per run."""
    n = buf.n
    ratio = factor_ratio(buf.factors[:n], info.arm)
    return {"active": active_limits(buf, info), "ratio": ratio, "log_ratio": np.log10(np.maximum(ratio, 1e-6)),
            "branch": branches(buf.q[:n], buf.factors[:n], info.arm)}


def recorded(info: RunInfo, series: list[Series] = SERIES) -> list[Series]:
    """The series a run records (a solver's threshold only if it has one)."""
    return [s for s in series if s.applies is None or s.applies(info)]


def series_batches(info: RunInfo, buf: RunBuffers, extra: dict[str, Array], prefix: str = "",
                   series: list[Series] | None = None) -> list[arrow.Batch]:
    """Every time series under `prefix`, every row of it at every control step (a plot then
    draws the run's values at any zoom, and nothing is filled in on reading): one record batch
    at the control rate, one of the constant lines at the first and last step."""
    n = buf.n
    if not n:
        return []
    rate = info.control_rate_hz
    ends = np.unique([0, n - 1])
    full = arrow.Batch(arrow.time_index(np.arange(n), rate), n)
    const = arrow.Batch(arrow.time_index(ends, rate), len(ends))
    for s in recorded(info, SERIES if series is None else series):
        if s.world:  # with the 3D view (world_batch)
            continue
        values = s.recorded(buf, info, extra)
        if s.constant:
            const.add(prefix + s.entity, "Scalars", "scalars", values[ends])
        else:
            full.add(prefix + s.entity, "Scalars", "scalars", values)
    return [full, const]


def buffers_batch(buf: RunBuffers) -> arrow.Batch:
    """The run's buffers as they are (`reader.stored_fields`, rows [0, n)), static at
    `__run/buffers`, one component per field (flat, in C order, of the field's own dtype; the
    shapes in `shapes_json`), as `rr.AnyValues(**fields)` logs them: `rrc inspect` reads these."""
    n = buf.n
    b = arrow.Batch(None, 1)
    shapes: dict[str, list[int]] = {}
    for name in stored_fields():
        a = np.ascontiguousarray(getattr(buf, name)[:n])
        shapes[name] = list(a.shape)
        b.add_array(BUFFERS, name, a.reshape(-1))
    b.add_values(BUFFERS, shapes_json=json.dumps({"n": n, "shapes": shapes}))
    return b


def deviation_path(static: arrow.Batch, buf: RunBuffers, rate_hz: float, entity: str = "world/tracking/deviation_x100",
                   color: tuple[int, int, int] = DEVIATION_COLOR) -> None:
    """The tool's offset from the nearest point of the path, magnified DEVIATION_MAGNIFICATION
    times (at most DEVIATION_MAX_LENGTH), drawn from that point along the whole path (a static
    strip at the 3D view's steps): 1 mm off the path shows as 10 cm."""
    n = buf.n
    if n < 2:
        return
    idx = world_steps(n, rate_hz)
    near = path_offsets(buf.tool_p[idx], buf.target_p[:n], idx)
    off = DEVIATION_MAGNIFICATION * (buf.tool_p[idx] - near)
    length = np.linalg.norm(off, axis=1, keepdims=True)
    off *= np.minimum(1.0, DEVIATION_MAX_LENGTH / np.maximum(length, 1e-300))  # a centimetre off: 25 cm, not 1 m
    static.add_strip(entity, near + off)
    for meta, arr in scene.path_style(color):
        static.add_component(entity, meta, arr)


def paths(static: arrow.Batch, buf: RunBuffers, tool: str = "world/tool_path", target: str | None = "world/target_path",
          tool_color: tuple[int, int, int] = TOOL_COLOR) -> None:
    """The whole tool path (and target path) as static line strips."""
    n = buf.n
    for entity, path, color in ((target, buf.target_p, TARGET_COLOR), (tool, buf.tool_p, tool_color)):
        if entity is None:
            continue
        static.add_strip(entity, path[:n])
        for meta, arr in scene.path_style(color):
            static.add_component(entity, meta, arr)


def world_batch(buf: RunBuffers, rate_hz: float, static: arrow.Batch | None = None, arm: str = "ur5") -> list[arrow.Batch]:
    """The run's 3D data at the `world_steps`, as one record batch of every entity's columns
    (the static geometry and glyph styles are in `scene`), with the series recorded at those
    steps (`Series.world`: J[:3]'s singular values, the ellipsoid's axes). The body poses and
    joint axes are computed here from the recorded joint angles (`body_poses`)."""
    n = buf.n
    if not n:
        return []
    idx = world_steps(n, rate_hz)
    m = len(idx)
    b = arrow.Batch(arrow.time_index(idx, rate_hz), m)
    poses = body_poses(buf.q[idx], arm)
    robot_poses(b, static, poses, "world/robot")
    p = motion(b, buf, idx)
    # The translational and rotational blocks of J in one pass: rows [0, m) and [m, 2m).
    J = buf.J[idx]
    sv2, U2 = block_svd(np.concatenate([J[:, :3, :], J[:, 3:, :]]))
    quats = quat_xyzw(U2)
    b.add("manipulability/translational_sigma", "Scalars", "scalars", sv2[:m])  # J[:3]'s, as the ellipsoid's axes
    for entity, rows, scale in (("world/manipulability/ellipsoid", slice(0, m), ELLIPSOID_SCALE),
                                ("world/manipulability/rotational_ellipsoid", slice(m, 2 * m), ROT_ELLIPSOID_SCALE)):
        b.add(entity, "Ellipsoids3D", "centers", p)
        b.add(entity, "Ellipsoids3D", "half_sizes", np.maximum(sv2[rows] * scale, 1e-4))
        b.add(entity, "Ellipsoids3D", "quaternions", quats[rows])
    # The weakest twist of the full J, scaled by its singular value.
    # Its unit direction u_6, bounded (WEAKEST_LENGTH): the direction does not vanish with sigma_6.
    _, u6 = weakest_twist(J, buf.sigma[idx, 5])
    b.add("world/manipulability/weakest_linear", "Arrows3D", "origins", p)
    b.add("world/manipulability/weakest_linear", "Arrows3D", "vectors", u6[:, :3] * WEAKEST_LINEAR_SCALE)
    b.add("world/manipulability/weakest_angular", "Arrows3D", "origins", p)
    b.add("world/manipulability/weakest_angular", "Arrows3D", "vectors", u6[:, 3:] * WEAKEST_ANGULAR_SCALE)
    # Joint axes: wrist_1 (4) and wrist_3 (6), which line up at the wrist singularity, and the
    # joint whose factor is under its threshold (5 for the wrist, 3 for the elbow; zero length
    # otherwise), through their anchors.
    fac = np.abs(buf.factors[idx])
    th = thresholds(arm_named(arm))
    wrist, elbow = fac[:, 1] < th["wrist"], fac[:, 0] < th["elbow"]
    single = np.where(wrist, 4, 2)
    on = (wrist | elbow).astype(float)[:, None]
    rows_ = np.arange(m)
    anchors = np.stack([poses.anchor[:, 3], poses.anchor[:, 5], poses.anchor[rows_, single]], axis=1)
    axes = np.stack([poses.axis[:, 3], poses.axis[:, 5], poses.axis[rows_, single] * on], axis=1)
    L = JOINT_AXIS_LENGTH
    b.add("world/singularity/joint_axes", "Arrows3D", "origins", (anchors - L * axes).reshape(-1, 3), per_row=3)
    b.add("world/singularity/joint_axes", "Arrows3D", "vectors", (2 * L * axes).reshape(-1, 3), per_row=3)
    return [b]


def ghost_batch(buf: RunBuffers, rate_hz: float, base: str, arm: str = "ur5", sigma_entity: str | None = None) -> list[arrow.Batch]:
    """An overlay's view of one run: its body transforms under `base` at the `world_steps` (of `arm`'s bodies),
    and with `sigma_entity` J[:3]'s singular values there (as `world_batch` computes them)."""
    n = buf.n
    if not n:
        return []
    idx = world_steps(n, rate_hz)
    b = arrow.Batch(arrow.time_index(idx, rate_hz), len(idx))
    robot_poses(b, None, body_poses(buf.q[idx], arm), base)
    if sigma_entity is not None:
        J = buf.J[idx]
        sv2, _ = block_svd(np.concatenate([J[:, :3, :], J[:, 3:, :]]))
        b.add(sigma_entity, "Scalars", "scalars", sv2[: len(idx)])
    return [b]


def events_batch(info: RunInfo, buf: RunBuffers, entity: str, warnings: Any = (), label: str = "",
                 near: Any = None) -> arrow.Batch | None:
    """`derived.events` as TextLog rows at `entity` (each text prefixed with `[label]`)."""
    rows = events(info, buf, list(warnings or ()), near_contacts(info, buf) if near is None else near)
    if not rows:
        return None
    b = arrow.Batch(arrow.time_index(np.array([r.step for r in rows]), info.control_rate_hz), len(rows))
    pre = f"[{label}] " if label else ""
    b.add_text(entity, [pre + r.text for r in rows], [r.level for r in rows])
    return b


def used_entities(info: RunInfo, buf: RunBuffers, extra: dict[str, Array] | None = None) -> frozenset[str]:
    """The series entities that say something for this run: a solver's threshold only if it
    has one, damping only if it damped, alpha only if it scaled, iterations only if it iterated."""
    n = buf.n
    unused = set()
    if not np.any(buf.damping[:n]):
        unused |= {"solver/damping", "solver/damping_dir"}
    if np.all(buf.alpha[:n] == 1.0):
        unused.add("solver/alpha")
    if not np.any(buf.iterations[:n]):
        unused.add("solver/iterations")
    return frozenset(s.entity for s in recorded(info) if s.entity not in unused)


def side_eye(buf: RunBuffers) -> tuple[tuple[float, float, float], tuple[float, float, float]]:
    """A camera (eye position, look target) [m] that sees the target path from its side: on the
    horizontal normal to the path's main direction, on the side away from the robot's base,
    raised EYE_ELEVATION_DEG, far enough back that the path and the arm above it fit."""
    n = buf.n
    p = buf.target_p[:n] if n else np.zeros((1, 3))
    centre = 0.5 * (p.min(axis=0) + p.max(axis=0))
    d = p - centre
    _, _, vt = np.linalg.svd(d if len(d) > 1 else np.eye(3), full_matrices=False)
    main = vt[0]
    side = np.array([-main[1], main[0], 0.0])
    if np.linalg.norm(side) < 1e-6:  # a vertical path: look along x
        side = np.array([1.0, 0.0, 0.0])
    side /= np.linalg.norm(side)
    if np.dot(side, centre[:2].tolist() + [0.0]) < 0:  # from the far side of the base, facing the arm
        side = -side
    extent = float(np.ptp(p, axis=0).max()) if n else 0.0
    dist = max(0.8, 1.3 * extent + 0.5)
    look = centre * np.array([0.8, 0.8, 0.9])  # a little toward the base, so the arm above the path is in view
    up = np.radians(EYE_ELEVATION_DEG)
    eye = look + dist * (np.cos(up) * side + np.array([0.0, 0.0, np.sin(up)]))
    return tuple(float(x) for x in eye), tuple(float(x) for x in look)  # type: ignore[return-value]


def first_event(info: RunInfo, buf: RunBuffers, near: Any = None) -> float | None:
    """The time [s] of the first singularity entered or the first near contact or contact; None
    for a run that has none."""
    n = buf.n
    times = [e.t_enter for e in singularity_events(buf.t[:n], buf.factors[:n])]
    times += [nc.t_closest for nc in (near_contacts(info, buf) if near is None else near)]
    times += [float(c["t_enter"]) for c in info.collisions]
    return min(times) if times else None


def selection(info: RunInfo, buf: RunBuffers, near: Any = None) -> tuple[float, float] | None:
    """The time selection a file opens with [s]: from SELECTION_MARGIN before the first event
    (`first_event`) to the end of its singular stretch (or the margin after), within the run;
    None for a run without one."""
    n = buf.n
    t0 = first_event(info, buf, near)
    if t0 is None or not n:
        return None
    end = float(buf.t[n - 1])
    t1 = t0 + SELECTION_MARGIN
    for e in singularity_events(buf.t[:n], buf.factors[:n]):
        if e.t_enter == t0:
            t1 = (e.t_exit if e.t_exit is not None else end) + SELECTION_MARGIN
    return max(0.0, t0 - SELECTION_MARGIN), min(end, t1)


def run_layout(info: RunInfo, buf: RunBuffers, extra: dict[str, Array], near: Any = None) -> scene.Layout:
    """The blueprint's options for one run's file."""
    return scene.Layout(used=used_entities(info, buf, extra), selection=selection(info, buf, near), eye=side_eye(buf))


def properties(info: RunInfo, summary: dict[str, Any]) -> dict[str, Any]:
    """The `run` recording property (logged static at `__properties/run`, as
    `rec.send_property("run", rr.AnyValues(**values))` would)."""
    return dict(
        schema_version=SCHEMA_VERSION,
        scenario=info.scenario, scenario_path=info.scenario_path, description=info.description,
        solver=info.solver, params_json=json.dumps(info.params, sort_keys=True),
        gains_json=json.dumps(info.gains, sort_keys=True), control_rate_hz=float(info.control_rate_hz),
        joint_lower=[float(x) for x in info.joint_lower], joint_upper=[float(x) for x in info.joint_upper],
        velocity_limit=[float(x) for x in info.velocity_limit],
        completed=bool(info.completed), stop_reason=info.stop_reason or "none", steps=int(summary["steps"]),
        summary_json=json.dumps(summary, sort_keys=True),
        timing_json=json.dumps({"timing": info.timing, "nominal_duration_s": info.nominal_duration_s,
                                "acceleration_limit": info.acceleration_limit, "segments": info.segments}),
        obstacles_json=json.dumps(info.obstacles), collisions_json=json.dumps(info.collisions),
        robot_json=json.dumps(info.robot), arm=info.arm,
        info_json=json.dumps(dataclasses.asdict(info)),
    )
