"""Rerun data as Arrow record batches: the columns of many entities sent in one call.

`rec.send_columns` takes one entity per call and pays a fixed Python cost per call
(descriptor lookups, conversions, partitioning), whatever the number of rows, and `rec.log`
of an archetype about as much; a recording has some forty entities (the figures:
benchmarks/bench_recording.py). A `Batch` instead collects
the columns of every entity that shares the same index columns (all the time series at the
control rate, all the 3D data at the view rate, all the static data), as Arrow arrays built
straight from numpy, and Rerun splits the one record batch into one chunk per entity
(`Chunk.from_record_batch`). The columns carry the metadata Rerun itself writes
(`rerun:entity_path`, archetype, component, component type), so the file holds the same
chunks `send_columns` and `log` would have written.

The Arrow type and descriptor of each kind of component are taken once from Rerun's own
archetype classes (`_templates`), so they follow the SDK rather than being spelled out here.
The rest of Rerun's API that rrc uses is here too: the streams to a file and to a live viewer
(`Stream`, `Live`), and reading a file's chunks back. With
`scene.py` (archetypes and the blueprint), the only module that a Rerun upgrade touches.
"""

from __future__ import annotations

import uuid
from collections.abc import Sequence
from functools import lru_cache
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
from numpy.typing import NDArray

from ..rotations import Array

# (archetype, field) -> component as `rr.<archetype>.columns(<field>=...)` builds it.
_SAMPLES: dict[str, dict[str, Any]] = {
    "Scalars": {"scalars": np.zeros((1, 2))},
    "Transform3D": {"translation": np.zeros((1, 3)), "quaternion": np.array([[0.0, 0.0, 0.0, 1.0]])},
    "Points3D": {"positions": np.zeros((1, 3))},
    "Arrows3D": {"origins": np.zeros((1, 3)), "vectors": np.zeros((1, 3))},
    "Ellipsoids3D": {"centers": np.zeros((1, 3)), "half_sizes": np.ones((1, 3)),
                     "quaternions": np.array([[0.0, 0.0, 0.0, 1.0]])},
    "LineStrips3D": {"strips": [np.zeros((2, 3))]},
    "TextLog": {"text": ["x"], "level": ["INFO"]},
}


def packed(colors: Any) -> NDArray[np.uint32]:
    """Colours [(r, g, b[, a]), ...] as packed 0xRRGGBBAA uint32 (Rerun's fast path)."""
    c = np.asarray(colors, dtype=np.uint32).reshape(-1, np.shape(colors)[-1])
    if c.shape[1] == 3:
        c = np.column_stack([c, np.full(len(c), 255, dtype=np.uint32)])
    # uint32 << int stays uint32 at run time (NEP 50); numpy's stubs say signed.
    return (c[:, 0] << 24) | (c[:, 1] << 16) | (c[:, 2] << 8) | c[:, 3]  # type: ignore[return-value]


Component = tuple[dict[bytes, bytes], pa.Array]  # (field metadata without the entity path, list array)


@lru_cache(maxsize=1)
def _templates() -> dict[tuple[str, str], tuple[dict[bytes, bytes], pa.DataType]]:
    """(archetype, field) -> (field metadata without the entity path, Arrow list type)."""
    import rerun as rr

    out = {}
    for arch, fields in _SAMPLES.items():
        for col in getattr(rr, arch).columns(**fields):
            d = col.component_descriptor()
            meta = {b"rerun:kind": b"data", b"rerun:archetype": str(d.archetype).encode(),
                    b"rerun:component": str(d.component).encode(), b"rerun:component_type": str(d.component_type).encode()}
            out[(arch, str(d.component).split(":", 1)[1])] = (meta, col.as_arrow_array().type)
    return out


@lru_cache(maxsize=64)
def _offsets(rows: int, per_row: int) -> pa.Array:
    return pa.array(np.arange(0, rows * per_row + 1, per_row, dtype=np.int32))


def components(*archetypes: Any) -> list[Component]:
    """The components of archetype instances as one row each (what `rec.log(entity, *archetypes)`
    writes), to add to a static Batch; worth caching for archetypes that do not change."""
    out = []
    for a in archetypes:
        for b in a.as_component_batches():
            d = b.component_descriptor()
            meta = {b"rerun:kind": b"data", b"rerun:component": str(d.component).encode()}
            if d.archetype:
                meta[b"rerun:archetype"] = str(d.archetype).encode()
            if d.component_type:
                meta[b"rerun:component_type"] = str(d.component_type).encode()
            values = b.as_arrow_array()
            out.append((meta, pa.ListArray.from_arrays(pa.array([0, len(values)], type=pa.int32()), values)))
    return out


