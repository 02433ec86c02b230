"""Cost of path timing's plan (issue 25: a 60 s path plans in at most 2 s).

    python benchmarks/bench_plan.py            # wrist_singularity's line back and forth twelve times
    python benchmarks/bench_plan.py --reps 5

The path: wrist_singularity's start and its 0.3 m line through the wrist singularity, back and
forth twelve times at 4.8 s each (58 s nominal), made here from the bundled file. Printed: the
median and the first of `--reps` plans (timing.law.plan through sim.setup.prepare, its cache
cleared each time; the first also imports toppra), the step's table made from it before the
loop (timing.step.PathStep: the union table and the lead's terms along the joint path), and
`rrc plan`'s report (studies.plan).
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np

from controller import scenario
from controller.scenario import resources
from controller.sim.arm import STATE_COLUMNS
from controller.sim.control import ControlLaw
from controller.sim.setup import prepare
from controller.studies import plan
from controller.timing import law
from controller.timing import step as path_step


def long_path(folder: Path, turns: int = 12, leg: float = 4.8) -> Path:
    """wrist_singularity's file with its segments replaced by `turns` legs of its line, each
    `leg` [s], alternately forward and back."""
    text = (resources.scenarios_dir() / "wrist_singularity.toml").read_text()
    head = text.split("[[segments]]")[0].replace('name = "wrist_singularity"', 'name = "wrist_back_and_forth"')
    segs = ['[[segments]]\ntype = "hold"\nduration = 0.2\n']
    for i in range(turns):
        y = 0.3 if i % 2 == 0 else -0.3
        segs.append(f'[[segments]]\ntype = "line"\nby = [0.0, {y}, 0.0]\nduration = {leg}\nprofile = "quintic"\n')
    segs.append('[[segments]]\ntype = "hold"\nduration = 0.2\n')
    path = folder / "wrist_back_and_forth.toml"
    path.write_text(head + "\n".join(segs))
    return path


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--reps", type=int, default=3)
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        scn = scenario.load(long_path(Path(tmp)), {"controller.timing": '"path"'})
        plans, tables, reports = [], [], []
        for _ in range(args.reps):
            law._CACHE.clear()
            t0 = time.perf_counter()
            st = prepare(scn)
            t1 = time.perf_counter()
            assert st.plan is not None
            m, q = st.arm.model, st.arm.state[slice(*STATE_COLUMNS["q"])]
            ctl = ControlLaw(10.0, 10.0, np.zeros(3), np.array([1.0, 0.0, 0.0, 0.0]))
            servo = path_step.Servo(m, m.actuator_gainprm[:6, 0].copy(), m.dof_damping[:6].copy())
            path_step.PathStep(st.plan, st.limits.velocity, st.limits.acceleration, 10.0, st.dt, q=q, e=ctl.e,
                               qdot=np.zeros(6), twist=ctl.twist_scaled, servo=servo)
            t2 = time.perf_counter()
            rep = plan.report(scn)
            t3 = time.perf_counter()
            plans.append(t1 - t0)
            tables.append(t2 - t1)
            reports.append(t3 - t2)
    assert st.plan is not None and rep.bound_duration_s is not None
    print(f"path: {st.trajectory.duration:.1f} s nominal, planned {st.plan.duration:.2f} s, bound {rep.bound_duration_s:.2f} s")
    print(f"plan (prepare):  median {np.median(plans):.2f} s, first {plans[0]:.2f} s  (target <= 2 s)")
    print(f"step table:      median {np.median(tables):.2f} s, first {tables[0]:.2f} s  (made before the run's loop)")
    print(f"rrc plan report: median {np.median(reports):.2f} s, first {reports[0]:.2f} s")


if __name__ == "__main__":
    main()
