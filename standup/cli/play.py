"""Roll a trained policy out and write metrics.json, plots, a snapshot strip and a video.

  standup-play                                           # shipped g1_soft policy, default motion, CPU or GPU
  standup-play checkpoint=logs/g1_hard/<run> floor=soft
  standup-play checkpoint=policies/g1_soft_default.pt num_envs=1000 noise=train video=false
  standup-play checkpoint=... noise_q=0.05 noise_qd=0.2 num_envs=2000   # stronger noise
  standup-play checkpoint=none floor=hard                # no policy: PD tracks the reference (baseline)
  standup-play checkpoint=... stochastic=true num_envs=64   # actions sampled as in training
  standup-play checkpoint=... expected=true              # the executed mean E[clip(mu + sigma eps)], not clip(mu)
  standup-play checkpoint=... start_frame=600            # start from reference frame 600 (default 0)
  standup-play device=cpu steps=20 video=false snapshots=0 plots=false   # a short smoke run
(``python tools/play.py ...`` is the same command.) Arguments are Hydra-style overrides like train.py's:
floor=hard|soft, motion=<name or file>, and any env.* key of the task config (env.floor.solref=[0.05,1]).
"""

from __future__ import annotations

import inspect
import sys

from standup.validate import did_you_mean

# what each key of standup.jobs.play.run means (--help prints them with their defaults)
KEYS = {
    "checkpoint": "run folder, model_<iter>.pt, shipped policies/<name>.pt, or none (PD tracks the reference)",
    "out": "output folder (default logs/play/<checkpoint>_<floor>_<time>)",
    "num_envs": "worlds rolled out at once",
    "device": "auto | cpu | cuda | cuda:N",
    "noise": "none | train (the strongest training reset noise)",
    "noise_q": "joint-position reset noise std [rad] (overrides noise)",
    "noise_qd": "velocity reset noise std (overrides noise)",
    "stochastic": "sample actions as in training instead of the mean",
    "expected": "the mean of the clipped action under the policy's noise, E[clip(mu + sigma eps)], not clip(mu)",
    "start_frame": "reference frame to start from",
    "steps": "policy steps to roll out (default: the whole episode)",
    "video": "write standup.mp4",
    "snapshots": "frames in snapshots.png (0: none)",
    "label": "name in metrics.json and plots",
    "save_rollout": "write rollout.npz (default: with <= 16 worlds)",
    "plots": "write the plots",
    "seed": "torch seed (reset noise, sampled actions)",
    "task": "task with checkpoint=none",
    "floor": "hard | soft: replaces the policy's training floor",
    "motion": "reference motion (name or .csv/.npz) instead of the training one",
}


def known_keys() -> list[str]:
    from standup.jobs.play import run

    params = [p for p, v in inspect.signature(run).parameters.items() if v.kind is not v.VAR_KEYWORD]
    return params + ["floor", "motion"]


def usage() -> str:
    from standup.jobs.play import run

    defaults = {p: v.default for p, v in inspect.signature(run).parameters.items()}
    rows = [f"  {k:13s} {KEYS.get(k, '')}" + (f" (default: {defaults[k]})" if defaults.get(k) not in (None, inspect._empty) else "")
            for k in known_keys()]
    rows.append("  env.<key>     any key of the task's env config, e.g. env.floor.solref=[0.05,1] env.rewards.pose.weight=3")
    return __doc__ + "\nKeys:\n" + "\n".join(rows)


def check_keys(flat: dict) -> None:
    """A mistyped key names the nearest known one instead of failing deep inside the job."""
    keys = known_keys()
    for k in flat:
        if k in keys or k.startswith("env."):
            continue
        raise SystemExit(f"standup-play: unknown key {k!r}.{did_you_mean(k, keys)} (standup-play --help lists the keys)")


def parse(argv) -> dict:
    from omegaconf import OmegaConf

    bad = [a for a in argv if "=" not in a]
    if bad:
        raise SystemExit(f"standup-play takes key=value overrides, got {bad} (standup-play --help lists the keys)")
    flat = _flatten(OmegaConf.to_container(OmegaConf.from_dotlist(list(argv))))  # env.a.b=1 -> {"env.a.b": 1}
    check_keys(flat)
    return flat


def _flatten(d, prefix=""):
    out = {}
    for k, v in d.items():
        key = f"{prefix}{k}"
        if isinstance(v, dict) and key.startswith("env"):
            out.update(_flatten(v, key + "."))
        else:
            out[key] = v
    return out


def main(argv=None):
    argv = sys.argv[1:] if argv is None else argv
    if any(a in ("-h", "--help") for a in argv):
        print(usage())
        return 0
    flat = parse(argv)
    from standup.jobs.play import run

    run(**flat)
    return 0


if __name__ == "__main__":
    sys.exit(main())
