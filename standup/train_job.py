"""The body of tools/train.py: compose env + runner from a resolved Hydra config and train."""

from __future__ import annotations

import time
from pathlib import Path

import torch
from omegaconf import DictConfig, OmegaConf

from standup.config import TaskCfg
from standup.paths import POLICIES
from standup.training import StandUpRunner, dist_info, latest_checkpoint, rsl_rl_cfg


def to_task(cfg: DictConfig) -> TaskCfg:
    """Validate the composed config against the TaskCfg schema and return dataclass objects."""
    schema = OmegaConf.structured(TaskCfg)
    resolved = OmegaConf.to_container(cfg, resolve=True)
    merged = OmegaConf.merge(schema, {k: resolved[k] for k in ("task_name", "env", "agent", "init_checkpoint")})
    return OmegaConf.to_object(merged)


def resolve_init_checkpoint(value, motion: str) -> str | None:
    if value in (None, "", "none", "null"):
        return None
    if value == "auto":
        shipped = POLICIES / "g1_hard_default.pt"
        if motion != "default":
            raise ValueError(
                "g1_soft fine-tunes a g1_hard policy, and the shipped one is for the default motion only: "
                f"pass init_checkpoint=<your g1_hard run>/model_<iter>.pt for motion={motion!r} "
                "(or init_checkpoint=null to train from scratch)"
            )
        if not shipped.exists():
            raise FileNotFoundError(f"{shipped} not found: pass init_checkpoint=<g1_hard checkpoint> or null")
        return str(shipped)
    path = Path(value)
    if path.is_dir():
        path = latest_checkpoint(path)
    if not path.exists():
        raise FileNotFoundError(f"init_checkpoint {value!r} does not exist")
    return str(path)


def resumed_config(cfg: DictConfig, run_dir: Path, overrides: list[str]) -> DictConfig:
    """The config a run was started with (its saved config.yaml) plus this invocation's overrides,
    so ``resume=<run>`` continues the same task even if ``task=`` is not repeated."""
    saved = run_dir / "config.yaml"
    if not saved.exists():
        raise FileNotFoundError(f"cannot resume {run_dir}: no config.yaml there")
    base = OmegaConf.load(saved)
    extra = [o for o in overrides if not o.lstrip("+~").startswith(("resume=", "task=", "hydra."))]
    for o in overrides:
        if o.startswith("task=") and o != f"task={base.task_name}":
            raise ValueError(f"resume={run_dir} is a {base.task_name} run; drop {o!r} or start a new run")
    merged = OmegaConf.merge(base, OmegaConf.from_dotlist(extra))
    merged.resume = str(run_dir)
    return merged


def run(cfg: DictConfig) -> Path:
    from hydra.core.hydra_config import HydraConfig

    from standup.envs.standup_env import StandUpEnv

    if cfg.get("resume"):
        cfg = resumed_config(cfg, Path(cfg.resume), list(HydraConfig.get().overrides.task))
    task = to_task(cfg)
    agent = task.agent
    rank, local_rank, world = dist_info()
    device = cfg.device
    if world > 1 and device in ("auto", "cuda"):
        from standup.sim.warp_sim import resolve_device

        device = f"cuda:{local_rank}" if resolve_device("auto").startswith("cuda") else "cpu"
    resume = cfg.get("resume")
    if resume:
        log_dir = Path(resume)
        ckpt = latest_checkpoint(log_dir)
    else:
        log_dir = Path(cfg.get("checkpoint_dir") or HydraConfig.get().runtime.output_dir)
        ckpt = None
    torch.manual_seed(int(cfg.seed) + rank)  # each rank explores differently
    writer = rank == 0
    if writer:
        log_dir.mkdir(parents=True, exist_ok=True)
    else:
        print(f"[standup] rank {rank}/{world}: stepping its own worlds; rank 0 logs and writes checkpoints", flush=True)

    env = StandUpEnv(task.env, num_envs=agent.num_envs, device=device)
    env.log_interval = agent.num_steps_per_env
    env.training_horizon = agent.max_iterations * agent.num_steps_per_env
    print(f"[standup] task={task.task_name} device={env.device} worlds={env.num_envs} floor={task.env.floor.name} "
          f"motion={env.motion.source} ({env.num_frames} frames, {env.motion.duration:.2f} s) "
          f"episode={env.max_episode_length} steps of {env.dt * 1000:.0f} ms", flush=True)
    print(env.observation_manager.describe(), flush=True)

    train_cfg = rsl_rl_cfg(agent, logger=cfg.logger, wandb_project=cfg.wandb_project, run_name=task.task_name)
    if writer:
        OmegaConf.save(cfg, log_dir / "config.yaml", resolve=True)  # the resolved config beside the checkpoints
    env.stagger_episodes()
    runner = StandUpRunner(env, train_cfg, log_dir=str(log_dir) if writer else None, device=str(env.device))
    if ckpt is not None:
        runner.resume(str(ckpt))
        print(f"[standup] resumed {ckpt} at iteration {runner.current_learning_iteration}", flush=True)
    else:
        init = resolve_init_checkpoint(task.init_checkpoint, task.env.motion)
        if init:
            runner.init_from(init)
            print(f"[standup] initialised from {init}", flush=True)
    remaining = agent.max_iterations - runner.current_learning_iteration
    t0 = time.time()
    if remaining > 0:
        runner.learn(num_learning_iterations=remaining)
    dt = time.time() - t0
    steps = max(remaining, 0) * agent.num_steps_per_env * env.num_envs
    print(f"[standup] rank {rank}/{world}: trained {remaining} iterations, {steps} policy steps in {dt:.1f} s "
          f"({steps / max(dt, 1e-9):.0f} steps/s) -> {log_dir}", flush=True)
    if world > 1:
        checksum = sum(float(p.detach().double().sum()) for p in runner.alg.get_policy().parameters())
        print(f"[standup] rank {rank}/{world}: actor parameter checksum {checksum:.12e}", flush=True)
        torch.distributed.barrier()
        torch.distributed.destroy_process_group()
    return log_dir
