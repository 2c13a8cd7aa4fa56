"""Observation terms (paper, Sec. II-A): o_t = [q_{2:}, qdot, q_ref_{2:}, qdot_ref, e_q, e_qdot, e_stand, phi, a_{t-1}]."""

from __future__ import annotations

import torch

from standup.managers.terms import register
from standup.torch_math import quat_rotate_inverse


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


# -- what a real G1 measures (IMU in the pelvis, joint encoders) and the controller knows (reference, clock) --
def _gravity_in_frame(quat: torch.Tensor) -> torch.Tensor:
    down = torch.zeros(quat.shape[0], 3, device=quat.device, dtype=quat.dtype)
    down[:, 2] = -1.0
    return quat_rotate_inverse(quat, down)


@register("observation")
def projected_gravity(env) -> torch.Tensor:
    """The unit gravity direction (0, 0, -1) in the pelvis frame, R_pelvis^T (0, 0, -1) (an IMU's tilt; no
    yaw): (0, 0, -1) upright, (sin t, 0, -cos t) when pitched by t about the pelvis y axis."""
    return _gravity_in_frame(env.qpos[:, 3:7])


@register("observation")
def base_ang_vel(env) -> torch.Tensor:
    """Pelvis angular velocity in the pelvis frame [rad/s] (a gyroscope): MuJoCo's free-joint qvel[3:6]."""
    return env.qvel[:, 3:6]


@register("observation")
def joint_pos(env) -> torch.Tensor:
    """Joint angles [rad] (encoders), the qpos after the free root's 7."""
    return env.qpos[:, 7:]


@register("observation")
def joint_vel(env) -> torch.Tensor:
    """Joint velocities [rad/s] (encoders), the qvel after the free root's 6."""
    return env.qvel[:, 6:]


@register("observation")
def ref_joint_pos(env) -> torch.Tensor:
    """Reference joint angles at the current reference frame."""
    return env.ref_qpos[:, 7:]


@register("observation")
def ref_joint_vel(env) -> torch.Tensor:
    """Reference joint velocities."""
    return env.ref_qvel[:, 6:]


@register("observation")
def ref_projected_gravity(env) -> torch.Tensor:
    """Gravity in the *reference* pelvis frame: the tilt the motion file asks for now (no yaw)."""
    return _gravity_in_frame(env.ref_qpos[:, 3:7])


@register("observation")
def floor_params(env) -> torch.Tensor:
    """Privileged (critic only): each world's floor solref time constant [s], solimp dmin, width [m] and
    sliding friction, (N, 4), read from the (per-world or shared) model."""
    f, n = env.robot.floor_geom, env.num_envs
    solref, solimp = env.sim.model_field("geom_solref"), env.sim.model_field("geom_solimp")
    friction = env.sim.model_field("geom_friction")
    cols = (solref[:, f, 0], solimp[:, f, 0], solimp[:, f, 2], friction[:, f, 0])
    return torch.stack([c.expand(n) for c in cols], dim=-1)
