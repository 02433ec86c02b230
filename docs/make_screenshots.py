"""Regenerate the README screenshots with the Rerun viewer itself, headless.

Needs a Vulkan driver; without a GPU, Mesa's software one (Debian: `apt-get install
mesa-vulkan-drivers`), selected with VK_ICD_FILENAMES=/usr/share/vulkan/icd.d/lvp_icd.x86_64.json.
Records the wrist_singularity scenario, opens it in a headless viewer, seeks to TIME (near the
singularity) and saves docs/wrist_3d.png (the 3D view) and docs/manipulability.png (the whole
viewer: 3D beside the manipulability tab).

    VK_ICD_FILENAMES=... python docs/make_screenshots.py [--time 2.45]
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--time", type=float, default=2.45, help="sim_time to show [s]")
    ap.add_argument("--port", type=int, default=9977)
    args = ap.parse_args()
    from rerun.experimental import ViewerClient

    rrd = Path(tempfile.mkdtemp()) / "wrist.rrd"
    subprocess.run([sys.executable, "-m", "controller.cli", "run", "wrist_singularity", "--out", str(rrd)],
                   cwd=ROOT, check=True, stdout=subprocess.DEVNULL)
    rerun_exe = Path(sys.executable).with_name("rerun")
    v = ViewerClient.spawn(headless=True, port=args.port, hide_welcome_screen=True,
                           executable_path=str(rerun_exe) if rerun_exe.exists() else None)
    try:
        v.open([str(rrd)])
        time.sleep(3)  # let the viewer load and lay out
        v.set_time("sim_time", duration=args.time, play_state="paused")
        time.sleep(2)
        views = {x.name: x.view_id for x in v.get_state().views}
        v.save_screenshot(str(ROOT / "docs" / "manipulability.png"))
        v.save_screenshot(str(ROOT / "docs" / "wrist_3d.png"), view_id=views["3D"])
    finally:
        v.quit()
    return 0


if __name__ == "__main__":
    sys.exit(main())
