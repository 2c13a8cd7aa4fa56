"""Event terms ``f(env, mask, **params)`` (the mode each is meant for is in its docstring).

Reset events (paper, Sec. II-B) write the staging state ``env.reset_qpos``/``env.reset_qvel`` (all worlds;
the env commits it only where ``mask`` is set). Startup and interval events write the model or the live
state of the worlds in ``mask`` only, with masked tensor ops (no index lists, no host syncs).
"""

from __future__ import annotations

import torch

from standup.managers.terms import register, writes_model_fields


@register("event")
def reset_to_reference(env, mask: torch.Tensor, start_frames: int = 6, first_frame: int = 0):
    """Start from a reference frame drawn uniformly from the ``start_frames`` frames from ``first_frame`` on
    (the paper: the first 6; the number of reference frames: reference-state initialisation along the whole
    motion, or -1 for every frame from ``first_frame`` on, whatever the motion's length; ``first_frame=k,
    start_frames=1``: from frame k, e.g. to see where along the motion a policy fails)."""
    num_frames = len(env.motion_qpos)
    if not 0 <= first_frame < num_frames:
        raise ValueError(f"reset_to_reference: first_frame={first_frame} must be in [0, {num_frames - 1}] "
                         f"(the reference motion has {num_frames} frames)")
    if start_frames == -1:
        start_frames = num_frames - first_frame
    if not 1 <= start_frames <= num_frames - first_frame:  # a CUDA index past the end is a device-side assert
        raise ValueError(f"reset_to_reference: start_frames={start_frames} must be in [1, {num_frames - first_frame}] "
                         f"(the reference motion has {num_frames} frames, first_frame={first_frame}), or -1 for all of them")
    frames = torch.randint(first_frame, first_frame + start_frames, (env.num_envs,), device=env.device)
    env.start_frame = torch.where(mask, frames, env.start_frame)
    env.reset_qpos[:] = env.motion_qpos[env.start_frame]
    env.reset_qvel[:] = env.motion_qvel[env.start_frame]


@register("event")
def joint_position_noise(env, mask: torch.Tensor, std: float):
    """Gaussian noise N(0, std^2) [rad] on the joint positions (every qpos after the free root's 7)."""
    if std > 0:
        env.reset_qpos[:, 7:] += std * torch.randn_like(env.reset_qpos[:, 7:])


@register("event")
def velocity_noise(env, mask: torch.Tensor, std: float):
    """Gaussian noise N(0, std^2) on every generalised velocity (root and joints)."""
    if std > 0:
        env.reset_qvel += std * torch.randn_like(env.reset_qvel)


def _uniform(env, low: float, high: float) -> torch.Tensor:
    """One draw per world from U(low, high)."""
    if not low <= high:
        raise ValueError(f"range [{low}, {high}] must have low <= high")
    return low + (high - low) * torch.rand(env.num_envs, device=env.device)


def _set_floor_field(env, mask: torch.Tensor, field: str, column: int, value: torch.Tensor):
    values = env.sim.model_field(field)  # (num_envs, ngeom, k): per world, expanded before stepping
    floor = env.robot.floor_geom
    values[:, floor, column] = torch.where(mask, value.to(values.dtype), values[:, floor, column])


@register("event")
@writes_model_fields("geom_friction")
def floor_friction(env, mask: torch.Tensor, friction_range: tuple[float, float] = (0.5, 1.25)):
    """Startup: each world's floor sliding friction drawn from U(friction_range). The floor's priority makes
    it the friction of every robot-floor contact."""
    _set_floor_field(env, mask, "geom_friction", 0, _uniform(env, *friction_range))


@register("event")
@writes_model_fields("geom_solref")
def floor_solref_timeconst(env, mask: torch.Tensor, timeconst_range: tuple[float, float] = (0.02, 0.1)):
    """Startup: each world's floor softness, the solref time constant [s] drawn from U(timeconst_range)
    (0.02: MuJoCo's default, the hard floor; 0.1: the paper's soft floor); the damping ratio is kept."""
    _set_floor_field(env, mask, "geom_solref", 0, _uniform(env, *timeconst_range))


@register("event")
def push_by_velocity(env, mask: torch.Tensor, velocity_range: dict | None = None,
                     phase_range: tuple[float, float] | None = None):
    """Interval: add a root linear velocity drawn from U(velocity_range[axis]) [m/s], axis in x, y, z (world
    frame; an axis left out gets none), to the worlds in ``mask`` whose reference phase lies in
    ``phase_range`` = [low, high] (e.g. [0.2, 0.8], during the rise; None: at any time)."""
    if phase_range is not None:
        mask = mask & (env.phase >= phase_range[0]) & (env.phase <= phase_range[1])
    velocity_range = velocity_range or {"x": (-0.5, 0.5), "y": (-0.5, 0.5)}
    axes = {"x": 0, "y": 1, "z": 2}
    unknown = set(velocity_range) - set(axes)
    if unknown:
        raise ValueError(f"push_by_velocity: velocity_range axes must be among {sorted(axes)}, got {sorted(unknown)}")
    for axis, (low, high) in velocity_range.items():
        dv = _uniform(env, low, high)
        env.qvel[:, axes[axis]] += torch.where(mask, dv, torch.zeros_like(dv))
