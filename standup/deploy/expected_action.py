"""The expected action: E[clip(mu + sigma eps, -clip, clip)] of a Gaussian policy, as a deterministic output.

The env clips what the policy samples, so at a large std the mean of the executed action differs from clip(mu)
(policies/README.md, 2026-12-24: fast soft policies that fall with clip(mu) stand with this one). ``play.py
expected=true`` plays it and ``standup-export --expected`` writes it into the exported networks.
"""

from __future__ import annotations

import torch

from standup.torch_math import expected_clipped_gaussian


def policy_std(distribution) -> torch.Tensor:
    """The action std an rsl_rl GaussianDistribution samples with: its parameter under its ``std_range`` clamp
    (where a training had ``agent.std_max``, ``standup.jobs.std_schedule.set_final_std_max`` puts its last ceiling there)."""
    kind = getattr(distribution, "std_type", None)
    if kind == "scalar":
        return distribution.std_param.detach().clamp(*distribution.std_range)
    if kind == "log":
        return distribution.log_std_param.detach().clamp(*distribution.log_std_range).exp()
    raise TypeError("the expected action needs a Gaussian policy with a state-independent std; got "
                    f"{type(distribution).__name__}")


class ExpectedAction(torch.nn.Module):
    """``inner``'s output mu (the mean action) -> E[clip(mu + sigma eps, -clip, clip)], sigma a fixed buffer."""

    def __init__(self, inner: torch.nn.Module, sigma: torch.Tensor, clip: float = 1.0):
        super().__init__()
        self.inner = inner
        self.register_buffer("sigma", sigma.detach().clone().float())
        self.clip = float(clip)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return expected_clipped_gaussian(self.inner(x), self.sigma, self.clip)
