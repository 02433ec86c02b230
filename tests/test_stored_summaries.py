"""rrc behaves as before: every bundled scenario with every solver gives the summary stored in
tests/data/summaries.json, each key within a tolerance its quantity justifies (`compare`).

Not bit for bit: the last bits of a run depend on the CPU's BLAS and libm kernels and on the
wheels (MuJoCo, numpy) pip resolves, not on the code. Measured, the same run on an Intel machine
(the first table's) and on an AMD EPYC differs by at most 3e-12 relative in its smooth metrics,
as does the same machine with the oldest versions pyproject.toml allows (.ci/oldest); a one-ulp
change of one input (the position gain, test_a_last_bit_change_stays_within_the_tolerance) moves
them by as much, 1.4e-12. All of those pass the tolerances below. What they are, and why:

- Strings, booleans and integers (scenario, solver, timing, stop reason, steps, failures, an
  event's step, a segment's name, a warning's kind) are exact: no rounding reaches them, and a
  last-bit change that flipped one would be a threshold sitting on a rounding error, a real
  fragility to report. speed_limit_fraction is a count too (steps at the limit / steps, the
  limit recognised to 1e-6, far above rounding): compared as that count, exactly.
- Every other float: |actual - stored| <= RTOL |stored| + ATOL, RTOL = 1e-9, ATOL = 1e-12.
  Derivation: the hardware changes each step's inputs in the last bit, eps = 2.2e-16 relative.
  The closed loop is stable: it carries a perturbation for about its time constant, N = 1 /
  (K dt) = 50 control steps (K = 10/s at 500 Hz), each solve amplifying it by at most the
  condition number the solver works at, kappa ~ 1e2 away from singularities: N kappa eps ~ 1e-12
  in the state (joint angles, tool pose), whose scale on this arm is 1 in SI units (reach 0.85 m,
  angles ~1 rad, sigma_max(J) ~ 1). So ATOL = 1e-12, absolute in SI units, bounds the rounding
  noise of anything computed from the state: errors and deviations [m, rad], clearance, singular
  values, times [s]; measured, the largest absolute difference is 4e-15 (a 250 x margin). A
  quantity far below that scale is known only to ATOL: sigma_min_min ~ 1e-9 at an exact
  singularity to 1e-3 of itself. Near a singularity kappa rises to 1e4-1e5, and a metric's
  worst step (a max, a peak) is often there: RTOL = 1e-9 relative on top covers the quantities
  of order one and above (speeds, damping, the errors' peaks), 300 x the largest relative
  difference measured (3e-12, qddot's; the others below 1e-12).
- condition_max = sigma_max / sigma_min is compared through its reciprocal, sigma_min /
  sigma_max, a ratio of scale 1 under the same bound: at a singularity kappa ~ 1e9 differs by
  2e-8 relative across machines, 1/kappa by 1e-17.
- qddot_peak_rad_s2 is a difference quotient |qdot[k] - qdot[k-1]| / dt: each joint speed known
  to ATOL v (v the peak commanded speed, at least 1 rad/s), the quotient is known to 2 ATOL v / dt
  (3e-9 rad/s^2 at 500 Hz, pi rad/s), plus RTOL; qddot_limit_ratio to that over the smallest
  acceleration limit.
- A number printed in a warning's message is known to one unit of its last printed digit (a
  value on a rounding boundary of the format flips it) plus RTOL; the rest of the text is exact.
- Structured values (params, gains, path_not_followed, singularities, collisions, warnings) are
  compared field by field with the same rules, a field's family from its name.

A change of behaviour moves far more than that: test_a_planted_change_is_reported changes the
damping of dls on circle by one part in a million and expects the comparison to report it.

No run is exempt. qp used to be (OSQP's tolerance, then two runs with daqp): a one-ulp change
moved joint_limits/qp by 3-5 %. The cause was a discrete decision on a rounding error: task 2's
equality through a degenerate vertex of the box (task 1 leaving four joints at their bounds),
which daqp called infeasible or not by the last bit of p1, the soft form then answering 7.8e-2
rad/s away (step 824). qp now solves task 2 on the equality's null space (solvers/qp_backend.py),
and every qp run holds the ordinary tolerances under the last-bit test (2026-12-22).

The table is written by `python -m tests.test_stored_summaries --write` (run from the
repository's root): per run, every summary key but the controller's wall-clock time
(metrics.TIMING_KEYS) and the scenario's path (it depends on where the tests run from), floats
by their repr. A key added to the summary later is not checked; a stored key that disappears
fails. Regenerate only when a change of behaviour is intended, and say so in the commit.

The runs are the full bundled scenarios, shared through conftest's cache with test_sim's
every-scenario-every-solver test (all 56 pairs in ~17 s; with pytest-xdist each scenario's
tests run on one worker, so each run is simulated once).
"""

