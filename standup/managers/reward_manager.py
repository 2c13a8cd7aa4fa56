"""Reward manager: weighted sum of reward terms, phase gates, NaN guard, per-term episode sums."""

from __future__ import annotations

import torch

from standup.managers.terms import RewardTermCfg, call, resolve

GATES = (None, "track", "stand")


class RewardManager:
    def __init__(self, cfg: dict[str, RewardTermCfg], env):
        self.env = env
        self.names: list[str] = []
        self.terms = []
        for name, term in cfg.items():
            if term is None:  # a task may drop a term by setting it to null
                continue
            if term.gate not in GATES:
                raise ValueError(f"reward term {name!r}: gate must be one of {GATES}, got {term.gate!r}")
            self.names.append(name)
            self.terms.append((resolve("reward", term.func), term))
        n = env.num_envs
        self.episode_sums = {k: torch.zeros(n, device=env.device) for k in self.names}
        self.step_values = {k: torch.zeros(n, device=env.device) for k in self.names}
        self.nan_count = torch.zeros((), dtype=torch.int64, device=env.device)

    def compute(self, gates: dict[str, torch.Tensor]) -> torch.Tensor:
        """Return r_t (num_envs,). ``gates`` maps gate name -> per-world weight."""
        total = torch.zeros(self.env.num_envs, device=self.env.device)
        for name, (func, term) in zip(self.names, self.terms):
            value = call(func, self.env, term.params)
            if value.shape != total.shape:
                raise ValueError(f"reward term {name!r} returned shape {tuple(value.shape)}, expected {tuple(total.shape)}")
            bad = ~torch.isfinite(value)
            self.nan_count += bad.sum()
            value = torch.where(bad, torch.zeros_like(value), value)
            weighted = term.weight * value
            if term.gate is not None:
                weighted = weighted * gates[term.gate]
            self.step_values[name] = weighted
            self.episode_sums[name] += weighted
            total += weighted
        return total

    def reset(self, mask: torch.Tensor) -> dict[str, torch.Tensor]:
        """Zero the sums of worlds in ``mask``; return their finished sums (masked, no host sync)."""
        done = {}
        for name in self.names:
            done[name] = torch.where(mask, self.episode_sums[name], torch.zeros_like(self.episode_sums[name]))
            self.episode_sums[name].masked_fill_(mask, 0.0)
        return done
