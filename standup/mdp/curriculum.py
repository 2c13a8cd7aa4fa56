"""Curriculum terms: event parameters scheduled on training progress p in [0, 1].

They change an event term through the event manager (``get_term_cfg``/``set_term_cfg``), so the new
value is checked like any configured parameter and is what the next reset applies."""

from __future__ import annotations

import dataclasses

from standup.managers.terms import register


def _set_event_param(env, term: str, param: str, value):
    mgr = env.event_manager
    cfg = mgr.get_term_cfg(term)
    mgr.set_term_cfg(term, dataclasses.replace(cfg, params={**cfg.params, param: value}))


@register("curriculum")
def linear_param(env, term: str, param: str, start: float, end: float) -> float:
    """Event ``term``'s parameter ``param`` = start + p (end - start) (paper: reset-noise curriculum)."""
    p = env.training_progress()
    value = start + p * (end - start)
    _set_event_param(env, term, param, value)
    return value


@register("curriculum")
def anneal_start_frames(env, term: str = "start_frame", end: int = 6, until: float = 0.7) -> int:
    """Start-state curriculum: event ``term``'s ``start_frames`` goes linearly from every reference frame
    (reference-state initialisation over the whole motion) at progress 0 to the first ``end`` frames
    (the paper's start) at progress ``until``, and stays there."""
    if not 0.0 < until <= 1.0:
        raise ValueError(f"anneal_start_frames: until={until} must be in (0, 1]")
    frames = len(env.motion_qpos)
    if not 1 <= end <= frames:
        raise ValueError(f"anneal_start_frames: end={end} must be in [1, {frames}] (reference frames)")
    s = min(1.0, env.training_progress() / until)
    value = int(round(frames + s * (end - frames)))
    _set_event_param(env, term, "start_frames", value)
    return value
