"""Train a stand-up policy (the same as the console script ``standup-train``; see standup/cli/train.py).

  python tools/train.py task=g1_hard                          # GPU if present, else Warp's CPU device
  python tools/train.py task=g1_soft init_checkpoint=logs/g1_hard/<run>/model_399.pt
  python tools/train.py task=g1_hard motion=/path/to/bones_clip.csv agent.max_iterations=600
  python tools/train.py resume=logs/g1_hard/<run>             # continue a killed run
  python tools/train.py task=g1_hard then=g1_soft             # both stages in one process
  python tools/train.py -m task=g1_hard,ablation_track_only seed=1,2,3
"""

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from standup.cli.train import main  # noqa: E402

if __name__ == "__main__":
    main()
