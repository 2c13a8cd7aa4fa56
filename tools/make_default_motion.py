#!/usr/bin/env python
"""Synthesise the project's licence-clean stand-up reference(s) from key poses and check them.

    python tools/make_default_motion.py                 # motions/keyposes_supine.yaml -> motions/default_standup.csv
    python tools/make_default_motion.py --check         # ... then the kinematic report and a PD-tracking run
    python tools/make_default_motion.py --all [--check] # every shipped synthesised motion (default + roll)
    python tools/make_default_motion.py --config motions/keyposes_roll.yaml --out motions/roll_standup.csv

The CSV uses the BONES-SEED layout (cm, deg, extrinsic XYZ Euler), so ``load_motion`` reads it
through the same loader as a BONES-SEED clip.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from standup.motion import read_bones_csv  # noqa: E402
from standup.motion.bones import default_model  # noqa: E402
from standup.motion.authoring.checks import (floor_slide, format_limbs_balance, format_pd, format_slide,  # noqa: E402
                                             kinematic_report, limbs_balance, pd_tracking)
from standup.motion.kinematics import quat_to_euler_xyz  # noqa: E402
from standup.motion.authoring.synth import SHIPPED, make_motion_file  # noqa: E402
from standup.paths import MOTIONS  # noqa: E402


def key_table(info: dict, heading_deg: float = -90.0) -> str:
    lines = ["key pose      t [s]  root z [m]  roll/pitch/yaw (heading frame) [deg]"]
    for name, q in info["key_qpos"].items():
        rpy = np.degrees(quat_to_euler_xyz(q[3:7])) - np.array([0, 0, heading_deg])
        lines.append(f"{name:12s} {info['key_times'][name]:6.2f}  {q[2]:10.4f}  {np.round(rpy, 1).tolist()}")
    return "\n".join(lines)


def report(path: Path, info: dict, check: bool) -> None:
    model = default_model()
    motion, load = read_bones_csv(path, model)
    print(f"{path.name}: {motion.num_frames} frames at {motion.fps:g} fps ({motion.duration:.3f} s); loader height "
          f"correction dz {load['dz_min']:+.4f}..{load['dz_max']:+.4f} m")
    rep = kinematic_report(motion, model, weight_bearing_from=info["planted_from"])
    for k, v in rep.items():
        print(f"  {k:26s} {v:.5g}" if isinstance(v, float) else f"  {k:26s} {v}")
    print(format_slide(floor_slide(motion, model)))
    print(format_limbs_balance(limbs_balance(motion, model)))
    if any(info.get("no_slip_shift", [])):
        dx, dy = info["no_slip_shift"]
        print(f"rolling without slipping (key-pose option no_slip): the root travels {dx:+.3f} m x, {dy:+.3f} m y "
              f"({(dx * dx + dy * dy) ** 0.5:.3f} m) more than the key poses place it")
    if info["hand_error"]:
        print("hands held on the floor (key-pose option hands), farthest off their spots: " + ", ".join(
            f"{n} {e * 1000:.0f} mm" for n, e in info["hand_error"].items()))
    if check:
        t0 = time.time()
        res = pd_tracking(motion, build_model_hard())
        print(f"PD tracking (CPU MuJoCo, hard floor, frame skip 8, {res['sim_time']:.1f} s simulated in "
              f"{time.time() - t0:.1f} s):")
        print(format_pd(res))


def build_model_hard():
    from standup.sim.floor import hard
    from standup.sim.scene import build_model
    return build_model(hard())


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--config", type=Path, default=MOTIONS / "keyposes_supine.yaml")
    ap.add_argument("--out", type=Path, default=MOTIONS / "default_standup.csv")
    ap.add_argument("--all", action="store_true", help="regenerate every shipped synthesised motion "
                    "(" + ", ".join(out for _, out in SHIPPED) + "); ignores --config/--out")
    ap.add_argument("--check", action="store_true", help="also run the kinematic report and open-loop PD tracking")
    args = ap.parse_args(argv)
    jobs = [(MOTIONS / c, MOTIONS / o) for c, o in SHIPPED] if args.all else [(args.config, args.out)]
    for config, out in jobs:
        t0 = time.time()
        info = make_motion_file(config, out)
        print(f"wrote {out} ({info['frames']} frames) from {config} in {time.time() - t0:.1f} s")
        print(key_table(info))
        report(out, info, args.check)
    return 0


if __name__ == "__main__":
    sys.exit(main())
