"""Observation terms (paper, Sec. II-A): o_t = [q_{2:}, qdot, q_ref_{2:}, qdot_ref, e_q, e_qdot, e_stand, phi, a_{t-1}]."""

from __future__ import annotations

import torch

from standup.managers.terms import register


@register("observation")
def base_qpos(env) -> torch.Tensor:
    """Simulated qpos without the root's x, y (nq - 2; G1: 34): root z, root quat, joints."""
    return env.qpos[:, 2:]


@register("observation")
def base_qvel(env) -> torch.Tensor:
    """Simulated generalised velocity (nv; G1: 35)."""
    return env.qvel


@register("observation")
def ref_qpos(env) -> torch.Tensor:
    """Reference qpos without x, y (nq - 2) at the current reference frame."""
    return env.ref_qpos[:, 2:]


@register("observation")
def ref_qvel(env) -> torch.Tensor:
    """Reference generalised velocity (nv)."""
    return env.ref_qvel


@register("observation")
def joint_pos_error(env) -> torch.Tensor:
    """e_q = q_sim - q_ref over the joints."""
    return env.qpos[:, 7:] - env.ref_qpos[:, 7:]


@register("observation")
def joint_vel_error(env) -> torch.Tensor:
    """e_qdot = qdot_sim - qdot_ref over the joints."""
    return env.qvel[:, 6:] - env.ref_qvel[:, 6:]


@register("observation")
def stand_pose_error(env) -> torch.Tensor:
    """e_stand = q_sim - q_stand over the joints."""
    return env.qpos[:, 7:] - env.stand_qpos[7:]


@register("observation")
def phase(env) -> torch.Tensor:
    """phi_t = i_t / (N - 1), the normalised reference-frame index."""
    return env.phase.unsqueeze(-1)


@register("observation")
def last_action(env, delay: int = 0) -> torch.Tensor:
    """a_{t-1}: the action applied in the step that led to this observation (clipped to [-1, 1]; 0 after a reset).

    After ``env.step(a)`` this is ``clip(a, -1, 1)`` (``env.actions``), as in the authors' code, which stores the
    action as ``last_action`` before building the next observation. ``delay=1`` gives the action before it
    (``env.prev_actions``): the observation of the policies trained before this was fixed, which saw the
    previous action one step late; their shipped configs say ``delay: 1`` so they replay as trained."""
    if delay == 0:
        return env.actions
    if delay == 1:
        return env.prev_actions
    raise ValueError(f"last_action: delay={delay!r} must be 0 (the action just applied) or 1 (the one before)")