from __future__ import annotations

import json
import math
import platform
import re
import sys
from importlib import metadata
from pathlib import Path
from typing import Any

import pytest

from controller import scenario
from controller.solvers import names
from controller.summary import metrics

from .conftest import _run

TABLE = Path(__file__).parent / "data" / "summaries.json"
BUNDLED = [p.stem for p in scenario.bundled()]
SOLVERS = names()
LEFT_OUT = (*metrics.TIMING_KEYS, "scenario_path")

RTOL = 1e-9  # relative; derivation in the module's docstring
ATOL = 1e-12  # absolute, in SI units (scale 1): m, rad, s, rad/s, [-]
_NUMBER = re.compile(r"[-+]?(?:\d+\.\d*|\.\d+|\d+)(?:[eE][-+]?\d+)?")


def acceleration_floor(name: str) -> float:
    """The smallest joint acceleration limit [rad/s^2] of a bundled scenario (inf: no limits)."""
    acc = scenario.load(name).limits.acceleration
    return min(acc) if acc else math.inf


class Comparison:
    """Compares one run's summary with its stored row; `moved` lists what is out of tolerance,
    each entry naming the key (and field), both values and the tolerance."""

    def __init__(self, stored: dict[str, Any], actual: dict[str, Any], *, accel_floor: float) -> None:
        self.stored, self.actual, self.moved = stored, actual, []
        self.rtol, self.atol = RTOL, ATOL
        v = max(abs(float(stored.get("qdot_peak_rad_s", 1.0))), 1.0)  # [rad/s] the speeds' scale
        dt = 1.0 / float(stored.get("control_rate_hz", 500.0))
        self.qddot_atol = 2.0 * self.atol * v / dt  # [rad/s^2] a difference quotient of speeds known to atol v
        self.ratio_atol = self.qddot_atol / accel_floor
        for key, want in stored.items():
            if key not in actual:
                self.moved.append(f"{key}: gone from the summary")
            else:
                self.key(key, want, actual[key])

    def _float(self, where: str, want: float, got: float, atol: float) -> None:
        if math.isinf(want) or math.isinf(got) or math.isnan(want) or math.isnan(got):
            ok = want == got or (math.isnan(want) and math.isnan(got))
        else:
            ok = abs(got - want) <= self.rtol * abs(want) + atol
        if not ok:
            self.moved.append(f"{where} is {got!r}, stored {want!r} (tolerance {self.rtol:g} relative + {atol:g})")

    def key(self, key: str, want: Any, got: Any) -> None:
        if key == "condition_max":  # through 1 / kappa = sigma_min / sigma_max, of scale 1
            self._float(f"{key} (as 1/kappa)", 1.0 / want if want else math.inf, 1.0 / got if got else math.inf, self.atol)
        elif key == "qddot_peak_rad_s2":
            self._float(key, want, got, self.qddot_atol)
        elif key == "qddot_limit_ratio":
            self._float(key, want, got, self.ratio_atol)
        elif key == "speed_limit_fraction":  # a count of steps, exactly
            n_want, n_got = round(want * self.stored["steps"]), round(got * self.actual["steps"])
            if n_got != n_want:
                self.moved.append(f"{key} is {got!r} ({n_got} steps), stored {want!r} ({n_want} steps) (exactly)")
        else:
            self.value(key, want, got)

    def value(self, where: str, want: Any, got: Any) -> None:
        """Field by field: dicts by key, lists by item, text exactly (a message's numbers to
        their printed precision), integers and booleans exactly, floats within tolerance."""
        if isinstance(want, dict):
            if not isinstance(got, dict) or sorted(got) != sorted(want):
                self.moved.append(f"{where} is {got!r}, stored {want!r} (other fields)")
                return
            for f in want:
                self.value(f"{where}.{f}", want[f], got[f])
        elif isinstance(want, list):
            if not isinstance(got, list) or len(got) != len(want):
                self.moved.append(f"{where} is {got!r}, stored {want!r} (not a list of the same length)")
                return
            for i, (w, g) in enumerate(zip(want, got, strict=True)):
                self.value(f"{where}[{i}]", w, g)
        elif isinstance(want, str):
            if where.endswith(".message") and isinstance(got, str):
                self.message(where, want, got)
            elif got != want:
                self.moved.append(f"{where} is {got!r}, stored {want!r}")
        elif isinstance(want, bool | int):
            if got != want or type(got) is not type(want):
                self.moved.append(f"{where} is {got!r}, stored {want!r} (exactly)")
        elif isinstance(want, int | float) and isinstance(got, int | float) and not isinstance(got, bool):
            self._float(where, float(want), float(got), self.atol)
        else:
            self.moved.append(f"{where} is {got!r}, stored {want!r}")

    def message(self, where: str, want: str, got: str) -> None:
        """The text with its numbers taken out exactly; integers exactly (joint indices, limits
        as set); a decimal number within one unit of its last printed digit, plus rtol."""
        if _NUMBER.sub("#", got) != _NUMBER.sub("#", want):
            self.moved.append(f"{where} is {got!r}, stored {want!r}")
            return
        for w, g in zip(_NUMBER.findall(want), _NUMBER.findall(got), strict=True):
            if re.fullmatch(r"[-+]?\d+", w):
                ok = g == w
            else:
                mantissa = re.split(r"[eE]", w)[0]
                exp = int(re.split(r"[eE]", w)[1]) if re.search(r"[eE]", w) else 0
                decimals = len(mantissa.split(".")[1]) if "." in mantissa else 0
                ok = abs(float(g) - float(w)) <= 10.0 ** (exp - decimals) + self.rtol * abs(float(w))
            if not ok:
                self.moved.append(f"{where}: {g} in {got!r}, stored {w} in {want!r} (one unit of the last digit)")
                return


