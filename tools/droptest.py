"""Floor drop test: a sphere (and the standing robot) dropped onto hard / soft / custom floors.

  python tools/droptest.py                          # hard and soft
  python tools/droptest.py floor=soft               # same tables; soft is among them
  python tools/droptest.py --floor hard --solref 0.1 1 --solimp 0 0.95 0.02   # custom floor too
  python tools/droptest.py --out runs/droptest --warp --no-robot
Prints Markdown tables (max / resting penetration, analytic resting penetration of the frictionless
sphere contact, foot penetration of the standing robot, floor-parameter check of the foot
contacts) and writes <out>/droptest.png (penetration vs time) and <out>/droptest.md.
Arguments may also be written key=value (floor=soft, solref=0.1,1, out=dir).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))


def hydra_style(argv: list[str]) -> list[str]:
    """key=value tokens -> --key value(s): floor=soft, solref=0.1,1 or solref=[0.1,1]."""
    out = []
    for a in argv:
        if "=" in a and not a.startswith("-"):
            k, v = a.split("=", 1)
            out += [f"--{k.replace('_', '-')}", *[x for x in v.strip("[]").split(",") if x]]
        else:
            out.append(a)
    return out


def parse(argv=None):
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--floor", default=None, help="preset: hard | soft (default: both)")
    p.add_argument("--solref", type=float, nargs=2, default=None, metavar=("TIMECONST", "DAMPRATIO"))
    p.add_argument("--solimp", type=float, nargs="+", default=None, metavar="X", help="dmin dmax width [mid power]")
    p.add_argument("--out", default="runs/droptest", help="output folder")
    p.add_argument("--warp", action="store_true", help="also drop the sphere with MuJoCo Warp (CPU: ~40 s first compile)")
    p.add_argument("--device", default="auto", help="Warp device for --warp (auto | cpu | cuda:0)")
    p.add_argument("--no-robot", action="store_true", help="sphere only")
    return p.parse_args(hydra_style(sys.argv[1:] if argv is None else argv))


def main(argv=None):
    args = parse(argv)
    from standup.sim import droptest as D
    from standup.sim import floor as F

    floors = [F.hard(), F.soft()]
    if args.solref is not None or args.solimp is not None:
        custom = D.floor_from(args.floor, args.solref, args.solimp)  # the preset's values where not given
        floors.append(custom)
    elif args.floor is not None:
        F.preset(args.floor)  # validates the name; hard and soft are always shown side by side
    spheres, robots = D.run_droptest(floors, robot=not args.no_robot)
    if args.warp:
        spheres += [D.drop_sphere(f, backend="warp", device=args.device) for f in floors]
    text = "## Sphere drop (r = 0.1 m, 10 kg, from 0.3 m, condim 1)\n\n" + D.sphere_table(spheres)
    if robots:
        text += ("\n\n## Standing robot (stand keyframe + 3 cm, PD pose, root pinned to a vertical slide)\n\n"
                 + D.robot_table(robots))
    print(text)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "droptest.md").write_text(text + "\n")
    png = D.plot_droptest(spheres + robots, out / "droptest.png")
    print(f"\nwrote {png} and {out / 'droptest.md'}")


if __name__ == "__main__":
    main()
