"""Path timing's per-step work (controller/timing/step.py): the compiled step.c and its Python
twin give the same numbers bit for bit, step by step on random inputs through every branch,
and over whole runs."""

from __future__ import annotations

import gc
import weakref

import numpy as np
import pytest

from controller import native, scenario, sim
from controller.timing import law
from controller.timing import step as path_step

RNG_SEED = 7


def _plan(rng: np.random.Generator, n: int = 200) -> law.Plan:
    """A random plan: table rows, slopes, a planned s_dot in [S_DOT_MIN, 1] (1 over a stretch),
    fed forward on about two thirds of the grid."""
    table = rng.normal(size=(n, law.WIDTH))
    slope = np.zeros_like(table)
    slope[:-1] = np.diff(table, axis=0)
    sd = rng.uniform(law.S_DOT_MIN, 1.0, n)
    sd[50:80] = 1.0
    feed = (rng.uniform(size=n) < 0.66).astype(float)
    return law.Plan(table, slope, sd, feed, False, float(n) * 0.002, 40 * n, 0.002)


def _bound(plan: law.Plan, native_ok: bool, amax: np.ndarray | None) -> tuple[path_step.PathStep, dict[str, np.ndarray]]:
    arrays = {"q": np.zeros(6), "J": np.zeros((6, 6)), "v": np.zeros(6), "e": np.zeros(6), "qdot": np.zeros(6)}
    step = path_step.PathStep(plan, np.full(6, np.pi), amax, 10.0, plan.dt, native_ok=native_ok, **arrays)
    return step, arrays


@pytest.mark.parametrize("accel", [True, False])
def test_compiled_step_equals_its_python_twin_bit_for_bit(accel):
    if native._compiler() is None:
        pytest.skip("no C compiler here: only the Python step runs")
    rng = np.random.default_rng(RNG_SEED)
    plan = _plan(rng)
    amax = np.full(6, 10.0) if accel else None
    c, ca = _bound(plan, True, amax)
    p, pa = _bound(plan, False, amax)
    assert c.native, native.reason.get("step")
    assert not p.native
    scaled = kept = fed = unfed = lagged = 0
    for k in range(plan.max_steps):
        inputs = {"q": rng.normal(size=6), "J": rng.normal(size=(6, 6)), "v": rng.normal(size=6),
                  # pose errors around the lag thresholds, solver results from small to far over the limits
                  "e": np.concatenate([rng.normal(size=3) * law.LAG_POSITION, rng.normal(size=3) * law.LAG_ROTATION]),
                  # half the steps near the last command (within the limits), half anywhere
                  "qdot": pa["qdot"] - p.qff + rng.normal(size=6) * 1e-3 if rng.uniform() < 0.5
                  else rng.normal(size=6) * rng.choice([0.1, 1.0, 10.0])}
        done = []
        for s, a in ((c, ca), (p, pa)):
            for key in ("q", "J", "v", "e"):
                a[key][...] = inputs[key]
            s.reference()
            s.feed()
            a["qdot"][...] = inputs["qdot"]
            done.append(s.finish())
        assert done[0] == done[1]
        for name in ("ref", "vfb", "qff"):
            np.testing.assert_array_equal(getattr(c, name), getattr(p, name), err_msg=f"{name} at step {k}")
        np.testing.assert_array_equal(ca["qdot"], pa["qdot"], err_msg=f"qdot at step {k}")
        i = int(p.u_log[k])
        fed += bool(plan.feed[i])
        unfed += not plan.feed[i]
        same = np.allclose(pa["qdot"], inputs["qdot"] + (p.qff if plan.feed[i] else 0.0), rtol=0, atol=1e-12)
        scaled += not same
        kept += same
        lagged += bool(plan.feed[i]) and max(np.linalg.norm(inputs["e"][:3]) / law.LAG_POSITION,
                                                 np.linalg.norm(inputs["e"][3:]) / law.LAG_ROTATION) > 1.0
        if done[0]:
            break
    np.testing.assert_array_equal(c.u_log, p.u_log)
    np.testing.assert_array_equal(c.sd_log, p.sd_log)
    assert done[0], "the random plan should reach its end within max_steps"
    # every branch ran: fed and not, the guard scaling and not, the lag reducing s_dot
    # (under the acceleration limit the random feed-forward jumps too far for a command to pass
    # unscaled: the whole-run test below has those)
    assert min(fed, unfed, scaled, lagged, 21 if accel else kept) > 20, (fed, unfed, scaled, kept, lagged)