def compare(name: str, solver: str, stored: dict[str, Any], actual: dict[str, Any]) -> list[str]:
    """What moved out of tolerance between a stored row and a run's summary (empty: nothing)."""
    def as_stored(x: dict[str, Any]) -> dict[str, Any]:
        return json.loads(json.dumps(x))  # the table's form: tuples as lists

    return Comparison(as_stored(stored), as_stored(actual), accel_floor=acceleration_floor(name)).moved


def _stored() -> dict[str, Any]:
    return json.loads(TABLE.read_text())


def test_the_table_covers_every_bundled_scenario_and_solver():
    table = _stored()
    assert sorted(table["runs"]) == sorted(f"{n}/{s}" for n in BUNDLED for s in SOLVERS)
    keys = [list(row) for row in table["runs"].values()]
    assert all(k == keys[0] for k in keys), "every run has the same keys, in the same order"
    assert not set(LEFT_OUT) & set(keys[0])
    assert {"pos_error_max_m", "steps", "warnings", "params"} <= set(keys[0])


@pytest.mark.parametrize("solver", SOLVERS)
@pytest.mark.parametrize("name", BUNDLED)
def test_summary_is_the_stored_one_within_tolerance(run_scenario, name, solver):
    stored = _stored()["runs"][f"{name}/{solver}"]
    moved = compare(name, solver, stored, run_scenario(name, solver)[2])
    assert not moved, f"{TABLE.name}, run {name}/{solver}: " + "; ".join(moved)


def _nudged_gain(name: str) -> tuple[str, str]:
    """The override that moves the scenario's position gain up by one ulp (the last bit)."""
    g = scenario.load(name).controller.gain_position
    return ("controller.gain_position", repr(math.nextafter(g, math.inf)))


@pytest.mark.parametrize("solver", SOLVERS)
@pytest.mark.parametrize("name", BUNDLED)
def test_a_last_bit_change_stays_within_the_tolerance(run_scenario, name, solver):
    """The premise of the tolerances, on this machine: a last-bit change of one input (the
    position gain, used at every step) moves every run by less than RTOL and ATOL, qp's with
    its limits and collision rows active included. A run that a future change makes chaotic fails here,
    on its author's machine, before it fails the table on another."""
    base = run_scenario(name, solver)[2]
    nudged = run_scenario(name, solver, _nudged_gain(name))[2]
    keys = [k for k in base if k not in LEFT_OUT]
    moved = compare(name, solver, {k: base[k] for k in keys}, nudged)
    assert not moved, f"{name}/{solver} with the position gain one ulp higher: " + "; ".join(moved)


def test_a_planted_change_is_reported(run_scenario):
    """dls's damping on circle changed by one part in a million: the comparison with the stored
    row reports the run's outcome as moved (not only the parameter). The tracking error of dls
    comes from its damping (lambda^2 / (sigma^2 + lambda^2) of the twist is lost, ~7 % on circle),
    so a relative change of 1e-6 in lambda moves the errors by ~2e-6 (1e-9 m, 2e-10 rad), far
above RTOL and ATOL."""
    damping = scenario.load("circle", solver="dls").controller.params.damping
    planted = run_scenario("circle", "dls", ("controller.dls.damping", repr(damping * (1 + 1e-6))))[2]
    assert planted["params"]["damping"] != damping
    moved = compare("circle", "dls", _stored()["runs"]["circle/dls"], planted)
    outcome = [m for m in moved if not m.startswith("params")]
    assert any(m.startswith("params.damping") for m in moved), moved
    for key in ("pos_error_rms_m", "pos_error_max_m", "rot_error_rms_rad", "path_deviation_rms_m"):
        assert any(m.startswith(key + " ") for m in outcome), f"{key} not reported as moved: {moved}"


