"""The main job on a fresh clone, on the embedded default motion.

With a CUDA GPU: train g1_hard, fine-tune g1_soft from it (in the same process: train.py then=), then
evaluate the soft policy (metrics, plots, snapshots, video) -- about the wall-clock the README states.
Without one: replay the shipped g1_soft policy on Warp's CPU device and write the same
metrics, plots, snapshot strip and video (a few minutes, most of it one-time kernel compilation).

  python tools/quickstart.py            # auto
  python tools/quickstart.py --cpu      # force the replay path
"""

from __future__ import annotations

import argparse
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))


def sh(*args):
    print("+ " + " ".join(args), flush=True)
    subprocess.run([sys.executable, *args], cwd=ROOT, check=True)


def run_args(run: Path, *args: str) -> list[str]:
    """Start a run in ``run``, or continue (or finish) the one a previous quickstart left there."""
    if (run / "config.yaml").exists() and any(run.glob("model_*.pt")):
        return [f"resume={run}"]
    return [*args, f"checkpoint_dir={run}"]


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--cpu", action="store_true", help="replay the shipped policy even if a GPU is present")
    p.add_argument("--out", default="logs/quickstart")
    a = p.parse_args(argv)

    from standup.sim.warp_sim import resolve_device

    gpu = resolve_device("auto").startswith("cuda") and not a.cpu
    out = Path(a.out)
    if gpu:
        hard, soft = out / "g1_hard", out / "g1_soft"
        if not any(soft.glob("model_*.pt")) and not set("'\" ") & set(str(soft)):  # both stages in one process
            sh("tools/train.py", *run_args(hard, "task=g1_hard"), f"then='task=g1_soft checkpoint_dir={soft}'")
        else:  # the soft stage has started (a quickstart cut short), or its folder cannot go in then='...'
            sh("tools/train.py", *run_args(hard, "task=g1_hard"))
            sh("tools/train.py", *run_args(soft, "task=g1_soft", f"init_checkpoint={hard}"))
        sh("tools/play.py", f"checkpoint={soft}", f"out={out / 'play_soft'}")
    else:
        from standup.jobs.play import DEFAULT_POLICY

        if DEFAULT_POLICY.exists():
            print("[quickstart] no CUDA GPU: replaying the shipped g1_soft policy on the CPU "
                  "(training needs a GPU; see README)", flush=True)
            sh("tools/play.py", "device=cpu", "floor=soft", f"out={out / 'play_soft'}")
        else:
            print(f"[quickstart] no CUDA GPU and no shipped policy ({DEFAULT_POLICY}): replaying the default "
                  "reference through the PD actuators alone (the no-policy baseline)", flush=True)
            sh("tools/play.py", "checkpoint=none", "device=cpu", "floor=soft", f"out={out / 'play_reference_pd'}")
    print(f"[quickstart] done: see {out}", flush=True)


if __name__ == "__main__":
    main()
