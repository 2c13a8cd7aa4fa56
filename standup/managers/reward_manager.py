"""Reward manager: weighted sum of reward terms, optional per-term gates, NaN guard, per-term episode sums.

A gate is a per-world factor a term is multiplied by. The manager does not know what gates mean: the
env names the gates it supplies (``gate_names``) when the manager is built, and hands their values to
``compute`` each step; a term whose ``gate`` is not one of them fails at build time.
"""

from __future__ import annotations

import torch

from standup.managers.manager_base import ManagerBase
from standup.managers.terms import RewardTermCfg


class RewardManager(ManagerBase):
    kind = "reward"

    def __init__(self, cfg: dict[str, RewardTermCfg], env, gate_names=()):
        self.gate_names = tuple(gate_names)
        super().__init__(cfg, env)
        n = env.num_envs
        self.episode_sums = {k: torch.zeros(n, device=env.device) for k in self.names}
        self.step_values = {k: torch.zeros(n, device=env.device) for k in self.names}
        self.nan_count = torch.zeros((), dtype=torch.int64, device=env.device)

    def _check_term(self, name, term, func):
        if term.gate is not None and term.gate not in self.gate_names:
            raise ValueError(f"reward term {name!r}: gate must be null or one of the env's gates "
                             f"{list(self.gate_names)}, got {term.gate!r}")

    def compute(self, gates: dict[str, torch.Tensor]) -> torch.Tensor:
        """Return r_t (num_envs,). ``gates`` maps each gate name -> per-world factor."""
        total = torch.zeros(self.env.num_envs, device=self.env.device)
        for name, (_, term) in self.terms.items():
            value = self._call(name)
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
