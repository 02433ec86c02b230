"""Cost of the work after the control loop (`controller/sim/after_run.py::finish`), part by part.

    python benchmarks/bench_after_run.py              # about half a minute
    python benchmarks/bench_after_run.py --reps 5 --cli-reps 3
    python benchmarks/bench_after_run.py --against main --reps 7   # before / after, one run

For circle, wrist_singularity and tool_frame (their own solvers), the steps run once; then each part of
`finish` runs `--reps` times, the parts round-robin (one repetition of each in turn, so a change
of load on the machine touches them all alike): the distance to the path (position and
orientation), the measures of J (singular values and factors), the collision sweep (a new
`Distances` and its `sweep`), the contact and near-contact lists, the branch check, and the whole
`finish` on a fresh copy of the buffers. Figures: the median [ms] and the first repetition's
(what a single `rrc run` pays). Last, the wall time of `rrc run circle --no-record` in a
subprocess (median of `--cli-reps`, the interpreter's start and imports included).

`--against REF` compares REF's tree (from `git archive`) with this one in the same run: each of
`--reps` rounds runs one worker process per tree, in turn (every part WORKER_REPS times on every
scenario, its best kept) and `rrc run circle --no-record` once per tree, in the order A B, then
B A, and so on; the figures are the
medians over rounds, the ratio the median over rounds of the round's this-tree / REF, so that a
change of load touches both alike.
"""

from __future__ import annotations

import argparse
import copy
import dataclasses
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np

import controller
from controller import scenario
from controller.sim import after_run, collision, loop, verdicts
from controller.sim.setup import Setup

ROOT = Path(__file__).resolve().parents[1]
WORKER_REPS = 3  # each worker's figure is its best of these: the load on a shared machine only adds
SCENARIOS = ("circle", "wrist_singularity", "tool_frame")  # tool_frame: a turning tool


def parts(st: Setup, done: after_run.Stepped, before: Setup) -> dict[str, Callable[[], object]]:
    """The parts of `finish` on the run `st` (its buffers filled by `finish` once), and the
    whole `finish` on copies of `before` (the run as the steps left it)."""
    buf, n, m = st.buf, done.n, st.arm.model
    labels = [collision.pair_label(m, a, b) for a, b in collision.checked_pairs(m)]
    clearance, per_pair = collision.Distances(m).sweep(buf.q[:n])
    safety = st.scenario.collision.safety_distance - st.scenario.checks.clearance_tolerance

    def whole() -> None:
        after_run.finish(dataclasses.replace(before, buf=copy.deepcopy(before.buf), info=copy.deepcopy(before.info)), done)

    return {
        "path deviation": lambda: after_run.derive_path_deviation(buf, st.path_p, st.path_quat),
        "measures of J": lambda: after_run.derive_measures(buf, st.arm.kin),
        "collision sweep": lambda: collision.Distances(m).sweep(buf.q[:n]),
        "contacts, near": lambda: (collision.contacts(buf.t[:n], per_pair, labels),
                                   verdicts.near_contacts(buf.t[:n], clearance, per_pair, labels, safety)),
        "branch check": lambda: after_run._branch_changes(st, buf),
        "finish (whole)": whole,  # includes deep-copying the buffers (a few ms)
    }


def measure(name: str, reps: int) -> tuple[str, dict[str, list[float]]]:
    """(a heading, each part's `reps` times [s]) on scenario `name`, the parts round-robin."""
    st = loop.prepare(scenario.load(name), None, None)
    done = loop.steps(st)
    before = dataclasses.replace(st, buf=copy.deepcopy(st.buf), info=copy.deepcopy(st.info))
    after_run.finish(st, done)
    cases = parts(st, done, before)
    times: dict[str, list[float]] = {k: [] for k in cases}
    for _ in range(reps):
        for k, f in cases.items():
            t0 = time.perf_counter()
            f()
            times[k].append(time.perf_counter() - t0)
    return f"{name}: {done.n} steps, path of {len(st.path_p)} samples, {len(collision.checked_pairs(st.arm.model))} pairs", times


