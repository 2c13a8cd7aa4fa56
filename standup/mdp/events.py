"""Reset events (paper, Sec. II-B). Each writes the staging state ``env.reset_qpos``/``env.reset_qvel``
(all worlds; the env commits it only where ``mask`` is set)."""

from __future__ import annotations

import torch

from standup.managers.terms import register


@register("event")
def reset_to_reference(env, mask: torch.Tensor, start_frames: int = 6, first_frame: int = 0):
    """Start from a reference frame drawn uniformly from the ``start_frames`` frames from ``first_frame`` on
    (the paper: the first 6; the number of reference frames: reference-state initialisation along the whole
    motion; ``first_frame=k, start_frames=1``: from frame k, e.g. to see where along the motion a policy fails)."""
    num_frames = len(env.motion_qpos)
    if not 0 <= first_frame < num_frames:
        raise ValueError(f"reset_to_reference: first_frame={first_frame} must be in [0, {num_frames - 1}] "
                         f"(the reference motion has {num_frames} frames)")
    if not 1 <= start_frames <= num_frames - first_frame:  # a CUDA index past the end is a device-side assert
        raise ValueError(f"reset_to_reference: start_frames={start_frames} must be in [1, {num_frames - first_frame}] "
                         f"(the reference motion has {num_frames} frames, first_frame={first_frame})")
    frames = torch.randint(first_frame, first_frame + start_frames, (env.num_envs,), device=env.device)
    env.start_frame = torch.where(mask, frames, env.start_frame)
    env.reset_qpos[:] = env.motion_qpos[env.start_frame]
    env.reset_qvel[:] = env.motion_qvel[env.start_frame]


@register("event")
def joint_position_noise(env, mask: torch.Tensor, std: float = 0.005):
    """Gaussian noise N(0, std^2) [rad] on the 29 joint positions."""
    if std > 0:
        env.reset_qpos[:, 7:] += std * torch.randn_like(env.reset_qpos[:, 7:])


@register("event")
def velocity_noise(env, mask: torch.Tensor, std: float = 0.005):
    """Gaussian noise N(0, std^2) on every generalised velocity (root and joints)."""
    if std > 0:
        env.reset_qvel += std * torch.randn_like(env.reset_qvel)
