"""What a recording shows at the wrist singularity (schema version 8): the new entities and
series with their names and lengths, branch events against the branch of the recorded joint
angles, the weakest-direction arrows against numpy's SVD of J, the first blueprint tab;
compare and sweep files through `rerun rrd verify` and `rrc inspect`; older files refused."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from rerun.chunk import RrdReader

from controller import cli, kinematics, recording, scenario, sim
from controller.cli import commands
from controller.recording import derived, writer
from controller.studies import compare, sweep
from controller.summary import metrics

from .helpers import SCENE, chunk_steps

RERUN = Path(sys.executable).with_name("rerun")
# wrist_singularity with a 2 s line: theta5 passes 0 near t = 1.2 s; 1701 steps.
SHORT = {"segments.1.duration": "2.0", "segments.2.duration": "0.3"}


def _run(solver: str = "dls"):
    scn = scenario.load("wrist_singularity", dict(SHORT), solver=solver)
    info, buf = sim.run(scn, solver)
    return info, buf, metrics.summary(info, buf)


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    d = tmp_path_factory.mktemp("sing")
    out = {}
    for solver in ("dls", "dls-sigma", "qp"):
        info, buf, summ = _run(solver)
        out[solver] = (recording.write(d / f"{solver}.rrd", info, buf, summ), info, buf, summ)
    out["compare"] = d / "compare.rrd"
    out["labels"], _ = compare.compare([out[s][0] for s in ("dls", "dls-sigma", "qp")], out["compare"])
    out["sweep"] = d / "sweep.rrd"
    tasks = sweep.plan(["wrist_singularity"], ["dls"], [sweep.parse_grid("damping=0.02,0.1")], dict(SHORT), series=True,
                       baseline=False)
    results, interrupted = sweep.execute(tasks, jobs=1)
    assert not interrupted
    sweep.write_recording(out["sweep"], tasks, results)
    out["sweep_tasks"] = tasks
    return out


def _chunks(path: Path) -> dict[str, list]:
    got: dict[str, list] = {}
    for ch in RrdReader(str(path)).store().stream():
        got.setdefault(ch.entity_path.lstrip("/"), []).append((ch.is_static, ch.to_record_batch()))
    return got


def _temporal(chunks, entity: str, column: str):
    steps, vals = [], []
    for static, rb in chunks[entity]:
        if not static and column in rb.schema.names:
            steps += chunk_steps(rb)
            vals += rb.column(column).to_pylist()
    order = np.argsort(steps, kind="stable")
    return np.asarray(steps)[order], [vals[i] for i in order]


def _static(chunks, entity: str, column: str):
    return next(rb.column(column).to_pylist()[0] for static, rb in chunks[entity] if static and column in rb.schema.names)


def test_new_entities_and_series_names_and_lengths(files):
    for solver in ("dls", "dls-sigma"):
        path, info, buf, _ = files[solver]
        ch = _chunks(path)
        n = buf.n
        for entity in ("world/manipulability/weakest_linear", "world/manipulability/weakest_angular",
                       "world/singularity/joint_axes", "world/tracking/error", "legend"):
            assert entity in ch, entity
        expected = {
            "manipulability/log10_condition": ["log10 condition number [-]"],
            "manipulability/sigma_min": ["sigma_6 [-]"],
            "singularity/branch": ["shoulder: left +1, right -1", "elbow: up +1, down -1", "wrist: flip +1, noflip -1"],
            "singularity/factor_ratio": [f"{k} log10(|factor| / threshold) [-]" for k in ("elbow", "wrist", "shoulder")]
            + ["threshold (log10 1 = 0) [-]"],
            "joints/position_normalised": [f"{j} [-1 lower limit, +1 upper]" for j in recording.JOINT_LABELS]
            + ["lower limit [-]", "upper limit [-]"],
            "joints/speed_ratio": ["fastest joint |qdot_cmd| / its limit [-]", "speed limit [-]"],
            "tracking/position_error": ["position error [mm]"],
            "tracking/orientation_error": ["orientation error [mrad]"],
            "solver/damping": ["damping lambda [m]", "zero [m]"],
        }
        for entity, names in expected.items():
            assert _static(ch, entity, "SeriesLines:names") == names, entity
            steps, vals = _temporal(ch, entity, "Scalars:scalars")
            assert steps.tolist() == list(range(n)) and all(len(v) == len(names) for v in vals), entity
        for s in writer.recorded(info):  # every series names its columns, in its first row
            assert _static(ch, s.entity, "SeriesLines:names") == s.columns, s.entity
        # Every series is drawn with MinMax aggregation (policy 5: never an average of a pixel's
        # rows), counts, codes and branches as steps (interpolation StepAfter, 2).
        for s in writer.recorded(info):
            assert _static(ch, s.entity, "SeriesLines:aggregation_policy") == [5], s.entity
            if s.step_lines:
                assert _static(ch, s.entity, "SeriesLines:interpolation_mode") == [2], s.entity
        # The values against independent references: mm of the buffer's m, log10 of sigma_1/sigma_6,
        # |q| mapped to the limits, the fastest joint's speed over its limit.
        pe = np.asarray(_temporal(ch, "tracking/position_error", "Scalars:scalars")[1])
        np.testing.assert_allclose(np.ravel(pe), buf.pos_error[:n] * 1000.0, rtol=1e-15)
        sv = np.linalg.svd(buf.J[:n], compute_uv=False)
        lc = np.asarray(_temporal(ch, "manipulability/log10_condition", "Scalars:scalars")[1])
        np.testing.assert_allclose(np.ravel(lc), np.log10(sv[:, 0] / sv[:, -1]), rtol=1e-9)
        qn = np.asarray(_temporal(ch, "joints/position_normalised", "Scalars:scalars")[1])
        lo, hi = np.array(info.joint_lower), np.array(info.joint_upper)
        np.testing.assert_allclose(qn[:, :6], (buf.q[:n] - lo) / (hi - lo) * 2 - 1, atol=1e-12)
        assert np.all(np.abs(qn) <= 1.0 + 1e-12) and np.array_equal(qn[:, 6:], np.tile([-1.0, 1.0], (n, 1)))
        sr = np.asarray(_temporal(ch, "joints/speed_ratio", "Scalars:scalars")[1])
        np.testing.assert_allclose(sr[:, 0], [max(abs(buf.qdot_cmd[k, j]) / info.velocity_limit[j] for j in range(6))
                                                  for k in range(n)], rtol=1e-12)
        # The solver's threshold: dls-sigma's epsilon as a constant line, none for dls.
        if solver == "dls-sigma":
            steps, eps = _temporal(ch, "manipulability/sigma_threshold", "Scalars:scalars")
            assert list(steps) == [0, n - 1] and eps == [[info.params["epsilon"]]] * 2
        else:
            assert not any(not st for st, _ in ch.get("manipulability/sigma_threshold", []))
        # The robot is drawn solid: every primitive on every body's entity.
        m = sim.Arm(SCENE).model
        kinds = 0
        for b in range(1, m.nbody):
            ep = f"world/robot/{m.body(b).name}"
            for kind in {c.split(":")[0] for _, rb in ch[ep] for c in rb.schema.names if c.endswith(":lengths")}:
                assert _one(_static(ch, ep, f"{kind}:fill_mode")) == 3, ep  # FillMode.Solid
                kinds += 1
        assert kinds == m.nbody - 1 + 2  # cylinders on every body, capsules on the upper arm and forearm


def test_branch_events_match_the_branch_of_the_recorded_joint_angles(files):
    for solver in ("dls", "qp"):
        path, info, buf, _ = files[solver]
        rinfo, rbuf, _ = recording.read(path)
        n = rbuf.n
        ref = [kinematics.branch_of(rbuf.q[k]) for k in range(n)]  # the closed-form kinematics, per step
        ch = _chunks(path)
        bsteps, series = _temporal(ch, "singularity/branch", "Scalars:scalars")
        assert bsteps.tolist() == list(range(n))  # every step: the plot draws each flip where it is
        signs = {"shoulder": ("left", "right"), "elbow": ("up", "down"), "wrist": ("flip", "noflip")}
        expected_events = []
        for j, kind in enumerate(("shoulder", "elbow", "wrist")):
            labels = [getattr(b, kind) for b in ref]
            assert [signs[kind][0] if v[j] > 0 else signs[kind][1] for v in series] == labels, kind
            expected_events += [(k, f"{kind} branch changed: {labels[k - 1]} -> {labels[k]}")
                                for k in range(1, n) if labels[k] != labels[k - 1]]
        steps, texts = _temporal(ch, "events", "TextLog:text")
        got = [(int(s), t[0]) for s, t in zip(steps, texts) if "branch changed" in t[0]]
        assert sorted(got) == sorted(expected_events), solver
        if solver == "dls":  # lambda = 0.05 passes through theta5 = 0: the wrist flips
            assert any("wrist branch changed: flip -> noflip" in t for _, t in got)


def test_weakest_arrows_are_the_last_left_singular_vector_of_J(files):
    path, info, buf, _ = files["dls"]
    ch = _chunks(path)
    idx = recording.world_steps(buf.n, info.control_rate_hz)
    U, s, _ = np.linalg.svd(buf.J[idx])  # numpy's SVD of the recorded J: the reference
    u_ref, s6 = U[:, :, -1], s[:, -1]
    _, lin = _temporal(ch, "world/manipulability/weakest_linear", "Arrows3D:vectors")
    _, ang = _temporal(ch, "world/manipulability/weakest_angular", "Arrows3D:vectors")
    lin = np.asarray(lin, float).reshape(-1, 3) / recording.WEAKEST_LINEAR_SCALE
    ang = np.asarray(ang, float).reshape(-1, 3) / recording.WEAKEST_ANGULAR_SCALE
    arrows = np.concatenate([lin, ang], axis=1)
    # The unit u_6 up to a sign per row, to float32 precision: the direction, bounded (no arrow
    # longer than WEAKEST_LENGTH, none vanishing at the singularity) ...
    sign = np.sign(np.einsum("ij,ij->i", arrows, u_ref))
    assert np.all(sign != 0)
    np.testing.assert_allclose(arrows, sign[:, None] * u_ref, atol=2e-7)
    length = np.linalg.norm(np.asarray(_temporal(ch, "world/manipulability/weakest_linear", "Arrows3D:vectors")[1], float)
                            .reshape(-1, 3), axis=1)
    assert np.all(length <= recording.schema.WEAKEST_LENGTH * (1 + 1e-6))
    # ... the twist J can no longer produce: |u_6^T J| = sigma_6, below 1e-3 at the singular instant ...
    u = arrows / np.linalg.norm(arrows, axis=1)[:, None]
    np.testing.assert_allclose(np.linalg.norm(np.einsum("ni,nij->nj", u, buf.J[idx]), axis=1), s6, rtol=1e-5, atol=1e-7)
    assert s6.min() < 1e-3
    # ... and the sign kept continuous: consecutive directions never point opposite ways.
    assert np.all(np.einsum("ij,ij->i", u[1:], u[:-1]) > 0)


def _views(path: Path) -> list[tuple[str, str, bool, list[str], list[str]]]:
    """(container or view name, class, visible, contents, child ids) of the stored blueprint."""
    r = RrdReader(str(path))
    (bp,) = r.blueprints()
    out = {}
    for ch in r.stream(store=bp):
        rb = ch.to_record_batch()
        assert ch.is_static or "blueprint" in rb.schema.names, ch.entity_path  # the viewer reads it on that timeline
        rec = out.setdefault(ch.entity_path, {})
        for c in rb.schema.names:
            if ":" in c:  # components, not the index columns
                rec[c] = rb.column(c).to_pylist()[-1]
    return out


def _one(v):
    return v[0] if isinstance(v, list) and len(v) == 1 else v


def _view(bp: dict, name: str) -> tuple[str, dict]:
    return next((p, c) for p, c in bp.items() if _one(c.get("ViewBlueprint:display_name")) == name)


def test_first_blueprint_tab_holds_the_listed_views_and_opens_on_the_first_event(files):
    for solver in ("dls", "dls-sigma"):
        path, info, buf, _ = files[solver]
        n = buf.n
        bp = _views(path)
        tabs = next(v for v in bp.values() if _one(v.get("ContainerBlueprint:container_kind")) == 1)  # Tabs
        first = bp[f"/container/{tabs['ContainerBlueprint:contents'][0].split('/')[-1]}"]
        assert _one(first["ContainerBlueprint:display_name"]) == recording.FIRST_TAB == "Singularity & damping"
        children = [bp[f"/{c}"] for c in first["ContainerBlueprint:contents"]]
        names = [_one(c["ViewBlueprint:display_name"]) for c in children]
        assert names == ["sigma_6 and the solver's threshold [-]", "Damping lambda applied [m]", "Fastest joint |qdot| / its limit [-]",
                         "Position error: to the target, off the path [mm]",
                         "Orientation error: to the target, off the path [mrad]",
                         "Clearance and the detection distance [mm] (drawn up to 100)"]
        contents = {nm: bp[f"/{c}/ViewContents"]["ViewContents:query"] for nm, c in zip(names, first["ContainerBlueprint:contents"])}
        assert contents["sigma_6 and the solver's threshold [-]"] == ["/manipulability/sigma_min", "/manipulability/sigma_threshold"]
        assert contents["Position error: to the target, off the path [mm]"] == ["/tracking/position_error", "/tracking/path_deviation"]
        assert contents["Orientation error: to the target, off the path [mrad]"] == [
            "/tracking/orientation_error", "/tracking/path_rot_deviation"]
        assert contents["Damping lambda applied [m]"] == ["/solver/damping"]
        _, ev = _view(bp, "Events")  # below the 3D view
        assert _one(ev["ViewBlueprint:class_identifier"]) == "TextLog"
        # No y range is set in the blueprint (Rerun 0.47 then draws no tick labels): the data's
        # own, a fixed lambda with its zero line (not a flat line Rerun centres in +-1).
        assert not [p for p in bp if p.endswith("/ScalarAxis")]
        _, rows = _temporal(_chunks(path), "solver/damping", "Scalars:scalars")
        assert {r[1] for r in rows} == {0.0} and {r[0] for r in rows} == set(buf.damping[:n].tolist())
        visible = {nm: _one(c.get("ViewBlueprint:visible", True)) for nm, c in zip(names, children)}
        # dls has no threshold; dls-sigma has epsilon. Both damp.
        assert visible["sigma_6 and the solver's threshold [-]"] and visible["Damping lambda applied [m]"]
        _, yw = _view(bp, "Yoshikawa w and the solver's w0 [-]")
        assert _one(yw.get("ViewBlueprint:visible", True))  # its first entity is w, which every run has
        _, alpha = _view(bp, "Alpha (fraction of the twist realised) [-]")
        # Alpha is shown only for a run that scaled its twist; iterations only for one that iterated.
        assert _one(alpha["ViewBlueprint:visible"]) is bool(np.any(buf.alpha[:n] != 1.0))
        _, iters = _view(bp, "Iterations [-]")
        assert _one(iters["ViewBlueprint:visible"]) is False and not np.any(buf.iterations[:n])
        # Legends on the Joints tab's plots too.
        for name in ("Joint positions (-1 lower limit, +1 upper) [-]", "Joint velocities and limits [rad/s]"):
            p, _ = _view(bp, name)
            assert _one(bp[f"{p}/PlotLegend"]["PlotLegend:visible"]) is True, name
        # The time selection: from 0.25 s before the first event (a singularity entered or the
        # closest moment of a near contact) to 0.25 s after that singular stretch ends.
        e = metrics.summary(info, buf)["singularities"][0]
        near = derived.near_contacts(info, buf)
        t0 = min([e["t_enter"]] + [c.t_closest for c in near])
        sel = bp["/time_panel"]["TimePanelBlueprint:time_selection"]
        sel = sel[0] if isinstance(sel, list) else sel
        assert abs(sel["min"] / 1e9 - max(0.0, t0 - 0.25)) < 1e-9
        if t0 == e["t_enter"]:
            assert abs(sel["max"] / 1e9 - (e["t_exit"] + 0.25)) < 1e-9


def test_compare_and_sweep_files_verify_and_inspect(files, capsys):
    for key in ("compare", "sweep"):
        res = subprocess.run([str(RERUN), "rrd", "verify", str(files[key])], capture_output=True, text=True, timeout=120)
        assert res.returncode == 0, (key, res.stdout, res.stderr)
        assert cli.main(["inspect", str(files[key]), "--json"]) == 0
        out = json.loads(capsys.readouterr().out)
        assert out["kind"] == key
        assert cli.main(["inspect", str(files[key])]) == 0
        text = capsys.readouterr().out
        assert f"{key} of {len(out['runs'])} runs" in text
        if key == "compare":
            assert list(out["runs"]) == files["labels"]
            for lab, solver in zip(files["labels"], ("dls", "dls-sigma", "qp")):
                ref = files[solver][3]
                assert out["runs"][lab]["pos_error_rms_m"] == pytest.approx(ref["pos_error_rms_m"], rel=1e-12)
        else:
            assert len(out["runs"]) == 2
    ch = _chunks(files["compare"])
    for lab, solver in zip(files["labels"], ("dls", "dls-sigma", "qp")):
        # Each run's ghost robot, at the same body poses as the run's own file (float32).
        _, own = _temporal(_chunks(files[solver][0]), "world/robot/wrist_3_link", "Transform3D:translation")
        _, ghost = _temporal(ch, f"world/runs/{lab}/robot/wrist_3_link", "Transform3D:translation")
        np.testing.assert_allclose(np.asarray(ghost), np.asarray(own), atol=1e-6)
        # Events entered and left, prefixed by the label.
        _, texts = _temporal(ch, f"runs/{lab}/events", "TextLog:text")
        texts = [t[0] for t in texts]
        assert any(t == f"[{lab}] wrist singularity left" for t in texts), texts
        assert any(t.startswith(f"[{lab}] wrist singularity entered") for t in texts)


def test_older_files_are_refused_saying_so(tmp_path, files, monkeypatch):
    """A file of an earlier schema (7: rerun-sdk 0.41, thinned series) is refused with a message
    that names its version, the one this rrc reads, and what to do; so is a newer one."""
    path, info, buf, summ = files["qp"]
    for version, word in ((7, "an older"), (9, "a newer")):
        monkeypatch.setattr(writer, "SCHEMA_VERSION", version)
        old = recording.write(tmp_path / f"v{version}.rrd", info, buf, summ)
        with pytest.raises(recording.reader.RecordingError) as exc:
            recording.read(old)
        msg = str(exc.value)
        assert msg.startswith(str(old)) and f"schema version {version}, written by {word} rrc" in msg
        assert f"reads version {recording.SCHEMA_VERSION} only" in msg and "run the scenario again" in msg


def test_derived_events_are_the_recorded_events(files):
    """The one events function: what a run's file, and a compare of it, hold."""
    path, info, buf, summ = files["dls"]
    rows = derived.events(info, buf, summ["warnings"])  # the summary's warnings are events too
    steps, texts = _temporal(_chunks(path), "events", "TextLog:text")
    assert [(int(s), t[0]) for s, t in zip(steps, texts)] == [(r.step, r.text) for r in rows]
    kinds = [r.text.split(":")[0] for r in rows]
    sing = [k for k in kinds if k.startswith("wrist ")]
    assert sing[:3] == ["wrist singularity entered", "wrist branch changed", "wrist singularity left"]
    # Every near contact of the run is an event, at its closest step.
    near = derived.near_contacts(info, buf)
    assert [r.step for r in rows if r.text.startswith("near contact")] == [c.step_closest for c in near]


