"""The console script ``standup-sim2sim``: see standup/cli/sim2sim.py (``python tools/sim2sim.py --help``)."""

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from standup.cli.sim2sim import main  # noqa: E402

if __name__ == "__main__":
    sys.exit(main())