class Batch:
    """Component columns of several entities on the same rows; `chunks` splits them into one
    Rerun chunk per entity.

    `index` are (name, array) time columns (int64 sequences, timedelta64[ns] durations), or
    None for static data (one row per entity)."""

    def __init__(self, index: list[tuple[str, np.ndarray]] | None, rows: int) -> None:
        self.rows = rows
        self.index = None if index is None else [name for name, _ in index]
        self.fields: list[pa.Field] = []
        self.arrays: list[pa.Array] = []
        self.entities: set[str] = set()
        for name, values in index or []:
            arr = pa.array(values)
            self.fields.append(pa.field(name, arr.type, metadata={b"rerun:kind": b"index", b"rerun:index_name": name.encode()}))
            self.arrays.append(arr)

    def add_component(self, entity: str, meta: dict[bytes, bytes], arr: pa.Array) -> None:
        """One column: `arr` a list array with one row per batch row."""
        name = f"/{entity}:{meta[b'rerun:component'].decode()}"
        self.fields.append(pa.field(name, arr.type, metadata={**meta, b"rerun:entity_path": f"/{entity}".encode()}))
        self.arrays.append(arr)
        self.entities.add(entity)

    def add(self, entity: str, archetype: str, field: str, values: Array, per_row: int = 1) -> None:
        """values (rows * per_row, k): per_row instances of the component in every row
        (Scalars: (rows, k), k scalars per row, per_row ignored)."""
        meta, typ = _templates()[(archetype, field)]
        inner = typ.value_type
        if archetype == "Scalars":
            values = np.ascontiguousarray(values, dtype=np.float64)
            arr = pa.ListArray.from_arrays(_offsets(len(values), values.shape[1]), pa.array(values.reshape(-1)))
        else:
            v = np.ascontiguousarray(values, dtype=np.float32)
            flat = pa.array(v.reshape(-1), type=inner.value_type)
            arr = pa.ListArray.from_arrays(_offsets(self.rows, per_row), pa.FixedSizeListArray.from_arrays(flat, type=inner))
        self.add_component(entity, meta, arr.cast(typ) if arr.type != typ else arr)

    def add_strip(self, entity: str, points: Array) -> None:
        """LineStrips3D:strips of one static row holding one strip through points (m, 3)."""
        meta, typ = _templates()[("LineStrips3D", "strips")]
        strip_type = typ.value_type  # LineStrip3D: list<fixed_size_list<float32, 3>>
        v = np.ascontiguousarray(points, dtype=np.float32).reshape(-1)
        pts = pa.FixedSizeListArray.from_arrays(pa.array(v, type=pa.float32()), type=strip_type.value_type)
        strip = pa.ListArray.from_arrays(pa.array([0, len(pts)], type=pa.int32()), pts, type=strip_type)
        self.add_component(entity, meta, pa.ListArray.from_arrays(pa.array([0, 1], type=pa.int32()), strip, type=typ))

    def add_segments(self, entity: str, ends: Array) -> None:
        """LineStrips3D:strips, one strip of two points per row: ends (rows, 2, 3)."""
        meta, typ = _templates()[("LineStrips3D", "strips")]
        strip_type = typ.value_type
        v = np.ascontiguousarray(ends, dtype=np.float32).reshape(-1)
        pts = pa.FixedSizeListArray.from_arrays(pa.array(v, type=pa.float32()), type=strip_type.value_type)
        strips = pa.ListArray.from_arrays(_offsets(self.rows, 2), pts, type=strip_type)
        self.add_component(entity, meta, pa.ListArray.from_arrays(_offsets(self.rows, 1), strips, type=typ))

    def add_text(self, entity: str, texts: Sequence[str], levels: Sequence[str]) -> None:
        """TextLog rows: one text and level per row."""
        for field, values in (("text", texts), ("level", levels)):
            meta, typ = _templates()[("TextLog", field)]
            arr = pa.ListArray.from_arrays(_offsets(self.rows, 1), pa.array(list(values), type=typ.value_type))
            self.add_component(entity, meta, arr)

    def add_archetype(self, entity: str, *archetypes: Any) -> None:
        """Static archetype instances (as for `rec.log(entity, *archetypes, static=True)`)."""
        for meta, arr in components(*archetypes):
            self.add_component(entity, meta, arr)

    def add_values(self, entity: str, **values: Any) -> None:
        """Static plain values (as `rr.AnyValues(**values)` logs them): one list column each."""
        for name, v in values.items():
            self.add_component(entity, {b"rerun:kind": b"data", b"rerun:component": name.encode()},
                               pa.array([list(v) if isinstance(v, (list, tuple)) else [v]]))

    def add_array(self, entity: str, name: str, values: np.ndarray) -> None:
        """One static plain component of a flat array, of its own dtype (float64, int64, bool),
        as `rr.AnyValues(name=values)` logs it: one list row of all the values."""
        arr = pa.array(np.ascontiguousarray(values))
        self.add_component(entity, {b"rerun:kind": b"data", b"rerun:component": name.encode()},
                           pa.ListArray.from_arrays(pa.array([0, len(arr)], type=pa.int32()), arr))

    def record_batch(self) -> pa.RecordBatch:
        return pa.RecordBatch.from_arrays(self.arrays, schema=pa.schema(self.fields))

    def chunks(self) -> list[Any]:
        """The Rerun chunks (one per entity) of this batch; none if it has no columns."""
        from rerun.chunk import Chunk

        if not self.entities:
            return []
        return Chunk.from_record_batch(self.record_batch(), index=self.index)


