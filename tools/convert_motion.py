#!/usr/bin/env python
"""Convert a BONES-SEED G1 CSV into the project's motion .npz (preconditioned, with velocities).

    python tools/convert_motion.py in.csv out.npz [--fps 120] [--height ground|body|balanced|lift|constant|none]
                                                  [--hand-carry S] [--slow START END FACTOR]

Prints frames, duration, root height at start and end, the lowest body point over the motion
before and after the height correction, the final foot clearance, the joint-limit clipping count,
with ``--height body`` how far the arms moved to keep the hands out of the floor (``balanced``:
also how far the root moved to put the centre of mass over both feet),
what holds the corrected reference up (frames touching the floor with nothing, or the hands alone)
and how long its centre of mass is outside the feet's support while only the feet touch, and outside
the limbs' support while the limbs alone hold the body up.
``--slow`` plays [START, END] [s] of the corrected clip FACTOR times slower
(:func:`standup.motion.authoring.timing.slow_segment`), for example a fast rise.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from standup.motion import read_bones_csv  # noqa: E402
from standup.motion.bones import HEIGHT_MODES, default_model  # noqa: E402
from standup.motion.authoring.checks import (feet_balance, floor_slide, floor_support, format_balance,  # noqa: E402
                                            format_limbs_balance, format_slide, format_support, limbs_balance)
from standup.motion.authoring.retarget import format_balance_fix, format_lift  # noqa: E402
from standup.motion.authoring.timing import slow_segment  # noqa: E402

HANDS_ONLY_HINT_S = 0.25  # [s] a longer hands-only stretch prints a hint to use --height body


def summary(info: dict) -> str:
    return "\n".join([
        f"frames {info['frames']} at {info['fps']:g} fps, duration {info['duration']:.3f} s",
        f"root height start {info['root_z_first']:.4f} m, end {info['root_z_last']:.4f} m",
        f"lowest body point over the motion: {info['min_clearance_before']:+.4f} m before the height correction "
        f"(frame {info['min_clearance_frame_before']}), {info['min_clearance_after']:+.4f} m after",
        f"final foot clearance {info['final_foot_clearance_before']:+.4f} m -> "
        f"{info['final_foot_clearance_after']:+.4f} m (height={info['height_mode']}, "
        f"dz {info['dz_min']:+.4f}..{info['dz_max']:+.4f} m)",
        f"joint values clipped to the limits: {info['joint_values_clipped']}",
    ])


def check_output_path(src: Path, out: Path) -> str | None:
    """Why ``out`` cannot be written (None if it can): it must be an .npz and not the input itself."""
    if out.suffix.lower() != ".npz":
        return f"the output {out} must end in .npz (a motion .npz; the input {src} is not overwritten)"
    if out.resolve() == src.resolve():
        return f"the output {out} is the input {src}: give another file name"
    return None


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("csv", type=Path)
    ap.add_argument("out", type=Path)
    ap.add_argument("--fps", type=float, default=None, help="frame rate [Hz] (default: the time column, else 120)")
    ap.add_argument("--height", choices=HEIGHT_MODES, default="ground")
    ap.add_argument("--hand-carry", type=float, default=0.0, metavar="S",
                    help="--height body/balanced: carry the arm fix from frame to frame with time constant S [s] "
                         "(0, default: each frame from the clip's angles, the shipped clip policies' reference; "
                         "0.1 keeps the authors' clip's right arm from swinging at 10.8 rad/s at 4.57 s)")
    ap.add_argument("--root-pos-scale", type=float, default=0.01, help="file units -> m (default 0.01: cm)")
    ap.add_argument("--slow", type=float, nargs=3, metavar=("START", "END", "FACTOR"), default=None,
                    help="play [START, END] s FACTOR times slower (after the height correction)")
    args = ap.parse_args(argv)
    bad_out = check_output_path(args.csv, args.out)
    if bad_out:
        print(f"error: {bad_out}", file=sys.stderr)
        return 2
    model = default_model()
    try:
        motion, info = read_bones_csv(args.csv, model, fps=args.fps, height=args.height,
                                      root_pos_scale=args.root_pos_scale, hand_carry_s=args.hand_carry)
        if args.slow is not None:
            before = motion.duration
            motion = slow_segment(motion, model, *args.slow)
    except (ValueError, FileNotFoundError) as e:  # MotionFormatError is a ValueError
        print(f"error: {e}", file=sys.stderr)
        return 2
    motion.save(args.out)
    print(f"wrote {args.out}")
    print(summary(info))
    if info["hands"] is not None:
        print(format_lift(info["hands"]))
    if info["balance"] is not None:
        print(format_balance_fix(info["balance"]))
    if args.slow is not None:
        print(f"slowed x{args.slow[2]:g} over {args.slow[0]:g}-{args.slow[1]:g} s: duration {before:.3f} -> "
              f"{motion.duration:.3f} s")
    support = floor_support(motion, model)
    print(format_support(support))
    if support["longest_hands_only_s"] > HANDS_ONLY_HINT_S and args.height not in ("body", "balanced"):
        print(f"warning: the reference rests on the hands alone for {support['longest_hands_only_s']:.2f} s: a hand "
              "below the floor set the height; --height body grounds the body and bends that arm onto the floor")
    print(format_balance(feet_balance(motion, model)))
    print(format_limbs_balance(limbs_balance(motion, model)))
    print(format_slide(floor_slide(motion, model)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
