"""The body of tools/play.py: load a checkpoint and its config, roll the policy out with its mean
action (or, ``stochastic=true``, sampled as in training; ``expected=true``, the mean of the clipped action the
env executes under the policy's own noise), on one world or with reset noise over many, and write metrics,
plots, snapshots and a video."""

from __future__ import annotations

import json
import time
from pathlib import Path

import torch
from omegaconf import OmegaConf

from standup.eval.outputs import write_outputs
from standup.paths import POLICIES
from standup.sim import floor as floor_presets
from standup.checkpoint import config_beside, latest_checkpoint, load_checkpoint
from standup.motion import provenance
from standup.run_dir import RUN_CONFIG

DEFAULT_POLICY = POLICIES / "g1_soft_default.pt"


def checkpoint_and_config(checkpoint: str | None) -> tuple[Path, Path]:
    """Resolve a checkpoint (file, run folder, or None = shipped default) and the run config beside it."""
    path = Path(checkpoint) if checkpoint else DEFAULT_POLICY
    if path.is_dir():
        path = latest_checkpoint(path)
    if not path.exists():
        raise FileNotFoundError(f"checkpoint {path} not found (give checkpoint=<run folder or model_<iter>.pt>)")
    cfg = config_beside(path)
    if cfg is not None:
        return path, cfg
    raise FileNotFoundError(f"no config for {path}: expected {path.with_suffix('.yaml')} or {path.parent / RUN_CONFIG}")


def build_task(cfg_path: Path | None, overrides: dict, task_name: str = "g1_soft"):
    """The training-time TaskCfg (or, without a checkpoint, the named task) with play overrides
    (floor=, motion=, any env.* key)."""
    from standup.jobs.train import to_task

    unknown = [k for k in overrides if k not in ("motion", "floor") and not k.startswith("env.")]
    if unknown:
        raise KeyError(f"unknown play option(s) {unknown}; see python tools/play.py --help")
    if cfg_path is None:
        from standup import tasks

        cfg = OmegaConf.structured(tasks.make_task(task_name))
        cfg.env.motion, cfg.env.motion_height = "default", "ground"
    else:
        cfg = OmegaConf.load(cfg_path)
    if "motion" in overrides:
        cfg.env.motion = overrides["motion"]
    elif cfg_path is not None:
        _check_trained_motion(cfg.env.motion, cfg_path)
    if "floor" in overrides:
        preset = floor_presets.preset(overrides["floor"])
        cfg.env.floor = OmegaConf.structured(preset)
    for k, v in overrides.items():
        if k.startswith("env."):
            OmegaConf.update(cfg, k, v, merge=True)
    return to_task(cfg)


def _check_trained_motion(spec: str, cfg_path: Path) -> None:
    """A policy plays its training motion unless motion= says otherwise; say so when that file is
    not on this machine (e.g. a policy trained on a BONES-SEED clip, which cannot ship)."""
    from standup.motion import resolve_motion_path

    try:
        resolve_motion_path(spec)
    except FileNotFoundError:
        raise FileNotFoundError(
            f"this policy was trained on motion {spec!r} ({cfg_path}), which is not on this machine; "
            f"give motion=<path to that motion's .csv or .npz>") from None


def set_reset_noise(task, noise_q: float, noise_qd: float, start_frames: int, first_frame: int = 0):
    ev = task.env.events
    ev["start_frame"].params["start_frames"] = start_frames
    ev["start_frame"].params["first_frame"] = first_frame
    ev["joint_noise"].params["std"] = noise_q
    ev["velocity_noise"].params["std"] = noise_qd
    task.env.curriculum = {}


def load_policy(env, task, saved: dict, expected: bool = False):
    """The inference policy of a checkpoint dict (read weights-only by :func:`load_checkpoint`): its mean action,
    or (``expected``) the mean of the action the env executes under the policy's own exploration noise,
    E[clip(mu + sigma * eps)] (:func:`standup.torch_math.expected_clipped_gaussian`; clip(mu) where sigma -> 0)."""
    from standup.jobs.training import StandUpRunner, rsl_rl_cfg

    runner = StandUpRunner(env, rsl_rl_cfg(task.agent, env_groups=list(env.observation_manager.groups)), log_dir=None,
                           device=str(env.device))
    runner.load_dict(saved, load_cfg={"actor": True})  # shipped (optimiser-free) files too
    from standup.jobs.std_schedule import set_final_std_max

    # stochastic=true samples (expected=true averages) as the training ended: under its last std ceiling
    set_final_std_max(runner.alg.get_policy().distribution, task.agent.std_max)
    inference = runner.get_inference_policy(device=str(env.device))
    if not expected:
        return inference
    from standup.torch_math import expected_clipped_gaussian

    from standup.deploy.expected_action import policy_std

    sigma, clip = policy_std(runner.alg.get_policy().distribution).to(env.device), action_clip(env)
    return lambda obs: expected_clipped_gaussian(inference(obs), sigma, clip)


def action_clip(env) -> float:
    """The clip the env's action terms apply to the policy's actions (one value for all of them)."""
    terms = list(env.action_manager.active.values())
    clips = {float(t.clip) for t in terms if hasattr(t, "clip")}
    if len(clips) != 1 or not all(hasattr(t, "clip") for t in terms):
        raise ValueError(f"expected=true needs every action term to clip the actions at one value; got {sorted(clips)}")
    return clips.pop()


