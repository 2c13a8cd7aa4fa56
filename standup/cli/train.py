"""Train a stand-up policy with rsl_rl's OnPolicyRunner on batched MuJoCo Warp worlds.

  standup-train task=g1_hard                          # GPU if present, else Warp's CPU device
  standup-train task=g1_soft init_checkpoint=logs/g1_hard/<run>/model_399.pt
  standup-train task=g1_hard motion=/path/to/bones_clip.csv agent.max_iterations=600
  standup-train resume=logs/g1_hard/<run>             # continue a killed run
  standup-train task=g1_hard then=g1_soft             # both stages in one process (the soft one from the hard's end)
  standup-train -m task=g1_hard,ablation_track_only seed=1,2,3
(``python tools/train.py ...`` is the same command.)
"""

from __future__ import annotations

import hydra
from omegaconf import DictConfig

from standup.paths import CONF


@hydra.main(config_path=str(CONF), config_name="config", version_base="1.3")
def _train(cfg: DictConfig) -> None:
    from standup.jobs.train import run_stages

    run_stages(cfg)


def main() -> None:
    from standup import tasks
    from standup.run_dir import register_resolvers

    tasks.register_configs()
    register_resolvers()
    _train()


if __name__ == "__main__":
    main()
