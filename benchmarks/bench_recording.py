"""What recording costs: `rrc run` with a recording vs `--no-record`, in process.

For each scenario, REPS times, interleaved: the run alone (sim.run + metrics.summary, what
`--no-record` does) and the run followed by recording.write. Prints the medians of wall time
and of process CPU time (all threads: rerun encodes and writes on its own threads) and their
ratios (target: at most 1.15). CPU time is the steadier number on a shared machine.
`import rerun` is a one-off cost of the process, not of the recording's size; it is measured
once and printed separately.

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
    print(f"{'scenario':<22}{'steps':>7}{'run [ms]':>10}{'write [ms]':>12}{'ratio':>7}"
          f"{'run cpu [ms]':>14}{'write cpu [ms]':>16}{'cpu ratio':>11}")
    worst = 0.0
    for name in args.scenarios:
        scn = scenario.load(name)
        plain, writes, plain_cpu, writes_cpu = [], [], [], []
        for rep in range(args.reps):
            t, c = time.perf_counter(), time.process_time()
            info, buf = sim.run(scn)
            summ = metrics.summary(info, buf)
            plain.append(time.perf_counter() - t)
            plain_cpu.append(time.process_time() - c)
            t, c = time.perf_counter(), time.process_time()
            recording.write(out, info, buf, summ)
            writes.append(time.perf_counter() - t)
            writes_cpu.append(time.process_time() - c)
        mp, mw = statistics.median(plain), statistics.median(writes)
        cp, cw = statistics.median(plain_cpu), statistics.median(writes_cpu)
        worst = max(worst, 1 + cw / cp)
        print(f"{name:<22}{buf.n:>7}{mp * 1e3:>10.1f}{mw * 1e3:>12.1f}{1 + mw / mp:>7.3f}"
              f"{cp * 1e3:>14.1f}{cw * 1e3:>16.1f}{1 + cw / cp:>11.3f}")
    print(f"worst cpu ratio {worst:.3f} (target <= 1.15): {'OK' if worst <= 1.15 else 'OVER'}")
    out.unlink(missing_ok=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
