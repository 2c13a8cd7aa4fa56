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
