"""Checkpoint -> ``policy.onnx`` + ``policy.pt`` (TorchScript) + ``policy.json`` in one folder.

The networks take the raw observation (the normaliser is inside) as float32 ``obs`` of shape
(1, obs_size) and return the mean action ``actions`` (1, 29), or with ``expected`` the mean of the clipped
action under the policy's own noise (``standup.deploy.expected_action``). ``policy.json``
(``standup.deploy.spec``) holds what a runtime needs around them.
"""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import torch

from standup.checkpoint import load_checkpoint
from standup.deploy import spec as S
from standup.motion import provenance

ONNX_OPSET = 18


def load_actor(checkpoint: str | Path, agent) -> torch.nn.Module:
    """The rsl_rl actor (MLPModel with its observation normaliser) of a checkpoint, in eval mode, on the CPU.
    Sizes come from the weights, hidden sizes and activation from ``agent`` (an AgentCfg)."""
    from rsl_rl.models import MLPModel
    from tensordict import TensorDict

    saved = torch.load(str(checkpoint), map_location="cpu", weights_only=True)
    if "actor_state_dict" not in saved:
        raise ValueError(f"{checkpoint} is not an rsl_rl checkpoint (no actor_state_dict; has {sorted(saved)})")
    sd = saved["actor_state_dict"]  # the actor's own normaliser and MLP (a critic may read another group)
    weights = sorted((k for k in sd if k.startswith("mlp.") and k.endswith(".weight")), key=lambda k: int(k.split(".")[1]))
    obs_size, num_actions = int(sd[weights[0]].shape[1]), int(sd[weights[-1]].shape[0])
    actor = MLPModel(TensorDict({"policy": torch.zeros(1, obs_size)}, batch_size=[1]), {"actor": ["policy"]}, "actor",
                     num_actions, list(agent.hidden_dims), agent.activation, agent.obs_normalization,
                     {"class_name": "GaussianDistribution", "init_std": agent.init_noise_std})
    actor.load_state_dict(sd)
    actor.eval()
    actor.iteration = int(saved.get("iter", -1))
    return actor


def actor_actions(actor, obs: torch.Tensor, sigma: torch.Tensor | None = None, clip: float = 1.0) -> torch.Tensor:
    """The torch actor's deterministic action for a batch of raw observations: its mean, or with ``sigma`` the
    expected clipped action E[clip(mean + sigma eps, -clip, clip)]."""
    from tensordict import TensorDict

    from standup.torch_math import expected_clipped_gaussian

    with torch.inference_mode():
        mean = actor(TensorDict({"policy": obs}, batch_size=[obs.shape[0]]))
        return mean if sigma is None else expected_clipped_gaussian(mean, sigma, clip)


def write_networks(actor, out: Path, sigma: torch.Tensor | None = None, clip: float = 1.0) -> tuple[Path, Path]:
    """policy.pt and policy.onnx: the mean action, or with ``sigma`` the expected clipped action."""
    from standup.deploy.expected_action import ExpectedAction

    def head(module):
        return module if sigma is None else ExpectedAction(module, sigma, clip)

    obs_size = actor.obs_dim
    jit = torch.jit.script(head(actor.as_jit()))
    ts = out / "policy.pt"
    jit.save(str(ts))
    onnx_path = out / "policy.onnx"
    with warnings.catch_warnings():  # the TorchScript-based exporter: no onnxscript needed for a plain MLP
        warnings.simplefilter("ignore", DeprecationWarning)
        torch.onnx.export(head(actor.as_onnx(verbose=False)), (torch.zeros(1, obs_size),), str(onnx_path),
                          export_params=True, opset_version=ONNX_OPSET, input_names=[S.INPUT_NAME],
                          output_names=[S.OUTPUT_NAME], dynamo=False)
    return onnx_path, ts


