"""Roll a trained policy out and write metrics.json, plots, a snapshot strip and a video.

  python tools/play.py                                   # shipped g1_soft policy, default motion, CPU or GPU
  python tools/play.py checkpoint=logs/g1_hard/<run> floor=soft
  python tools/play.py checkpoint=policies/g1_soft_default.pt num_envs=1000 noise=train video=false
  python tools/play.py checkpoint=... noise_q=0.05 noise_qd=0.2 num_envs=2000   # stronger noise
  python tools/play.py checkpoint=none floor=hard          # no policy: PD tracks the reference (baseline)
  python tools/play.py checkpoint=... stochastic=true num_envs=64   # actions sampled as in training
  python tools/play.py checkpoint=... start_frame=600      # start from reference frame 600 (default 0)
Keys: checkpoint, out, num_envs, device, noise (none|train), noise_q, noise_qd, stochastic, start_frame, video, snapshots,
label, save_rollout, plots, seed, task (with checkpoint=none), floor (hard|soft), motion,
and any env.* key of the task config.
"""

from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from omegaconf import OmegaConf  # noqa: E402


def main(argv=None):
    argv = sys.argv[1:] if argv is None else argv
    if any(a in ("-h", "--help") for a in argv):
        print(__doc__)
        return
    bad = [a for a in argv if "=" not in a]
    if bad:
        raise SystemExit(f"play.py takes key=value arguments, got {bad}\n{__doc__}")
    flat = _flatten(OmegaConf.to_container(OmegaConf.from_dotlist(argv)))  # env.a.b=1 -> {"env.a.b": 1}
    from standup.eval.play_job import run

    run(**flat)


def _flatten(d, prefix=""):
    out = {}
    for k, v in d.items():
        key = f"{prefix}{k}"
        if isinstance(v, dict):
            out.update(_flatten(v, key + "."))
        else:
            out[key] = v
    return out


if __name__ == "__main__":
    main()
