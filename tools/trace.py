"""Where a played rollout leaves its reference: the policy's pelvis, uprightness, feet and centre of mass beside
the reference's, every few tenths of a second (logic: standup/eval/trace.py).

  python tools/trace.py logs/study/roll_seed1/play_g1_hard                    # every 0.24 s, world 0
  python tools/trace.py logs/play/<run> --every 0.1 --start 4 --end 6 --world 3
The robot model is the G1 of assets/ (forward kinematics only: the floor and collision settings do not matter).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("rollout", type=Path, help="a play folder holding rollout.npz, or the file")
    p.add_argument("--world", type=int, default=0)
    p.add_argument("--every", type=float, default=0.24, help="seconds between rows")
    p.add_argument("--start", type=float, default=0.0)
    p.add_argument("--end", type=float, default=None, help="default: the rollout's last step")
    a = p.parse_args(sys.argv[1:] if argv is None else argv)
    path = a.rollout / "rollout.npz" if a.rollout.is_dir() else a.rollout
    if not path.is_file():
        p.error(f"{path}: no such file (tools/play.py writes rollout.npz into its folder)")

    from standup.eval.record import Rollout
    from standup.eval.trace import format_table, trace
    from standup.sim.floor import FloorCfg
    from standup.sim.robot import RobotCfg
    from standup.sim.scene import RobotIndex, build_robot_model

    r = Rollout.load(path)
    robot = RobotCfg()
    m = build_robot_model(FloorCfg(), robot)
    idx = RobotIndex.from_model(m, robot)
    try:
        rows = trace(r, m, idx.pelvis_body, idx.foot_bodies, world=a.world, every=a.every, start=a.start, end=a.end)
    except (ValueError, IndexError) as e:
        p.error(str(e))
    print(f"{path}: {r.label or 'rollout'}, world {a.world} of {r.num_worlds}, {r.num_steps} steps of {r.dt:g} s")
    print(format_table(rows))


if __name__ == "__main__":
    main()
