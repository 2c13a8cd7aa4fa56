"""Where a training run writes: one folder per run, never shared by two runs.

A new run gets ``logs/<task>/<date>_<time.microseconds>_seed<seed>_<random>`` (two runs started
in the same second still differ); ``checkpoint_dir=`` names the folder; ``resume=`` continues the
run in its folder. A folder that already holds a run's ``config.yaml`` is only entered by ``resume=``.
Hydra's run folder is this same folder (the ``standup_run_dir`` resolver in conf/config.yaml), so a
run started with ``checkpoint_dir=`` or ``resume=`` leaves no extra folder under ``logs/``.
"""

from __future__ import annotations

import os
import secrets
import tempfile
from datetime import datetime
from pathlib import Path

from omegaconf import OmegaConf

LOGS = Path("logs")
RUN_CONFIG = "config.yaml"


def stamp() -> str:
    """Sub-second time stamp plus 4 random hex digits: unique for runs started at the same moment."""
    return f"{datetime.now().strftime('%Y-%m-%d_%H-%M-%S.%f')}_{secrets.token_hex(2)}"


def new_run_dir(task_name: str, seed, root: str | Path = LOGS) -> Path:
    return Path(root) / str(task_name) / f"{stamp()}_seed{seed}"


def hydra_run_dir(task_name: str, seed, checkpoint_dir=None, resume=None) -> str:
    """The folder Hydra runs in: the run's own folder (resume=, checkpoint_dir=, else a new one). Under
    torchrun only rank 0 writes; the other ranks' Hydra folders go to the temp dir, not under logs/."""
    if resume or checkpoint_dir:
        return str(resume or checkpoint_dir)
    rank = int(os.environ.get("RANK", "0"))
    return str(new_run_dir(task_name, seed, LOGS if rank == 0 else Path(tempfile.gettempdir()) / f"standup_rank{rank}"))


def register_resolvers() -> None:
    """``${standup_run_dir:...}`` and ``${standup_stamp:}`` for conf/config.yaml (cached: resolved once per run)."""
    if not OmegaConf.has_resolver("standup_run_dir"):
        OmegaConf.register_new_resolver("standup_run_dir", hydra_run_dir, use_cache=True)
    if not OmegaConf.has_resolver("standup_stamp"):
        OmegaConf.register_new_resolver("standup_stamp", stamp, use_cache=True)


def check_free(run_dir: Path) -> None:
    """Refuse a folder that already holds another run (its config.yaml)."""
    if not (run_dir / RUN_CONFIG).exists():
        return
    if any(run_dir.glob("model_*.pt")):
        raise FileExistsError(f"{run_dir} already holds a run ({run_dir / RUN_CONFIG} and checkpoints): continue it "
                              f"with resume={run_dir}, or give a new checkpoint_dir=")
    raise FileExistsError(f"{run_dir} already holds a run that saved no checkpoint ({run_dir / RUN_CONFIG}): delete "
                          "that folder or give a new checkpoint_dir=")


def choose_log_dir(cfg, hydra_output_dir: str | None = None, check: bool = True) -> Path:
    """The run's folder: resume= (as it is), checkpoint_dir=, Hydra's run folder, or (called from Python
    without Hydra) a new one under logs/; a new run's folder must not hold another run (``check``: the
    writing rank)."""
    if cfg.get("resume"):
        return Path(cfg.resume)
    log_dir = Path(cfg.get("checkpoint_dir") or hydra_output_dir or new_run_dir(cfg.task_name, cfg.get("seed", 1)))
    if check:
        check_free(log_dir)
    return log_dir
