"""The console script ``standup-export``: see standup/cli/export.py (``python tools/export.py --help``)."""

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from standup.cli.export import main  # noqa: E402

if __name__ == "__main__":
    sys.exit(main())
