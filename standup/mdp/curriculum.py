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


def _held_ramp(env, hold: float, until: float, name: str) -> float:
    """0 up to training progress ``hold``, then linearly to 1 at ``until``, 1 after (the start-state schedules)."""
    if not 0.0 <= hold < until <= 1.0:
        raise ValueError(f"{name}: hold={hold}, until={until} must satisfy 0 <= hold < until <= 1")
    return min(1.0, max(0.0, env.training_progress() - hold) / (until - hold))


@register("curriculum")
def linear_param(env, term: str, param: str, start: float, end: float) -> float:
    """Event ``term``'s parameter ``param`` = start + p (end - start) (paper: reset-noise curriculum)."""
    p = env.training_progress()
    value = start + p * (end - start)
    _set_event_param(env, term, param, value)
    return value


@register("curriculum")
def anneal_start_frames(env, end: int, until: float, hold: float = 0.0, term: str = "start_frame") -> int:
    """Start-state curriculum: event ``term``'s ``start_frames`` stays at every reference frame (reference-state
    initialisation over the whole motion) up to training progress ``hold``, then goes linearly to the first
    ``end`` frames (the paper's start) at progress ``until``, and stays there. ``end``, ``until`` and ``hold``
    come from the task table (``tasks/mdp_tables.py``: START_FRAMES_PAPER, START_CURRICULUM_UNTIL,
    START_CURRICULUM_HOLD), their one source."""
    s = _held_ramp(env, hold, until, "anneal_start_frames")
    frames = len(env.motion_qpos)
    if not 1 <= end <= frames:
        raise ValueError(f"anneal_start_frames: end={end} must be in [1, {frames}] (reference frames)")
    value = int(round(frames + s * (end - frames)))
    _set_event_param(env, term, "start_frames", value)
    return value


@register("curriculum")
def anneal_first_frame(env, begin: float, until: float, hold: float = 0.0, term: str = "start_frame") -> int:
    """Reverse start-state curriculum: event ``term`` draws its start frame from ``first_frame`` to the end of the
    reference (its ``start_frames`` is -1); ``first_frame`` stays at fraction ``begin`` of the reference up to
    training progress ``hold``, then goes linearly to frame 0 at progress ``until``, and stays there (start
    frames over the whole reference). The policy first learns to stand from late frames, then from ever
    earlier ones (the reverse of ``anneal_start_frames``, which keeps the first frames and drops the late ones).
    ``begin``, ``until`` and ``hold``: tasks/mdp_tables.py START_REVERSE_BEGIN, START_REVERSE_UNTIL,
    START_CURRICULUM_HOLD. Returns the first start frame."""
    s = _held_ramp(env, hold, until, "anneal_first_frame")
    if not 0.0 <= begin < 1.0:
        raise ValueError(f"anneal_first_frame: begin={begin} must be a fraction of the reference in [0, 1)")
    frames = len(env.motion_qpos)
    value = int(round(begin * (frames - 1) * (1.0 - s)))
    _set_event_param(env, term, "first_frame", value)
    return value


@register("curriculum")
def widen_range(env, term: str, param: str, start: list[float], end: list[float], until: float = 1.0) -> float:
    """Event ``term``'s range parameter ``param`` = start + s (end - start), bound by bound, where s goes linearly
    from 0 to 1 over training progress [0, ``until``] and stays 1 after (``until`` 1: the whole run), e.g. a floor
    time constant range [0.02, 0.1] at the start widening to [0.02, 0.2]. ``until`` < 1 leaves the rest of the
    run at the full range. Returns the range's width (logged as ``Curriculum/<name>``)."""
    if len(start) != len(end):
        raise ValueError(f"widen_range: start {list(start)} and end {list(end)} must have the same length")
    s = _held_ramp(env, 0.0, float(until), "widen_range")
    value = [float(a) + s * (float(b) - float(a)) for a, b in zip(start, end)]
    _set_event_param(env, term, param, value)
    return value[-1] - value[0]