def rollout(env, policy, label: str, progress_every: int = 100, steps: int | None = None):
    from standup.eval.record import Recorder

    env.auto_reset = False
    rec = Recorder(env.num_envs, env.dt, float(env.stand_qpos[2]), env.robot, floor=env.cfg.floor,
                   num_ref_frames=env.num_frames, motion_duration=env.motion.duration,
                   stand_interval=env.cfg.stand_time, label=label)
    obs = env.reset()
    env.sim.forward()
    rec.add_sim(env.sim, ref_qpos=env.ref_qpos, phase=env.phase)
    t0 = time.time()
    with torch.inference_mode():
        n = env.max_episode_length if steps is None else min(int(steps), env.max_episode_length)
        for i in range(n):
            obs, _, _, extras = env.step(policy(obs))
            rec.add_sim(env.sim, ref_qpos=env.ref_qpos, phase=env.phase, terminated=extras["terminated"])
            if progress_every and (i + 1) % progress_every == 0:
                print(f"[play] step {i + 1}/{env.max_episode_length} ({time.time() - t0:.1f} s)", flush=True)
    env.sim.check_overflow()
    return rec.finish()


def zero_policy(num_actions: int):
    """No residual: the PD actuators track the reference joints (the open-loop baseline)."""
    return lambda obs: torch.zeros(obs["policy"].shape[0], num_actions, device=obs["policy"].device)


def run(checkpoint=None, out=None, num_envs=1, device="auto", noise="none", noise_q=None, noise_qd=None,
        video=True, snapshots=6, label=None, save_rollout=None, plots=True, seed=0, task="g1_soft",
        stochastic=False, expected=False, start_frame=0, steps=None, **overrides) -> dict:
    from standup.envs.standup_env import StandUpEnv

    if isinstance(checkpoint, str) and checkpoint.lower() == "none":  # the reference through the PD actuators
        # (checkpoint=none; an absent checkpoint, None, means the shipped policy)
        ckpt, cfg_path = Path("reference_pd"), None
    else:
        ckpt, cfg_path = checkpoint_and_config(checkpoint)
    saved = None if cfg_path is None else load_checkpoint(ckpt)  # weights only, before any work
    task = build_task(cfg_path, overrides, task_name=task)
    if noise == "none":
        q, qd, frames = 0.0, 0.0, 1
    elif noise == "train":  # the strongest training reset noise (end of the soft curriculum)
        from standup.tasks.mdp_tables import RESET_NOISE_STD_END

        q, qd, frames = RESET_NOISE_STD_END["joint"], RESET_NOISE_STD_END["velocity"], 6
    else:
        raise ValueError(f"noise must be 'none' or 'train' (or give noise_q=, noise_qd=), got {noise!r}")
    q = q if noise_q is None else float(noise_q)
    qd = qd if noise_qd is None else float(noise_qd)
    if noise_q is not None or noise_qd is not None:
        frames = 6
    set_reset_noise(task, q, qd, frames, first_frame=int(start_frame))
    if (stochastic or expected) and cfg_path is None:
        raise ValueError(f"{'stochastic' if stochastic else 'expected'}=true uses the policy's action distribution: "
                         "give a checkpoint, not none")
    if stochastic and expected:
        raise ValueError("stochastic=true samples actions, expected=true takes their executed mean: give one of them")
    actions = "stochastic" if stochastic else "expected" if expected else "deterministic"
    label = label or (f"{'reference_pd' if cfg_path is None else task.task_name}@{task.env.floor.name}"
                      + ("+stochastic" if stochastic else "+expected" if expected else "")
                      + (f"+from_frame_{start_frame}" if start_frame else ""))
    out = Path(out or Path("logs") / "play" / f"{ckpt.stem}_{task.env.floor.name}_{time.strftime('%Y%m%d_%H%M%S')}")
    torch.manual_seed(int(seed))
    env = StandUpEnv(task.env, num_envs=int(num_envs), device=device)
    policy = zero_policy(env.num_actions) if saved is None else load_policy(env, task, saved, expected=bool(expected))
    reference = provenance.verdict(saved, env.motion)
    if reference.startswith("differs"):
        print(f"[play] warning: {ckpt} was trained on another reference ({reference}); give the motion and the "
              "preprocessing it was trained with (env.motion, env.motion_height, env.motion_hand_carry)", flush=True)
    if stochastic:  # actions sampled as in training (mean + exploration noise), not the mean action
        mean_policy = policy
        policy = lambda obs: mean_policy(obs, stochastic_output=True)
    print(f"[play] {ckpt} task={task.task_name} floor={task.env.floor.name} motion={env.motion.source} "
          f"worlds={env.num_envs} noise_q={q} noise_qd={qd} actions={actions} start_frame={start_frame} "
          f"device={env.device}", flush=True)
    r = rollout(env, policy, label, steps=steps)
    if save_rollout is None:  # a many-world rollout is large (T x N x 36 floats): keep only its metrics
        save_rollout = r.num_worlds <= 16
    met, written = write_outputs(env.mj_model, r, out, video=video, snapshots=snapshots, save_rollout=save_rollout, plots=plots,
                                 actions=actions, extra={"reference_vs_training": reference})
    print(json.dumps({"metrics": met.get("metrics"), "summary": met.get("summary")}, indent=1, default=str))
    print("[play] wrote " + ", ".join(str(p) for p in written), flush=True)
    return met
