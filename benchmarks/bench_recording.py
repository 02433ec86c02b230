"""What recording costs: `rrc run` with a recording vs `--no-record`, in process.

For each scenario, REPS times: the run alone (sim.run + metrics.summary, what `--no-record`
does) and the run followed by recording.write. Prints the medians and their ratio (target:
at most 1.15). `import rerun` is a one-off cost of the process, not of the recording's size;
it is measured once and printed separately, as is the first (cold) write.

    /tmp/venv/bin/python benchmarks/bench_recording.py [--reps 7] [scenario ...]
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from controller import metrics, scenario, sim  # noqa: E402


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("scenarios", nargs="*", default=["circle", "wrist_singularity", "boundary_reach"])
    ap.add_argument("--reps", type=int, default=7)
    args = ap.parse_args()

    t0 = time.perf_counter()
    import rerun  # noqa: F401

    from controller import recording
    t_import = time.perf_counter() - t0
    print(f"import rerun + controller.recording: {t_import * 1e3:.0f} ms (once per process)")
    out = Path(tempfile.mkdtemp()) / "bench.rrd"
    print(f"{'scenario':<22}{'steps':>7}{'run [ms]':>11}{'run+rec [ms]':>14}{'write [ms]':>12}{'ratio':>8}{'cold write [ms]':>17}")
    worst = 0.0
    for name in args.scenarios:
        scn = scenario.load(name)
        plain, recorded, writes = [], [], []
        cold = None
        for rep in range(args.reps):
            t = time.perf_counter()
            info, buf = sim.run(scn)
            summ = metrics.summary(info, buf)
            plain.append(time.perf_counter() - t)

            t = time.perf_counter()
            info, buf = sim.run(scn)
            summ = metrics.summary(info, buf)
            tw = time.perf_counter()
            recording.write(out, info, buf, summ)
            end = time.perf_counter()
            recorded.append(end - t)
            writes.append(end - tw)
            if cold is None:
                cold = end - tw
        mp, mr, mw = statistics.median(plain), statistics.median(recorded), statistics.median(writes)
        ratio = mr / mp
        worst = max(worst, ratio)
        print(f"{name:<22}{buf.n:>7}{mp * 1e3:>11.1f}{mr * 1e3:>14.1f}{mw * 1e3:>12.1f}{ratio:>8.3f}{(cold or 0) * 1e3:>17.1f}")
    print(f"worst ratio {worst:.3f} (target <= 1.15): {'OK' if worst <= 1.15 else 'OVER'}")
    out.unlink(missing_ok=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
