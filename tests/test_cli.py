"""`rrc` as a user drives it: runs write what they say, bad input exits 2 with a message that
names the file, the field and what was expected, with no traceback and no output left."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from controller import cli, scenario

GOOD = (scenario.resources.scenarios_dir() / "circle.toml").read_text()
SHORT = ["--set", "segments.1.duration=0.4", "--set", "segments.2.duration=0.1", "--set", "segments.0.duration=0.1"]


def rrc(*args: str, cwd: Path | None = None) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "controller.cli", *args], capture_output=True, text=True, cwd=cwd,
                          env={"PYTHONPATH": str(Path(__file__).resolve().parents[1]), "PATH": "/usr/bin:/bin"})


def test_run_writes_recording_and_summary(tmp_path):
    out, summ = tmp_path / "c.rrd", tmp_path / "c.json"
    p = rrc("run", "circle", *SHORT, "--out", str(out), "--summary", str(summ))
    assert p.returncode == 0, p.stderr
    data = json.loads(summ.read_text())
    for key in ("scenario", "solver", "params", "steps", "completed", "pos_error_rms_m", "pos_error_max_m",
                "rot_error_rms_rad", "rot_error_max_rad", "qdot_peak_rad_s", "position_limit_violation_rad",
                "manipulability_min", "sigma_min_min", "condition_max", "solver_failures", "controller_time_us_median"):
        assert key in data, key
    assert data["completed"] is True and data["scenario"] == "circle" and data["steps"] == 301
    assert out.stat().st_size > 10_000
    assert "position error" in p.stdout
    assert not list(tmp_path.glob("*.partial")) and not list(tmp_path.glob(".*partial"))


def test_solver_and_damping_options_reach_the_run(tmp_path):
    summ = tmp_path / "s.json"
    p = rrc("run", "circle", *SHORT, "--solver", "qp", "--damping", "0.02", "--no-record", "--summary", str(summ))
    assert p.returncode == 0, p.stderr
    data = json.loads(summ.read_text())
    assert data["solver"] == "qp" and data["params"]["damping"] == 0.02


def test_list_shows_every_bundled_scenario():
    p = rrc("list")
    assert p.returncode == 0
    for path in scenario.bundled():
        assert path.stem in p.stdout


def _bad(tmp_path: Path, text: str | bytes, *extra: str) -> subprocess.CompletedProcess[str]:
    f = tmp_path / "bad.toml"
    f.write_bytes(text if isinstance(text, bytes) else text.encode())
    return rrc("run", str(f), "--out", str(tmp_path / "out.rrd"), "--summary", str(tmp_path / "out.json"), *extra)


CASES = {
    "toml syntax": (GOOD.replace('name = "circle"', 'name = "circle'), ["bad.toml:", "TOML syntax"]),
    "unknown key": (GOOD.replace("gain_position", "gain_postion"), ["controller.gain_postion", "did you mean 'gain_position'"]),
    "unknown nested key": (GOOD.replace("center_offset = [0.1", "centre_offset = [0.1"), ["segments[1].centre_offset"]),
    "wrong type": (GOOD.replace("gain_position = 10.0", 'gain_position = "ten"'), ["controller.gain_position", "a number"]),
    "vector length": (GOOD.replace("normal = [0.0, 0.0, 1.0]", "normal = [0.0, 1.0]"), ["segments[1].normal", "3 numbers"]),
    "nan": (GOOD.replace("gain_position = 10.0", "gain_position = nan"), ["controller.gain_position", "finite"]),
    "infinite": (GOOD.replace("angle = 6.283185307179586", "angle = inf"), ["segments[1].angle", "finite"]),
    "negative gain": (GOOD.replace("gain_orientation = 10.0", "gain_orientation = -1.0"), ["controller.gain_orientation", ">= 0"]),
    "misspelt solver table": (GOOD + "\n[controller.dsl]\ndamping = 0.1\n", ["controller.dsl", "did you mean 'dls'"]),
    "vector of strings": (GOOD.replace("normal = [0.0, 0.0, 1.0]", 'normal = ["up", 0.0, 1.0]'), ["segments[1].normal[0]", "a number"]),
    "negative duration": (GOOD.replace("duration = 4.0", "duration = -4.0"), ["segments[1].duration", "positive"]),
    "zero rate": (GOOD.replace("control_rate_hz = 500", "control_rate_hz = 0"), ["controller.control_rate_hz", "positive"]),
    "odd rate": (GOOD.replace("control_rate_hz = 500", "control_rate_hz = 300"), ["controller.control_rate_hz", "divide"]),
    "unknown solver": (GOOD.replace('solver = "dls"', 'solver = "dsl"'), ["controller.solver", "did you mean 'dls'"]),
    "negative damping": (GOOD + "\n[controller.dls]\ndamping = -0.1\n", ["controller.dls.damping", ">= 0"]),
    "unknown segment": (GOOD.replace('type = "circle"', 'type = "spiral"'), ["segments[1].type", "'circle'"]),
    "empty file": ("", ["is empty"]),
    "binary garbage": (b"\x00\xff\xfe garbage \x81", ["not UTF-8"]),
    "unreachable start": ("[start]\nposition = [2.0, 0.0, 0.5]\nrpy = [3.14159, 0, 0]\n[[segments]]\ntype = \"hold\"\nduration = 1.0\n",
                          ["start.position", "not reachable"]),
    "start outside limits": (GOOD.replace("q = [0.0,", "q = [7.0,"), ["start.q[0]", "outside its limits"]),
    "limits crossed": (GOOD + "\n[limits]\nposition_lower = [0, 0, 0, 0, 0, 0]\nposition_upper = [1, 1, -1, 1, 1, 1]\n",
                       ["limits.position_lower[2]", "lower < upper"]),
    "no segments": (GOOD.split("[[segments]]")[0], ["segments", "one or more"]),
}


@pytest.mark.parametrize("case", list(CASES))
def test_bad_scenario_exits_2_with_a_clear_message_and_no_output(tmp_path, case):
    text, needles = CASES[case]
    p = _bad(tmp_path, text)
    assert p.returncode == 2, (p.stdout, p.stderr)
    assert "Traceback" not in p.stderr
    assert "bad.toml" in p.stderr
    for needle in needles:
        assert needle in p.stderr, (needle, p.stderr)
    assert sorted(x.name for x in tmp_path.iterdir()) == ["bad.toml"]


@pytest.mark.parametrize("args,needles", [
    (["run", "no_such_scenario"], ["no_such_scenario", "no such file"]),
    (["run", "."], ["is a directory"]),
    (["run", "circle", "--solver", "qpp"], ["unknown solver 'qpp'", "did you mean 'qp'"]),
    (["run", "circle", "--damping", "-1"], ["--damping", ">= 0"]),
    (["run", "circle", "--set", "controller.gain_position=fast"], ["controller.gain_position", "a number"]),
    (["run", "circle", "--set", "controller.nope=1"], ["controller.nope", "not a known key"]),
    (["run", "circle", "--set", "oops"], ["--set", "KEY=VALUE"]),
    (["run", "circle", "--out", "/nonexistent/dir/x.rrd"], ["--out", "does not exist"]),
    (["run", "circle", "--out", "/proc/x.rrd"], ["--out", "not writable"]),
    (["run", "circle", "--summary", "/etc/hostname/x.json"], ["--summary", "is not a folder"]),
    (["run", "circle", "--solver", "qp", "--set", "controller.qp.backend=nosuch"], ["controller.qp.backend", "'osqp'"]),
    (["run", "circle", "--set", "controller.qp.backend=osqq"], ["controller.qp.backend", "did you mean 'osqp'"]),
    (["run", "circle", "--solver", "sdls", "--damping", "0.1"], ["--damping", "has no damping parameter"]),
])
def test_bad_command_line_exits_2(tmp_path, args, needles):
    p = rrc(*args, cwd=tmp_path)
    assert p.returncode == 2, (p.stdout, p.stderr)
    assert "Traceback" not in p.stderr
    for needle in needles:
        assert needle in p.stderr, (needle, p.stderr)
    assert list(tmp_path.iterdir()) == []


def test_main_returns_codes_in_process(tmp_path, capsys):
    assert cli.main(["run", str(tmp_path / "missing.toml")]) == 2
    assert "missing.toml" in capsys.readouterr().err


def test_a_run_that_raises_leaves_no_recording(tmp_path, monkeypatch):
    """`rrc run` begins the recording before the run; if the run raises (here: an error the
    simulator finds in its input), the begun file is discarded: nothing, not even the temporary."""
    from controller import errors, sim

    def failing_run(*args, **kwargs):
        raise errors.ScenarioError("injected", field="start.q")

    monkeypatch.setattr(sim, "run", failing_run)
    assert cli.main(["run", "circle", *SHORT, "--out", str(tmp_path / "x.rrd")]) == 2
    assert list(tmp_path.iterdir()) == []
    monkeypatch.setattr(sim, "run", lambda *a, **k: (_ for _ in ()).throw(KeyboardInterrupt()))
    with pytest.raises(KeyboardInterrupt):
        cli.main(["run", "circle", *SHORT, "--out", str(tmp_path / "y.rrd")])
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("preset", [None, "glfw"])
def test_command_line_start_up_loads_neither_opengl_nor_scipy_for_a_dls_run(tmp_path, preset):
    """The entry point (`rrc`, `python -m controller`) turns MuJoCo's OpenGL loading off unless
    MUJOCO_GL is set, and a dls run needs no LAPACK from scipy: neither is imported."""
    code = ("import os, sys; from controller.__main__ import main; "
            "rc = main(['run', 'circle', '--no-record', '--set', 'segments.1.duration=0.2']); "
            "print(rc, os.environ['MUJOCO_GL'], 'scipy.linalg' in sys.modules, 'glfw' in sys.modules)")
    env = {"PYTHONPATH": str(Path(__file__).resolve().parents[1]), "PATH": "/usr/bin:/bin"}
    if preset:
        env["MUJOCO_GL"] = preset
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=tmp_path, env=env)
    assert p.returncode == 0, p.stderr
    rc, gl, scipy_loaded, glfw_loaded = p.stdout.split()[-4:]
    assert rc == "0" and scipy_loaded == "False"
    assert gl == (preset or "disable")  # a user's own MUJOCO_GL is kept as given
    if preset is None:
        assert glfw_loaded == "False"
