"""Where the project's data lives (path arithmetic only, nothing is read).

Installed from a wheel, the data folders are package data inside ``standup/`` (``assets/``, ``conf/``,
``motions/``, ``policies/``; pyproject.toml maps the repository's top-level folders there) and are
found with ``importlib.resources``. In the source tree (tests, ``pip install -e .``, ``python tools/*.py``)
they are the repository's top-level folders. Real files are needed (MuJoCo and Hydra read paths), so
a zipped install is not supported.
"""

import os
from importlib.resources import files
from pathlib import Path

_PACKAGE = Path(__file__).resolve().parent
ROOT = _PACKAGE.parent  # the repository root in the source tree (site-packages when installed)


def data_dir(name: str) -> Path:
    """The package-data folder ``name``: inside the installed package, else the repository's top-level one."""
    installed = files("standup").joinpath(name)
    if installed.is_dir():
        return Path(str(installed))
    return ROOT / name


ASSETS = data_dir("assets")
CONF = data_dir("conf")
MOTIONS = data_dir("motions")
POLICIES = data_dir("policies")
EXPORTED = POLICIES / "exported"  # tools/export.py output for the shipped policies (policy.onnx/.pt/.json)
G1_XML = ASSETS / "g1" / "g1.xml"
# The authors' reference data lives beside the source tree, never inside it (BONES-SEED licence).
# STANDUP_REFERENCE names another folder (e.g. a checkout in a git worktree: /work/shared/reference).
SHARED_REFERENCE = Path(os.environ.get("STANDUP_REFERENCE", ROOT.parent / "shared" / "reference"))