def _free_port() -> int:
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def test_live_viewing_flags(files, tmp_path, capsys):
    """Rerun's script flags where rrc has them (--connect with --url, --serve, --save), and what
    they need; a run streamed to a viewer (here a gRPC server standing in for one) still writes
    the whole file (--serve's own viewer: tests/test_cli.py)."""
    import rerun as rr

    from controller.recording import arrow

    assert cli.VIEWER_URL == arrow.DEFAULT_VIEWER_URL
    assert cli.main(["run", "circle", "--no-record", "--connect"]) == 2
    assert "live viewing needs the recording" in capsys.readouterr().err
    assert cli.main(["run", "circle", "--spawn", "--url", "rerun+http://127.0.0.1:1/proxy"]) == 2
    assert "--url" in capsys.readouterr().err
    with pytest.raises(SystemExit) as exc:  # one viewer at a time
        cli.main(["run", "circle", "--spawn", "--serve"])
    assert exc.value.code == 2 and "not allowed with argument" in capsys.readouterr().err
    ns = commands._parser().parse_args(["run", "circle", "--save", "x.rrd", "--serve-web"])
    assert ns.out == Path("x.rrd") and ns.serve
    viewer = rr.RecordingStream("viewer", recording_id="viewer")
    server = rr.RelayServerSink(bind_ip="127.0.0.1", port=_free_port())
    viewer.set_sinks(server)
    try:
        out = tmp_path / "live.rrd"
        assert cli.main(["run", "wrist_singularity", *[f"--set={k}={v}" for k, v in SHORT.items()], "--save", str(out),
                         "--connect", "--url", server.uri]) == 0
        a, b = recording.scan(out), recording.scan(files["dls"][0])
        assert sorted(a.values) == sorted(b.values) and a.ended and a.has_blueprint
        np.testing.assert_array_equal(a.values["joints/position"], b.values["joints/position"])
    finally:
        viewer.disconnect()


def test_condition_and_factors_read_back_equal_the_run(files):
    """Stored, not recomputed: read back, they are the run's bit for bit."""
    _, info, buf, _ = files["dls"]
    _, rbuf, _ = recording.read(files["dls"][0])
    n = buf.n
    assert rbuf.condition[:n].tobytes() == buf.condition[:n].tobytes()
    assert rbuf.factors[:n].tobytes() == buf.factors[:n].tobytes()
    assert buf.condition[:n].max() > 1e3  # the singular stretch is in there
