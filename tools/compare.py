"""Side-by-side Markdown table of the metrics.json of two or more play runs (paper Table II).

  python tools/compare.py runs/play_tracking runs/play_complete
  python tools/compare.py runs/a runs/b --paper        # add the paper's two columns
Column headers: each metrics.json's ``label`` field, else the run folder's name.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("runs", nargs="+", help="run folders (or metrics.json files)")
    p.add_argument("--paper", action="store_true", help="add the paper's Table II numbers as extra columns")
    args = p.parse_args(sys.argv[1:] if argv is None else argv)
    from standup.eval.compare import compare

    print(compare(args.runs, paper=args.paper))


if __name__ == "__main__":
    main()