def send_chunks(rec: Any, chunks: Sequence[Any]) -> None:
    """Log chunks (from `Batch.chunks`, possibly made once and reused) into `rec`."""
    if chunks:
        rec.send_chunks(list(chunks))


def time_index(steps: np.ndarray, rate_hz: float) -> list[tuple[str, np.ndarray]]:
    """The `sim_time` index column for control steps `steps`: t = k / rate as the simulator
    computes it, in nanoseconds as rr.TimeColumn(duration=...) stores seconds. One timeline:
    each timeline costs Rerun some 30 ns per row of every chunk (files up to version 6 also had
    `step`; `steps_of` gives k back)."""
    k = np.asarray(steps, dtype=np.int64)
    ns = (k * (1.0 / rate_hz) * 1e9).astype("timedelta64[ns]")
    return [("sim_time", ns)]


def time_columns(steps: Any, rate_hz: float) -> list[Any]:
    """`time_index` as Rerun's own TimeColumns (for `send_columns`)."""
    import rerun as rr

    k = np.asarray(steps, dtype=np.int64)
    return [rr.TimeColumn("sim_time", duration=k * (1.0 / rate_hz))]


def steps_of(sim_time_ns: Any, rate_hz: float) -> NDArray[Any]:
    """The control steps of `sim_time` values [ns] (`time_index`'s inverse: k / rate in ns,
    truncated, is within a nanosecond of k / rate)."""
    return np.rint(np.asarray(sim_time_ns, dtype=np.float64) * (rate_hz * 1e-9)).astype(np.int64)


# ---------------------------------------------------------------- streams: the rest of Rerun's API rrc uses


DEFAULT_VIEWER_URL = "rerun+http://127.0.0.1:9876/proxy"  # where `rerun` (and rr.spawn) listens by default


class Live:
    """A viewer at `url` that a recording is also streamed to (Rerun's `--connect` / `--url`
    conventions; the CLI starts the viewer itself: cli/viewer.py)."""

    def __init__(self, url: str = DEFAULT_VIEWER_URL) -> None:
        self.url = url

    def sink(self) -> Any:
        import rerun as rr

        return rr.GrpcSink(self.url)


class Stream:
    """A recording stream to a file or to a live viewer (`Live`): chunks in, blueprint and name
    at the end, closed. The one place that opens, feeds and closes Rerun streams. A file's and
    its viewer's streams share `recording_id`, so the viewer shows them as one recording."""

    def __init__(self, path: str | Path | None, live: Any = None, recording_id: Any = None) -> None:
        import rerun as rr

        from .schema import APPLICATION_ID

        # No start-time property: a chunk less (the name is sent at the end, `name`).
        self.rec = rr.RecordingStream(APPLICATION_ID, recording_id=recording_id or uuid.uuid4(), send_properties=False)
        if path is not None:
            self.rec.save(str(path))
        else:
            self.rec.set_sinks(live.sink())

    def send(self, chunks: Sequence[Any]) -> None:
        send_chunks(self.rec, chunks)

    def send_batches(self, *batches: Batch) -> None:
        for b in batches:
            send_chunks(self.rec, b.chunks())

    def log_at(self, step: int | None, rate_hz: float, entity: str, *archetypes: Any) -> None:
        """`rec.log` of archetypes at control step `step` on `sim_time` (None: static): for the
        few rows that are not columns (contact and near-contact highlights)."""
        if step is None:
            self.rec.log(entity, *archetypes, static=True)
            return
        self.rec.set_time("sim_time", duration=step / rate_hz)
        self.rec.log(entity, *archetypes)
        self.rec.reset_time()

    def name(self, name: str) -> None:
        self.rec.send_recording_name(name)

    def blueprint(self, blueprint: Any, active: bool = False) -> None:
        """Store `blueprint` (an `rrb.Blueprint`, `scene.blueprint`) as the default blueprint
        (and, `active`, the one a viewer shows now)."""
        self.rec.send_blueprint(blueprint, make_active=active, make_default=True)

    def flush(self) -> None:
        self.rec.flush()

    def close(self) -> None:
        self.rec.disconnect()


def read_chunks(path: str | Path) -> tuple[bool, list[tuple[str, bool, pa.RecordBatch]]]:
    """Every data chunk of an .rrd file as (entity path without the leading /, static, record
    batch), and whether the file holds a blueprint. Rerun's errors pass through."""
    import warnings

    from rerun.chunk import RrdReader

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        reader = RrdReader(str(path))
        has_bp = bool(reader.blueprints())
        out = [(ch.entity_path.lstrip("/"), ch.is_static, ch.to_record_batch()) for ch in reader.store().stream()]
    return has_bp, out


def sim_time_ns(rb: pa.RecordBatch) -> NDArray[Any]:
    """A temporal chunk's `sim_time` column [ns]."""
    return rb.column("sim_time").cast(pa.int64()).to_numpy()
