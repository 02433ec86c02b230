"""Cost of the work after the control loop (`controller/sim/after_run.py::finish`), part by part.

    python benchmarks/bench_after_run.py              # about half a minute
    python benchmarks/bench_after_run.py --reps 5 --cli-reps 3

For circle and wrist_singularity (their own solvers), the steps run once; then each part of
`finish` runs `--reps` times, the parts round-robin (one repetition of each in turn, so a change
of load on the machine touches them all alike): the distance to the path (position and
orientation), the measures of J (singular values and factors), the collision sweep (a new
`Distances` and its `sweep`), the contact and near-contact lists, the branch check, and the whole
`finish` on a fresh copy of the buffers. Figures: the median [ms] and the first repetition's
(what a single `rrc run` pays). Last, the wall time of `rrc run circle --no-record` in a
subprocess (median of `--cli-reps`, the interpreter's start and imports included).
"""

from __future__ import annotations

import argparse
import copy
import dataclasses
import os
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np

import controller
from controller import scenario
from controller.sim import after_run, collision, loop, verdicts
from controller.sim.setup import Setup

ROOT = Path(__file__).resolve().parents[1]
SCENARIOS = ("circle", "wrist_singularity")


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


def bench_scenario(name: str, reps: int) -> None:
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
    print(f"\n{name}: {done.n} steps, path of {len(st.path_p)} samples, {len(collision.checked_pairs(st.arm.model))} pairs")
    print(f"  {'part':<18}{'median [ms]':>12}{'first [ms]':>12}")
    for k, ts in times.items():
        print(f"  {k:<18}{np.median(ts) * 1e3:12.2f}{ts[0] * 1e3:12.2f}")


def bench_cli(reps: int) -> None:
    args = [sys.executable, "-m", "controller", "run", "circle", "--no-record"]
    env = dict(os.environ, MUJOCO_GL="disable")
    ts = []
    for _ in range(reps):
        t0 = time.perf_counter()
        subprocess.run(args, check=True, capture_output=True, env=env, cwd=ROOT)  # this tree's controller
        ts.append(time.perf_counter() - t0)
    print(f"\nrrc run circle --no-record (subprocess): median {np.median(ts):.3f} s over {reps} "
          f"(min {min(ts):.3f}, max {max(ts):.3f})")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--reps", type=int, default=9)
    ap.add_argument("--cli-reps", type=int, default=7)
    a = ap.parse_args()
    print(f"controller from {Path(controller.__file__).parent}, load average {os.getloadavg()[0]:.1f}")
    for name in SCENARIOS:
        bench_scenario(name, a.reps)
    bench_cli(a.cli_reps)


if __name__ == "__main__":
    main()
