"""Where the project's data lives (no side effects beyond path arithmetic)."""

import os
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
ASSETS = ROOT / "assets"
MOTIONS = ROOT / "motions"
G1_XML = ASSETS / "g1" / "g1.xml"
POLICIES = ROOT / "policies"
# The authors' reference data lives beside the project, never inside it (BONES-SEED licence).
# STANDUP_REFERENCE names another folder (e.g. a checkout in a git worktree: /work/shared/reference).
SHARED_REFERENCE = Path(os.environ.get("STANDUP_REFERENCE", ROOT.parent / "shared" / "reference"))
