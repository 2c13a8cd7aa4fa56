"""Train a stand-up policy with rsl_rl's OnPolicyRunner on batched MuJoCo Warp worlds.

  python tools/train.py task=g1_hard                          # GPU if present, else Warp's CPU device
  python tools/train.py task=g1_soft init_checkpoint=logs/g1_hard/<run>/model_399.pt
  python tools/train.py task=g1_hard motion=/path/to/bones_clip.csv agent.max_iterations=600
  python tools/train.py resume=logs/g1_hard/<run>             # continue a killed run
  python tools/train.py -m task=g1_hard,ablation_track_only seed=1,2,3
"""

from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import hydra  # noqa: E402
from omegaconf import DictConfig  # noqa: E402

import tasks  # noqa: E402
from standup.run_dir import register_resolvers  # noqa: E402

tasks.register_configs()
register_resolvers()


@hydra.main(config_path="../conf", config_name="config", version_base="1.3")
def main(cfg: DictConfig) -> None:
    from standup.train_job import run

    run(cfg)


if __name__ == "__main__":
    main()