def test_the_comparison_reports_each_kind_of_change():
    """compare() itself: exact keys, tolerances, messages and lists."""
    row = _stored()["runs"]["boundary_reach/dls"]
    assert compare("boundary_reach", "dls", row, row) == []

    def moved(**changes: Any) -> list[str]:
        return compare("boundary_reach", "dls", row, {**row, **changes})

    x = row["pos_error_rms_m"]
    assert moved(pos_error_rms_m=x * (1 + 0.5 * RTOL)) == []
    assert moved(pos_error_rms_m=x * (1 + 3 * RTOL))[0].startswith("pos_error_rms_m is")
    assert moved(steps=row["steps"] + 1) and moved(stop_reason="x") and moved(completed=not row["completed"])
    assert moved(speed_limit_fraction=row["speed_limit_fraction"] + 1 / row["steps"])
    assert moved(condition_max=row["condition_max"] * (1 + 1e-4)) == []  # 1/kappa ~ 7e-10 moves by 7e-14
    assert moved(condition_max=row["condition_max"] * 1.01)  # by 7e-12
    assert moved(sigma_min_min=row["sigma_min_min"] + 0.5 * ATOL) == []  # ~1e-9: known to ATOL only
    assert moved(sigma_min_min=row["sigma_min_min"] + 3 * ATOL)
    assert moved(singularities=[])[0].startswith("singularities is")
    ev = [dict(e) for e in row["singularities"]]
    ev[0]["t_exit"] += 0.002
    assert moved(singularities=ev)[0].startswith("singularities[0].t_exit")
    warn = [{"kind": "speed_over_limit", "step": 7, "t": 0.014, "message": "joint 3 at 3.152 rad/s over 3.142"}]
    base = {**row, "warnings": warn}

    def moved_msg(msg: str) -> list[str]:
        return compare("boundary_reach", "dls", base, {**base, "warnings": [{**warn[0], "message": msg}]})

    assert moved_msg("joint 3 at 3.153 rad/s over 3.142") == []  # one unit of the last digit
    assert moved_msg("joint 3 at 3.154 rad/s over 3.142")
    assert moved_msg("joint 4 at 3.152 rad/s over 3.142")  # an integer: exactly
    assert moved_msg("joint 3 at 3.152 rad/s under 3.142")


def _written_with() -> dict[str, str]:
    """What wrote the table: the versions that decide its last bits, and the machine."""
    cpu = next((line.split(":", 1)[1].strip() for line in Path("/proc/cpuinfo").read_text().splitlines()
                if line.startswith("model name")), "") if Path("/proc/cpuinfo").exists() else ""
    out = {"python": platform.python_version(), "machine": f"{platform.system()} {platform.machine()} {cpu}".strip()}
    for dist in ("mujoco", "numpy", "scipy", "osqp", "qpsolvers", "toppra"):
        out[dist] = metadata.version(dist)
    return out


def _write() -> None:
    keys = [k for k in metrics.summary_keys() if k not in LEFT_OUT]
    lines = ["{", f' "written_with": {json.dumps(_written_with())},', ' "runs": {']
    pairs = [(n, v) for n in BUNDLED for v in SOLVERS]
    for i, (n, v) in enumerate(pairs):
        s = _run(n, v)[2]
        lines.append(f"  {json.dumps(f'{n}/{v}')}: {{")
        lines += [f"   {json.dumps(k)}: {json.dumps(s[k], sort_keys=True)}" + ("," if j < len(keys) - 1 else "")
                  for j, k in enumerate(keys)]  # a line per key: a diff names the key
        lines.append("  }" + ("," if i < len(pairs) - 1 else ""))
    lines += [" }", "}"]
    TABLE.parent.mkdir(parents=True, exist_ok=True)
    TABLE.write_text("\n".join(lines) + "\n")
    print(f"wrote {TABLE} ({len(pairs)} runs)")


if __name__ == "__main__":
    if sys.argv[1:] != ["--write"]:
        sys.exit("usage: python -m tests.test_stored_summaries --write   (rewrites the stored table)")
    _write()
