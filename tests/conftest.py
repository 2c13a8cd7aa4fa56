import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from standup.paths import SHARED_REFERENCE  # noqa: E402

BONES_CSV = SHARED_REFERENCE / "stand_up_lying_R_002__A475_new.csv"


@pytest.fixture(scope="session")
def bones_csv():
    if not BONES_CSV.exists():
        pytest.skip(f"reference CSV not present at {BONES_CSV}")
    return BONES_CSV
