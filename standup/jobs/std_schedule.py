"""A ceiling on the policy's action std that falls with training progress (``agent.std_max``).

PPO optimises the sampled policy; ``play.py``, the export and the targets use its mean action. The env clips the
sampled actions, so at a large std the mean of what it executes, E[clip(mu + sigma eps)], is not clip(mu). The
fast recipe's soft policies stood with sampled actions and with that expected action, and fell with clip(mu)
(policies/README.md, 2026-12-24: 63 of 64 and 32 of 32 sampled worlds against 0 % and 30 % of 1000 with the mean),
at an action std near 0.8-1.0. A ceiling that comes down over the last part of training makes the policy that PPO
optimises close to the mean one by the end.

``agent.std_max`` is a piecewise-linear schedule ``[[progress, std], ...]`` over the env's
``training_progress()`` (0 -> 1 over ``max_iterations``, resumes included): before the first point its std, after
the last point the last one, linear in between (``standup.validate.check_std_schedule`` checks the points). It sets
the upper end of rsl_rl's ``GaussianDistribution`` ``std_range``, the clamp its ``update`` applies to the learned std
parameter: the parameter itself is not written (where the ceiling holds it, its gradient is zero), and checkpoints
are unchanged. The ceiling changes between iterations only: a rollout and the update of its samples see the same one.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np


def std_ceiling(points: Sequence[Sequence[float]], progress: float) -> float:
    """The schedule's std at ``progress``: piecewise linear through ``points`` ([[progress, std], ...], progress
    increasing), constant before the first and after the last."""
    ps = [float(p) for p, _ in points]
    ss = [float(s) for _, s in points]
    return float(np.interp(float(progress), ps, ss))


def set_std_max(distribution, std_max: float) -> None:
    """Clamp ``distribution``'s std at ``std_max`` from its next ``update`` on (rsl_rl ``GaussianDistribution``)."""
    if not (hasattr(distribution, "std_range") and hasattr(distribution, "log_std_range")):
        raise TypeError(f"agent.std_max needs rsl_rl's GaussianDistribution (its std_range); the actor has "
                        f"{type(distribution).__name__}")
    low = distribution.std_range[0]
    high = max(float(std_max), low)
    distribution.std_range[1] = high
    distribution.log_std_range[1] = float(np.log(high))


def set_final_std_max(distribution, points) -> None:
    """The ceiling a training with ``agent.std_max = points`` ended at (progress 1), for a policy played or exported
    after it; nothing where ``points`` is None."""
    if points is not None:
        set_std_max(distribution, std_ceiling(points, 1.0))
