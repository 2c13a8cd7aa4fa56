"""Re-make the plots, snapshot strip and video of a play folder from its rollout.npz
(e.g. for a rollout recorded on a GPU machine without matplotlib or GL).

  python tools/replot.py logs/play/<run> [--no-video] [--snapshots 6]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("folder", type=Path)
    p.add_argument("--no-video", action="store_true")
    p.add_argument("--snapshots", type=int, default=6)
    a = p.parse_args(argv)

    from standup.eval import plots
    from standup.eval.record import Rollout
    from standup.eval.render import RenderUnavailable, render_snapshots, render_video
    from standup.sim.floor import FloorCfg
    from standup.sim.scene import build_model

    r = Rollout.load(a.folder)
    written = plots.plot_all(r, a.folder)
    m = build_model(FloorCfg(name=str(r.floor_name or "hard"), solref=list(map(float, r.floor_solref)),
                             solimp=list(map(float, r.floor_solimp))))
    q = r.qpos[:, 0]
    try:
        if a.snapshots:
            times = [r.t[-1] * k / (a.snapshots - 1) for k in range(a.snapshots)]
            written.append(render_snapshots(m, q, times, a.folder / "snapshots.png", dt=r.dt))
        if not a.no_video:
            written.append(render_video(m, q, a.folder / "standup.mp4", dt=r.dt))
    except RenderUnavailable as e:
        print(f"[replot] no video/snapshots: {e}")
    print("[replot] wrote " + ", ".join(map(str, written)))


if __name__ == "__main__":
    main()
