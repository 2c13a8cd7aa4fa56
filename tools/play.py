"""Roll a trained policy out (the same as the console script ``standup-play``; ``--help`` lists the keys).

  python tools/play.py                                   # shipped g1_soft policy, default motion, CPU or GPU
  python tools/play.py checkpoint=logs/g1_hard/<run> floor=soft
  python tools/play.py checkpoint=policies/g1_soft_default.pt num_envs=1000 noise=train video=false
  python tools/play.py checkpoint=none floor=hard          # no policy: PD tracks the reference (baseline)
"""

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from standup.cli.play import main  # noqa: E402

if __name__ == "__main__":
    sys.exit(main())
