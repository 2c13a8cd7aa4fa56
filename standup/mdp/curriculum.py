"""Curriculum terms: parameters scheduled on training progress p in [0, 1]."""

from __future__ import annotations

from standup.managers.terms import register


@register("curriculum")
def linear_param(env, term: str, param: str, start: float, end: float) -> float:
    """Set ``env.cfg.events[term].params[param] = start + p (end - start)`` (paper: reset-noise curriculum)."""
    p = env.training_progress()
    value = start + p * (end - start)
    env.cfg.events[term].params[param] = value
    return value


@register("curriculum")
def anneal_start_frames(env, term: str = "start_frame", end: int = 6, until: float = 0.7) -> int:
    """Start-state curriculum: ``env.cfg.events[term].params["start_frames"]`` goes linearly from every
    reference frame (reference-state initialisation over the whole motion) at progress 0 to the first
    ``end`` frames (the paper's start) at progress ``until``, and stays there."""
    if not 0.0 < until <= 1.0:
        raise ValueError(f"anneal_start_frames: until={until} must be in (0, 1]")
    frames = len(env.motion_qpos)
    if not 1 <= end <= frames:
        raise ValueError(f"anneal_start_frames: end={end} must be in [1, {frames}] (reference frames)")
    s = min(1.0, env.training_progress() / until)
    value = int(round(frames + s * (end - frames)))
    env.cfg.events[term].params["start_frames"] = value
    return value