def cli_time(tree: Path) -> float:
    """Wall time [s] of `rrc run circle --no-record` from `tree`'s controller, in a subprocess."""
    env = dict(os.environ, MUJOCO_GL="disable")
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-m", "controller", "run", "circle", "--no-record"], check=True,
                   capture_output=True, env=env, cwd=tree)
    return time.perf_counter() - t0


def alone(reps: int, cli_reps: int) -> None:
    for name in SCENARIOS:
        head, times = measure(name, reps)
        print(f"\n{head}\n  {'part':<18}{'median [ms]':>12}{'first [ms]':>12}")
        for k, ts in times.items():
            print(f"  {k:<18}{np.median(ts) * 1e3:12.2f}{ts[0] * 1e3:12.2f}")
    ts = [cli_time(ROOT) for _ in range(cli_reps)]
    print(f"\nrrc run circle --no-record (subprocess): median {np.median(ts):.3f} s over {cli_reps} "
          f"(min {min(ts):.3f}, max {max(ts):.3f})")


def against(ref: str, rounds: int) -> None:
    """`ref`'s tree (git archive) against this one: each round runs one worker process per tree
    (every part WORKER_REPS times on every scenario, its best kept) and `rrc run circle --no-record` once per tree, in turn."""
    with tempfile.TemporaryDirectory() as tmp:
        old = Path(tmp)
        archive = subprocess.run(["git", "-C", str(ROOT), "archive", ref], check=True, capture_output=True).stdout
        subprocess.run(["tar", "-x", "-C", str(old)], input=archive, check=True)
        shutil.copy(Path(__file__), old / "benchmarks" / Path(__file__).name)  # ref may predate this script
        trees = {ref: old, "this tree": ROOT}
        got: dict[str, list[dict[str, dict[str, list[float]]]]] = {k: [] for k in trees}
        cli: dict[str, list[float]] = {k: [] for k in trees}
        for r in range(rounds):
            for k, tree in list(trees.items())[::1 if r % 2 == 0 else -1]:  # ABBA: a drift of load cancels
                out = subprocess.run([sys.executable, str(tree / "benchmarks" / Path(__file__).name), "--worker"],
                                     check=True, capture_output=True, text=True, cwd=tree).stdout
                got[k].append(json.loads(out.splitlines()[-1]))
                cli[k].append(cli_time(tree))
    a, b = trees
    print(f"medians over {rounds} rounds [ms]; ratio: the median over rounds of this tree / {ref}")
    for name in SCENARIOS:
        print(f"\n{got[b][0][name]['head'][0]}\n  {'part':<18}{ref:>12}{'this tree':>12}{'ratio':>8}")
        for part in got[b][0][name]:
            if part == "head":
                continue
            x, y = (np.array([r[name][part][0] for r in got[k]]) for k in (a, b))
            print(f"  {part:<18}{np.median(x) * 1e3:12.2f}{np.median(y) * 1e3:12.2f}{np.median(y / x):8.2f}")
    x, y = np.array(cli[a]), np.array(cli[b])
    print(f"\nrrc run circle --no-record (subprocess) [s]: {ref} {np.median(x):.3f}, this tree {np.median(y):.3f}, "
          f"ratio {np.median(y / x):.2f}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--reps", type=int, default=9)
    ap.add_argument("--cli-reps", type=int, default=7)
    ap.add_argument("--against", metavar="REF", help="a git ref to compare with, round by round (--reps rounds)")
    ap.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)  # one round, as JSON
    a = ap.parse_args()
    if a.worker:
        out: dict[str, Any] = {}
        for name in SCENARIOS:
            head, times = measure(name, WORKER_REPS)
            out[name] = {"head": [head], **{k: [min(v)] for k, v in times.items()}}
        print(json.dumps(out))
        return
    print(f"controller from {Path(controller.__file__).parent}, load average {os.getloadavg()[0]:.1f}")
    if a.against:
        against(a.against, a.reps)
    else:
        alone(a.reps, a.cli_reps)


if __name__ == "__main__":
    main()
