"""Training glue: AgentCfg -> rsl_rl's config dict, a runner with atomic, resumable checkpoints."""

from __future__ import annotations

import glob
import os
import re
from pathlib import Path

import torch
from rsl_rl.runners import OnPolicyRunner

from standup.config import AgentCfg

CKPT_RE = re.compile(r"model_(\d+)\.pt$")


def rsl_rl_cfg(agent: AgentCfg, logger: str = "tensorboard", wandb_project: str = "standup", run_name: str = "") -> dict:
    """The dict rsl_rl 5.x's OnPolicyRunner reads."""
    model = {
        "class_name": "rsl_rl.models.MLPModel",
        "hidden_dims": list(agent.hidden_dims),
        "activation": agent.activation,
        "obs_normalization": agent.obs_normalization,
    }
    actor = dict(model, distribution_cfg={"class_name": "GaussianDistribution", "init_std": agent.init_noise_std})
    if logger == "wandb":
        log = {"class_name": "WandbLogWriter", "project_name": wandb_project}
    elif logger == "tensorboard":
        log = "tensorboard"
    elif logger == "jsonl":
        log = {"class_name": "standup.logwriter.JsonlLogWriter"}
    else:
        raise ValueError(f"logger must be 'tensorboard', 'wandb' or 'jsonl', got {logger!r}")
    return {
        "num_steps_per_env": agent.num_steps_per_env,
        "save_interval": agent.save_interval,
        "obs_groups": {"actor": ["policy"], "critic": ["policy"]},
        "logger": log,
        "run_name": run_name,
        "check_for_nan": True,
        "actor": actor,
        "critic": dict(model),
        "algorithm": {
            "class_name": "rsl_rl.algorithms.PPO",
            "num_learning_epochs": agent.num_learning_epochs,
            "num_mini_batches": agent.num_mini_batches,
            "clip_param": agent.clip_param,
            "gamma": agent.gamma,
            "lam": agent.lam,
            "value_loss_coef": agent.value_loss_coef,
            "entropy_coef": agent.entropy_coef,
            "learning_rate": agent.learning_rate,
            "max_grad_norm": agent.max_grad_norm,
            "schedule": agent.schedule,
            "desired_kl": agent.desired_kl,
        },
    }


def dist_info() -> tuple[int, int, int]:
    """(rank, local_rank, world_size) as set by torchrun (0, 0, 1 without it)."""
    return int(os.getenv("RANK", "0")), int(os.getenv("LOCAL_RANK", "0")), int(os.getenv("WORLD_SIZE", "1"))


class StandUpRunner(OnPolicyRunner):
    """OnPolicyRunner whose checkpoints are written atomically and carry the env's curriculum state.

    Under ``torchrun`` each process has its own worlds and rsl_rl averages gradients and
    normaliser statistics over ranks; only rank 0 logs and writes checkpoints. CUDA ranks use
    NCCL on ``cuda:<LOCAL_RANK>``; CPU ranks use gloo (for tests and debugging).
    """

    def _configure_multi_gpu(self) -> None:
        rank, local_rank, world = dist_info()
        self.gpu_world_size, self.gpu_global_rank, self.gpu_local_rank = world, rank, local_rank
        self.is_distributed = world > 1
        if not self.is_distributed:
            self.cfg["multi_gpu"] = None
            return
        self.cfg["multi_gpu"] = {"global_rank": rank, "local_rank": local_rank, "world_size": world}
        cuda = str(self.device).startswith("cuda")
        if cuda and str(self.device) != f"cuda:{local_rank}":
            raise ValueError(f"device {self.device} does not match cuda:{local_rank} for local rank {local_rank}")
        if not torch.distributed.is_initialized():
            torch.distributed.init_process_group(backend="nccl" if cuda else "gloo", rank=rank, world_size=world)
        if cuda:
            torch.cuda.set_device(local_rank)

    def save(self, path: str, infos: dict | None = None) -> None:
        infos = dict(infos or {})
        if hasattr(self.env, "state_dict"):
            infos["env_state"] = self.env.state_dict()
        saved = self.alg.save()
        saved["iter"] = self.current_learning_iteration
        saved["infos"] = infos
        atomic_save(saved, path)
        self.logger.save_model(path, self.current_learning_iteration)

    def resume(self, path: str) -> None:
        """Continue a run: weights, optimiser, normaliser, iteration counter and curriculum progress."""
        if "optimizer_state_dict" not in torch.load(path, map_location="cpu", weights_only=False):
            raise ValueError(f"{path} holds weights only (a shipped policy, see tools/ship_policy.py): it cannot be "
                             "resumed; fine-tune from it with init_checkpoint=<it> instead")
        infos = self.load(path, map_location=self.device) or {}
        self.current_learning_iteration += 1  # the saved iteration was completed
        if hasattr(self.env, "load_state_dict") and "env_state" in infos:
            self.env.load_state_dict(infos["env_state"])

    def init_from(self, path: str) -> None:
        """Fine-tuning start: actor, critic and observation normalisers; fresh optimiser and counter."""
        self.load(path, load_cfg={"actor": True, "critic": True, "optimizer": False, "iteration": False},
                  map_location=self.device)


def strip_checkpoint(src: str | Path, dst: str | Path) -> dict:
    """Write ``src`` without its optimiser state (about a third of the size): actor, critic, their
    observation normalisers, the iteration and the env state stay, enough to play it or to fine-tune
    from it (``init_checkpoint=``), not to resume it. Returns the saved dict."""
    saved = torch.load(str(src), map_location="cpu", weights_only=False)
    missing = {"actor_state_dict", "critic_state_dict", "iter"} - set(saved)
    if missing:
        raise ValueError(f"{src} is not an rsl_rl checkpoint (missing {sorted(missing)})")
    slim = {k: v for k, v in saved.items() if k != "optimizer_state_dict"}
    atomic_save(slim, dst)
    return slim


def atomic_save(obj, path: str | Path) -> None:
    """torch.save through a temporary file: a killed process never leaves a half-written checkpoint."""
    tmp = f"{path}.tmp{os.getpid()}"
    torch.save(obj, tmp)
    os.replace(tmp, path)


def latest_checkpoint(run_dir: str | Path) -> Path:
    files = [f for f in glob.glob(os.path.join(str(run_dir), "model_*.pt")) if CKPT_RE.search(f)]
    if not files:
        raise FileNotFoundError(f"no checkpoint model_<iter>.pt in {run_dir}")
    return Path(max(files, key=lambda f: int(CKPT_RE.search(f).group(1))))