def test_s_dot_stays_in_range_and_changes_by_at_most_s_ddot_max_dt():
    rng = np.random.default_rng(RNG_SEED + 1)
    plan = _plan(rng)
    step, arrays = _bound(plan, True, np.full(6, 10.0))
    done, n = False, 0
    while not done and n < plan.max_steps:
        arrays["e"][...] = rng.normal(size=6) * 2e-3
        arrays["qdot"][...] = rng.normal(size=6) * 5.0
        step.reference()
        step.feed()
        done = step.finish()
        n += 1
    assert done
    sd = step.sd_log[:n]
    assert np.all(sd >= law.S_DOT_MIN) and np.all(sd <= 1.0)
    assert np.max(np.abs(np.diff(sd))) <= law.S_DDOT_MAX * plan.dt * (1 + 1e-12)
    assert np.all(np.diff(step.u_log[:n]) > 0) and step.u_log[n - 1] == len(plan.table) - 1


@pytest.mark.parametrize(("name", "solver"), [("wrist_singularity", "dls-sigma"), ("boundary_reach", "qp"),
                                              ("circle", "dls")])
def test_whole_runs_are_the_same_with_the_compiled_step_and_without(name, solver, monkeypatch):
    if native._compiler() is None:
        pytest.skip("no C compiler here: only the Python step runs")
    used: list[bool] = []
    init = path_step.PathStep.__init__

    def spy(self, *args, **kwargs):
        init(self, *args, **kwargs)
        used.append(self.native)

    monkeypatch.setattr(path_step.PathStep, "__init__", spy)
    scn = scenario.load(name, {"controller.timing": "path"}, solver=solver)
    runs = []
    for flag in ("1", "0"):
        monkeypatch.setenv("RRC_NATIVE", flag)
        runs.append(sim.run(scn))
    assert used == [True, False]
    (ia, a), (ib, b) = runs
    assert (a.n, ia.completed, ia.stop_reason) == (b.n, ib.completed, ib.stop_reason)
    for col in ("state", "control", "s", "s_dot", "target_p", "target_quat", "damping", "status"):
        np.testing.assert_array_equal(getattr(a, col)[:a.n], getattr(b, col)[:b.n], err_msg=col)


def test_rrc_native_0_forces_the_python_step(monkeypatch):
    monkeypatch.setenv("RRC_NATIVE", "0")
    monkeypatch.setattr(native, "reason", {})
    step, _ = _bound(_plan(np.random.default_rng(0)), True, None)
    assert not step.native and native.reason["step"] == "RRC_NATIVE=0"


def test_arrays_the_step_cannot_bind_are_refused():
    plan = _plan(np.random.default_rng(0))
    with pytest.raises(ValueError, match="J must be a C-contiguous float64 array"):
        path_step.PathStep(plan, np.full(6, np.pi), None, 10.0, plan.dt, q=np.zeros(6), J=np.zeros((6, 6)).T,
                           v=np.zeros(6), e=np.zeros(6), qdot=np.zeros(6))


def test_the_compiled_calls_keep_their_step_alive():
    """sim.run keeps only the three calls in its locals: the arrays they write into must live
    as long as they do."""
    if native._compiler() is None:
        pytest.skip("no C compiler here")
    step, _ = _bound(_plan(np.random.default_rng(0)), True, None)
    assert step.native
    alive = weakref.ref(step)
    reference, feed, finish = step.reference, step.feed, step.finish
    del step
    gc.collect()
    assert alive() is not None
    reference()
    feed()
    assert finish() is False


def test_a_reference_row_laid_out_otherwise_than_step_c_reads_it_is_refused(monkeypatch):
    if native._compiler() is None:
        pytest.skip("no C compiler here")
    monkeypatch.setattr(law, "COLUMNS", {**law.COLUMNS, "twist": (13, 19), "qprime": (7, 13)})
    with pytest.raises(RuntimeError, match="no longer match step.c's offsets"):
        _bound(_plan(np.random.default_rng(0)), True, None)
