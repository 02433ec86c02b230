"""The numbers and the figure of docs/path-timing.md and the README's "Through a singularity
without leaving the path":

    python docs/make_path_timing.py                 # the table, every solver, three scenarios
    python docs/make_path_timing.py --figure docs/path_timing.png

Each run is `rrc run SCENARIO --solver S --set controller.timing=clock|path` at the scenario's
defaults; the bound is `rrc plan SCENARIO`'s.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np

from controller import scenario, sim, solvers
from controller.studies import plan
from controller.summary import metrics

SCENARIOS = ("wrist_singularity", "shoulder_singularity", "boundary_reach")


def run(name: str, solver: str, timing: str) -> tuple[object, object, dict[str, object]]:
    scn = scenario.load(name, {"controller.timing": timing}, solver=solver)
    info, buf = sim.run(scn)
    return info, buf, metrics.summary(info, buf)


def table(names: list[str], solver_names: list[str]) -> None:
    print(f"{'scenario':<21} {'solver':<19} {'timing':<6} {'path dev':>9} {'rot dev':>9} {'duration':>9} {'bound':>7} "
          f"{'allowed':>8} {'qdot cmd':>9} {'qdot meas':>9} {'qddot':>8}")
    print(f"{'':<21} {'':<19} {'':<6} {'[mm]':>9} {'[mrad]':>9} {'[s]':>9} {'[s]':>7} {'[s]':>8} {'[rad/s]':>9} "
          f"{'[rad/s]':>9} {'[rad/s2]':>8}")
    for name in names:
        rep = plan.report(scenario.load(name))
        bound = rep.bound_duration_s
        allowed = None if bound is None else bound + 0.5 * (bound - rep.nominal_duration_s) + 0.05
        for solver in solver_names:
            for timing in ("clock", "path"):
                _, _, s = run(name, solver, timing)
                b = "-" if bound is None else f"{bound:.3f}"
                a = "-" if allowed is None else f"{allowed:.3f}"
                done = "" if s["completed"] else "  (stopped)"
                print(f"{name:<21} {solver:<19} {timing:<6} {s['path_deviation_max_m'] * 1e3:9.3f} "
                      f"{s['path_rot_deviation_max_rad'] * 1e3:9.3f} {s['duration_s']:9.3f} {b:>7} {a:>8} "
                      f"{s['qdot_peak_rad_s']:9.3f} {s['qdot_measured_peak_rad_s']:9.3f} {s['qddot_peak_rad_s2']:8.2f}{done}")


def figure(path: Path, solver: str = "dls-sigma") -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    name = "wrist_singularity"
    rep = plan.report(scenario.load(name))
    fig, ax = plt.subplots(3, 1, figsize=(7.5, 6.4), sharex=True, constrained_layout=True)
    for timing, color in (("clock", "#d62728"), ("path", "#1f77b4")):
        info, buf, s = run(name, solver, timing)
        n = buf.n
        t = buf.t[:n]
        label = (f"{timing} timing: {s['path_deviation_max_m'] * 1e3:.3g} mm, "
                 f"{s['path_rot_deviation_max_rad'] * 1e3:.3g} mrad off the path, {s['duration_s']:.2f} s")
        ax[0].plot(t, buf.path_error[:n] * 1e3, color=color, label=label)
        ax[1].plot(t, buf.s_dot[:n], color=color, label=f"{timing} timing")
        ax[2].plot(t, np.abs(buf.qdot_cmd[:n]).max(axis=1), color=color, label=f"{timing} timing")
    ax[0].set_ylabel("distance to the\npath [mm]")
    ax[0].legend(fontsize=8, loc="upper left")
    ax[1].set_ylabel("s_dot [-]")
    ax[1].axvline(rep.bound_duration_s or 0.0, color="0.5", ls="--", lw=1)
    ax[1].text(rep.bound_duration_s or 0.0, 0.5, f"bound {rep.bound_duration_s:.2f} s ", fontsize=8, color="0.3", ha="right")
    ax[2].axhline(np.pi, color="0.5", ls=":", lw=1)
    ax[2].set_ylabel("fastest joint\n|qdot_cmd| [rad/s]")
    ax[2].set_xlabel("t [s]")
    fig.suptitle(f"{name}, {solver} at its defaults: clock timing against path timing", fontsize=10)
    fig.savefig(path, dpi=110)
    print(f"wrote {path}")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--figure", type=Path, help="write the README's figure here (PNG)")
    ap.add_argument("--scenarios", default=",".join(SCENARIOS))
    ap.add_argument("--solvers", default=",".join(solvers.names()))
    args = ap.parse_args()
    if args.figure:
        figure(args.figure)
    else:
        table(args.scenarios.split(","), args.solvers.split(","))
    return 0


if __name__ == "__main__":
    sys.exit(main())
