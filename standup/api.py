"""A small Python API for notebooks: an environment from a task name, a policy from a file."""

from __future__ import annotations

from pathlib import Path


def task_config(task: str = "g1_soft", **overrides):
    """The TaskCfg of ``task`` with ``overrides``: ``floor`` (a preset name or FloorCfg), ``motion``, and any
    EnvCfg key, dotted for nested ones (``**{"rewards.pose.weight": 3.0}``, ``action_scale=0.3``)."""
    from omegaconf import OmegaConf

    from standup.sim import floor as F
    from standup.tasks import make_task
    from standup.jobs.train import to_task

    cfg = OmegaConf.structured(make_task(task))
    for key, value in overrides.items():
        if key == "floor":
            value = OmegaConf.structured(F.preset(value) if isinstance(value, str) else value)
        if OmegaConf.select(cfg.env, key, default="__missing__") == "__missing__":
            raise KeyError(f"make_env: {key!r} is not an env config key (e.g. floor, motion, action_scale, "
                           "'rewards.pose.weight')")
        OmegaConf.update(cfg.env, key, value, merge=False)
    return to_task(cfg)


def make_env(task: str = "g1_soft", num_envs: int = 1, device: str = "auto", **overrides):
    """A ``StandUpEnv`` (rsl_rl VecEnv) of ``task`` on ``num_envs`` worlds; overrides as in :func:`task_config`."""
    from standup.envs.standup_env import StandUpEnv

    return StandUpEnv(task_config(task, **overrides).env, num_envs=int(num_envs), device=device)


def load_policy(path, device: str = "cpu"):
    """A deterministic policy from ``path``:

    * a checkpoint (``model_<iter>.pt``, a run folder, a shipped ``policies/<name>.pt``): a torch function
      of the env's observations (TensorDict or (N, 255) tensor) -> (N, 29) actions on ``device``;
    * an export folder or its ``policy.json``: a numpy function of one (255,) observation -> (29,) action
      (onnxruntime; no torch).
    """
    path = Path(path)
    if path.name == "policy.json" or (path.is_dir() and (path / "policy.json").is_file()):
        from standup.deploy.onnx_policy import OnnxPolicy
        from standup.deploy.spec import load_spec

        spec = load_spec(path)
        net = spec["network"]
        return OnnxPolicy(Path(spec["_dir"]) / spec["files"]["onnx"], net["input"], net["output"])
    import torch

    from standup.deploy.export import load_actor
    from standup.jobs.play import build_task, checkpoint_and_config

    ckpt, cfg = checkpoint_and_config(str(path))
    actor = load_actor(ckpt, build_task(cfg, {}).agent).to(device)

    def policy(obs):
        x = obs if isinstance(obs, torch.Tensor) else obs["policy"]
        from standup.deploy.export import actor_actions

        return actor_actions(actor, x.to(device))

    policy.actor = actor
    return policy
