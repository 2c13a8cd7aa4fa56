"""Where the project's data lives (no side effects beyond path arithmetic)."""

from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
ASSETS = ROOT / "assets"
MOTIONS = ROOT / "motions"
G1_XML = ASSETS / "g1" / "g1.xml"
POLICIES = ROOT / "policies"
# The authors' reference data lives beside the project, never inside it (BONES-SEED licence).
SHARED_REFERENCE = ROOT.parent / "shared" / "reference"
