"""Export a trained policy for a runtime outside the trainer: policy.onnx + policy.pt + policy.json.

  standup-export                                     # the shipped g1_soft policy -> ./g1_soft_default_export/
  standup-export logs/g1_soft/<run> --out exported/  # the run's latest model_<iter>.pt
  standup-export policies/g1_hard_default.pt --out policies/exported/g1_hard_default
  standup-export policies/bones_bal_rsi_g1_soft.pt motion=<clip.csv> env.motion_height=balanced  # as play.py
  standup-export logs/g1_soft/<run> --expected --out exported/  # outputs E[clip(mu + sigma eps)], not mu

policy.onnx (opset 18) and policy.pt (TorchScript) take the raw float32 observation `obs` (1, 255), the
normaliser inside, and return the mean action `actions` (1, 29); policy.json holds the joints, action
rule and limits, PD gains, time steps, observation layout, reference motion (sha256) and floor.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path


def main(argv=None):
    p = argparse.ArgumentParser(prog="standup-export", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("checkpoint", nargs="?", default=None,
                   help="a run folder, a model_<iter>.pt or a shipped policies/<name>.pt (default: g1_soft_default)")
    p.add_argument("--out", type=Path, default=None, help="output folder (default: ./<checkpoint stem>_export)")
    p.add_argument("--expected", action="store_true",
                   help="the networks output the expected clipped action E[clip(mu + sigma eps)] with the policy's "
                        "std sigma, not its mean mu (as play.py expected=true)")
    p.add_argument("overrides", nargs="*", default=[],
                   help="motion=<name or file>, floor=hard|soft, env.<key>=<value> (as for standup-play)")
    a = p.parse_intermixed_args(argv)
    if a.checkpoint and "=" in a.checkpoint:  # only overrides given: the default checkpoint
        a.overrides, a.checkpoint = [a.checkpoint, *a.overrides], None
    from standup.deploy.export import export

    out = a.out or Path(f"{Path(a.checkpoint).stem if a.checkpoint else 'g1_soft_default'}_export")
    try:
        spec = export(a.checkpoint, out, overrides=_overrides(a.overrides), expected=a.expected)
    except (FileNotFoundError, ValueError, KeyError) as e:
        raise SystemExit(f"standup-export: {e}") from None
    print(f"[export] {spec['source']['checkpoint']} (iteration {spec['source']['iteration']}) -> {out}/policy.onnx, "
          f"policy.pt, policy.json; check: {json.dumps(spec['checked'])}")
    return 0


def _overrides(items: list[str]) -> dict:
    from omegaconf import OmegaConf

    from standup.cli.play import _flatten

    bad = [o for o in items if "=" not in o]
    if bad:
        raise SystemExit(f"standup-export: overrides are key=value, got {bad}")
    return _flatten(OmegaConf.to_container(OmegaConf.from_dotlist(items)))


if __name__ == "__main__":
    sys.exit(main())