def check_networks(actor, out: Path, obs: np.ndarray, sigma: torch.Tensor | None = None, clip: float = 1.0) -> dict:
    """max |delta| of TorchScript and (with onnxruntime) ONNX against the torch actor on ``obs`` (n, obs_size)."""
    x = torch.as_tensor(np.asarray(obs, dtype=np.float32))
    ref = actor_actions(actor, x, sigma, clip).numpy()
    ts = torch.jit.load(str(out / "policy.pt"))
    with torch.inference_mode():
        res = {"torchscript_max_abs_diff": float(np.abs(ts(x).numpy() - ref).max())}
    try:
        from standup.deploy.onnx_policy import OnnxPolicy
    except ImportError:
        return res
    pol = OnnxPolicy(out / "policy.onnx")
    res["onnx_max_abs_diff"] = float(np.abs(np.stack([pol(o) for o in obs]) - ref).max())
    return res


def probe_observations(actor, n: int = 32, seed: int = 0) -> np.ndarray:
    """Observations spread like the training ones: normaliser mean + std * N(0, 1)."""
    norm = actor.obs_normalizer
    rng = np.random.default_rng(seed)
    mean, std = norm.mean.numpy(), norm.std.numpy()
    return (mean + std * rng.standard_normal((n, mean.shape[0]))).astype(np.float32)


def export(checkpoint: str | Path | None, out: str | Path | None = None, overrides: dict | None = None,
           expected: bool = False) -> dict:
    """Export a checkpoint (run folder, model_<iter>.pt or shipped .pt; None: the shipped g1_soft policy).
    Returns the written spec; ``out`` defaults to ``<checkpoint stem>_export/`` beside it. ``expected``: the
    networks output E[clip(mu + sigma eps)] with the policy's std sigma (as ``play.py expected=true``)."""
    from standup.jobs.play import build_task, checkpoint_and_config
    from standup.motion import load_motion, resolve_motion_path
    from standup.sim.scene import build_robot_model

    ckpt, cfg_path = checkpoint_and_config(None if checkpoint is None else str(checkpoint))
    task = build_task(cfg_path, dict(overrides or {}))
    model = build_robot_model(task.env.floor, task.env.robot)  # the scene the policy was trained in
    motion = load_motion(task.env.motion, model, height=task.env.motion_height, hand_carry_s=task.env.motion_hand_carry)
    actor = load_actor(ckpt, task.agent)
    reference = provenance.verdict(load_checkpoint(ckpt), motion)
    if reference.startswith("differs"):
        print(f"[export] warning: {ckpt} was trained on another reference ({reference}); the exported reference is "
              "not the one it tracks", flush=True)
    out = Path(out) if out else ckpt.parent / f"{ckpt.stem}_export"
    out.mkdir(parents=True, exist_ok=True)
    source = {"checkpoint": ckpt.name, "checkpoint_sha256": S.sha256(ckpt), "iteration": actor.iteration,
              "config": cfg_path.name, "reference_vs_training": reference}
    spec = S.make_spec(task, model, motion, resolve_motion_path(task.env.motion), actor.obs_dim,
                       int(actor.mlp[-1].out_features), source)
    sigma, clip = None, float(spec["action"]["clip"][1])
    if expected:
        from standup.deploy.expected_action import policy_std
        from standup.jobs.std_schedule import set_final_std_max

        set_final_std_max(actor.distribution, task.agent.std_max)  # the std the training ended at, as play.py's
        sigma = policy_std(actor.distribution)
        spec["network"]["output_meaning"] = ("the expected clipped action E[clip(mu + sigma eps, -clip, clip)] of the "
                                             "Gaussian policy, mu its mean, sigma its std (deterministic)")
        spec["network"]["expected_action"] = {"sigma": [float(v) for v in sigma], "clip": clip}
    write_networks(actor, out, sigma, clip)
    spec["checked"] = {"observations": "32 draws of normaliser mean + std * N(0, 1)",
                       **check_networks(actor, out, probe_observations(actor), sigma, clip)}
    S.write_spec(spec, out / "policy.json")
    return spec
