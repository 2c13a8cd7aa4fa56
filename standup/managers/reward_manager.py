"""Reward manager: weighted sum of reward terms, optional per-term gates, NaN guard, per-term episode sums.

A gate is a per-world factor a term is multiplied by. The manager does not know what gates mean: the
env names the gates it supplies (``gate_names``) when the manager is built, and hands their values to
``compute`` each step; a term whose ``gate`` is not one of them fails at build time.

Each step the terms' values are stacked into one (terms, num_envs) tensor, and the NaN guard, the
weights, the gates and the episode sums act on it whole: a fixed handful of tensor ops however many terms
a task has, where a loop over the terms launched about nine per term (on a GPU each is a kernel).
``step_values[name]`` and ``episode_sums[name]`` are views of rows of those tensors.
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
        n, dev = env.num_envs, env.device
        self._step = torch.zeros(len(self.names), n, device=dev)  # weighted, gated values of the last step
        self._sums = torch.zeros(len(self.names), n, device=dev)  # their sums over each world's episode
        self.step_values = {k: self._step[i] for i, k in enumerate(self.names)}
        self.episode_sums = {k: self._sums[i] for i, k in enumerate(self.names)}
        self.nan_count = torch.zeros((), dtype=torch.int64, device=dev)
        self._ones = torch.ones(1, n, device=dev)
        self._factors_of = None  # the (weight, gate) of every term that _weights and _gate_rows were made for

    def _check_term(self, name, term, func):
        if term.gate is not None and term.gate not in self.gate_names:
            raise ValueError(f"reward term {name!r}: gate must be null or one of the env's gates "
                             f"{list(self.gate_names)}, got {term.gate!r}")

    def _factors(self):
        """(terms, 1) weights, the gates the terms use, and each term's row among [ungated, *those gates];
        made again whenever a term's weight or gate has changed (``set_term_cfg``, or a config edited in place)."""
        key = tuple((float(term.weight), term.gate) for _, term in self.terms.values())
        if key != self._factors_of:
            dev = self.env.device
            self._weights = torch.tensor([w for w, _ in key], device=dev).unsqueeze(-1)
            self._gates_used = [g for g in self.gate_names if any(g == gate for _, gate in key)]
            rows = [0 if gate is None else 1 + self._gates_used.index(gate) for _, gate in key]
            self._gate_rows = torch.tensor(rows, dtype=torch.long, device=dev)
            self._factors_of = key
        return self._weights, self._gates_used, self._gate_rows

    def compute(self, gates: dict[str, torch.Tensor]) -> torch.Tensor:
        """Return r_t (num_envs,). ``gates`` maps each gate name -> per-world factor."""
        n = self.env.num_envs
        values = []
        for name in self.terms:
            value = self._call(name)
            if value.shape != (n,):
                raise ValueError(f"reward term {name!r} returned shape {tuple(value.shape)}, expected {(n,)}")
            values.append(value)
        if not values:
            return torch.zeros(n, device=self.env.device)
        weights, gates_used, gate_rows = self._factors()
        values = torch.stack(values)
        bad = ~torch.isfinite(values)
        self.nan_count += bad.sum()
        torch.mul(values.masked_fill(bad, 0.0), weights, out=self._step)  # w_i r_i, a non-finite r_i as 0
        if gates_used:
            self._step.mul_(torch.cat([self._ones] + [gates[g].view(1, n) for g in gates_used])[gate_rows])
        self._sums += self._step
        return self._step.sum(0)

    def reset(self, mask: torch.Tensor) -> torch.Tensor:
        """Zero the sums of worlds in ``mask``; return their finished sums, (terms, num_envs) with rows in
        ``names`` order and zeros for the other worlds (masked, no host sync)."""
        done = torch.where(mask, self._sums, 0.0)
        self._sums.masked_fill_(mask, 0.0)
        return done
