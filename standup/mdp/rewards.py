"""Reward terms (paper, Table I). Each returns the *unweighted* term (num_envs,); weights and
phase gates live in the task config. Gates: w_t = clip((phi - 0.65) / 0.35, 0, 1) and
w_track = 1 - 0.5 w_t (``standup.mdp.gates``)."""

from __future__ import annotations

import torch

from standup.managers.terms import register
from standup.torch_math import quat_angle_between, quat_z_axis


@register("reward")
def joint_pos_tracking(env, scale: float = 4.0) -> torch.Tensor:
    """r_pose = exp(-scale * mean_j (q_sim - q_ref)^2)."""
    err = env.qpos[:, 7:] - env.ref_qpos[:, 7:]
    return torch.exp(-scale * err.square().mean(-1))


@register("reward")
def joint_vel_tracking(env, scale: float = 0.03) -> torch.Tensor:
    """r_vel = exp(-scale * mean_j (qdot_sim - qdot_ref)^2)."""
    err = env.qvel[:, 6:] - env.ref_qvel[:, 6:]
    return torch.exp(-scale * err.square().mean(-1))


@register("reward")
def root_xy_tracking(env, scale: float = 2.0) -> torch.Tensor:
    """r_xy = exp(-scale * mean_{x,y} (p - p_ref)^2)."""
    err = env.qpos[:, :2] - env.ref_qpos[:, :2]
    return torch.exp(-scale * err.square().mean(-1))


@register("reward")
def pelvis_height_tracking(env, scale: float = 10.0) -> torch.Tensor:
    """r_h = exp(-scale * (h - h_ref)^2), h = pelvis (root) height."""
    return torch.exp(-scale * (env.qpos[:, 2] - env.ref_qpos[:, 2]).square())


@register("reward")
def root_orientation_tracking(env, scale: float = 1.0) -> torch.Tensor:
    """r_ori = exp(-scale * theta^2), theta the angle between simulated and reference root orientation."""
    theta = quat_angle_between(env.qpos[:, 3:7], env.ref_qpos[:, 3:7])
    return torch.exp(-scale * theta.square())


@register("reward")
def stand_pose(env, scale: float = 5.0) -> torch.Tensor:
    """r_standpose = exp(-scale * mean_j (q_sim - q_stand)^2)."""
    err = env.qpos[:, 7:] - env.stand_qpos[7:]
    return torch.exp(-scale * err.square().mean(-1))


@register("reward")
def uprightness(env) -> torch.Tensor:
    """r_up = clip((z_pelvis . z_world + 1) / 2, 0, 1)."""
    return ((quat_z_axis(env.qpos[:, 3:7])[:, 2] + 1.0) * 0.5).clamp(0.0, 1.0)


@register("reward")
def stand_height(env, scale: float = 20.0) -> torch.Tensor:
    """r_standheight = exp(-scale * (h - h_stand)^2), h_stand = root height of the ``stand`` keyframe."""
    return torch.exp(-scale * (env.qpos[:, 2] - env.stand_qpos[2]).square())


@register("reward")
def constant(env) -> torch.Tensor:
    """1 every step (the paper's +0.2 is this term with weight 0.2)."""
    return torch.ones(env.num_envs, device=env.device)


@register("reward")
def foot_slip(env) -> torch.Tensor:
    """p_slip = sum over feet in floor contact of |v_xy|^2 (foot body origin velocity, world frame)."""
    v = env.foot_lin_vel()[..., :2]  # (N, 2 feet, 2)
    contact = env.foot_contact()  # (N, 2) bool
    return (v.square().sum(-1) * contact).sum(-1)


@register("reward")
def action_l2(env) -> torch.Tensor:
    """p_ctrl = mean(a_t^2)."""
    return env.actions.square().mean(-1)


@register("reward")
def action_rate_l2(env) -> torch.Tensor:
    """p_smooth = mean((a_t - a_{t-1})^2)."""
    return (env.actions - env.prev_actions).square().mean(-1)
