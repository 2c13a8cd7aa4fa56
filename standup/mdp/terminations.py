"""Termination terms (paper, Sec. II-B): non-finite state, pelvis height outside [-0.1, 1.8] m, time limit."""

from __future__ import annotations

import torch

from standup.managers.terms import register


@register("termination")
def nonfinite_state(env) -> torch.Tensor:
    """Any element of qpos or qvel is NaN or Inf (numerical instability)."""
    return ~(torch.isfinite(env.qpos).all(-1) & torch.isfinite(env.qvel).all(-1))


@register("termination")
def pelvis_height_out_of_range(env, min_height: float = -0.1, max_height: float = 1.8) -> torch.Tensor:
    h = env.qpos[:, 2]
    return (h < min_height) | (h > max_height)


@register("termination")
def time_out(env) -> torch.Tensor:
    """Episode length reached: reference duration + the standing interval (``env.episode_horizon``,
    shorter only for the first, staggered training episodes)."""
    return env.episode_length_buf >= env.episode_horizon
