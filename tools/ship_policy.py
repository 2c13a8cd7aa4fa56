"""Copy a trained checkpoint into policies/ as a small weights-only file with its config beside it.

  python tools/ship_policy.py logs/g1_soft g1_soft_default          # latest model_<iter>.pt of the run
  python tools/ship_policy.py logs/g1_hard/model_720.pt g1_hard_default

Writes policies/<name>.pt (actor, critic, observation normalisers, iteration, env state; no
optimiser state) and policies/<name>.yaml (the run's config.yaml), prints their sizes, and exports
the policy for runtimes outside the trainer to policies/exported/<name>/ (policy.onnx, policy.pt,
policy.json: tools/export.py; --no-export skips it).
"""

from __future__ import annotations

import argparse
import shutil
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("checkpoint", type=Path, help="a run folder or a model_<iter>.pt")
    p.add_argument("name", help="file stem under policies/, e.g. g1_soft_default")
    p.add_argument("--dest", type=Path, default=ROOT / "policies")
    p.add_argument("--no-export", dest="export", action="store_false", help="skip policies/exported/<name>/")
    a = p.parse_args(argv)

    from standup.jobs.training import latest_checkpoint, strip_checkpoint

    src = latest_checkpoint(a.checkpoint) if a.checkpoint.is_dir() else a.checkpoint
    if not src.exists():
        raise SystemExit(f"ship_policy: {src} not found")
    cfg = src.parent / "config.yaml"
    if not cfg.exists():
        raise SystemExit(f"ship_policy: no config.yaml beside {src} (needed to play the policy)")
    a.dest.mkdir(parents=True, exist_ok=True)
    pt, yaml = a.dest / f"{a.name}.pt", a.dest / f"{a.name}.yaml"
    try:
        saved = strip_checkpoint(src, pt)
    except ValueError as e:
        raise SystemExit(f"ship_policy: {e}") from None
    shutil.copyfile(cfg, yaml)
    print(f"[ship] {src} (iteration {saved['iter']}, {src.stat().st_size / 1e6:.1f} MB) -> "
          f"{pt} ({pt.stat().st_size / 1e6:.1f} MB), {yaml}")
    if a.export:
        from standup.deploy.export import export

        out = a.dest / "exported" / a.name
        spec = export(pt, out)
        print(f"[ship] exported -> {out}/policy.onnx, policy.pt, policy.json (check {spec['checked']})")


if __name__ == "__main__":
    sys.exit(main())
