import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from standup.paths import SHARED_REFERENCE  # noqa: E402

BONES_CSV = SHARED_REFERENCE / "stand_up_lying_R_002__A475_new.csv"


@pytest.fixture(autouse=True)
def _seeded_torch():
    """Every test starts from the same torch seed, so a draw that passes once passes on every run (CI included)."""
    import torch

    torch.manual_seed(0)


@pytest.fixture(scope="session")
def model():
    """The project's G1 on the default floor (plain MuJoCo)."""
    from standup.motion.bones import default_model

    return default_model()


@pytest.fixture(scope="session")
def real(model):
    """The BONES-SEED reference clip read for ``model`` (skipped where the clip is not present)."""
    from standup.motion import read_bones_csv

    if not BONES_CSV.is_file():
        pytest.skip(f"{BONES_CSV} not present")
    return read_bones_csv(BONES_CSV, model)


@pytest.fixture(scope="session")
def bones_csv():
    if not BONES_CSV.exists():
        pytest.skip(f"reference CSV not present at {BONES_CSV}")
    return BONES_CSV
