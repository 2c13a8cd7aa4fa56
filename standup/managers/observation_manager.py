"""Observation manager: concatenates observation terms, in config order, into groups."""

from __future__ import annotations

import torch

from standup.managers.terms import call, resolve


class ObservationManager:
    def __init__(self, groups: dict, env):
        self.env = env
        self.groups = {}
        for group, gcfg in groups.items():
            terms = gcfg.terms
            self.groups[group] = [(n, resolve("observation", t.func), t) for n, t in terms.items() if t is not None]
        self.dims = {}
        obs = self.compute()
        for group, value in obs.items():
            self.dims[group] = value.shape[-1]

    def compute_group(self, group: str) -> torch.Tensor:
        parts = []
        for name, func, term in self.groups[group]:
            value = call(func, self.env, term.params)
            if value.ndim == 1:
                value = value.unsqueeze(-1)
            if value.shape[0] != self.env.num_envs or value.ndim != 2:
                raise ValueError(f"observation term {name!r} returned shape {tuple(value.shape)}, expected (num_envs, d)")
            parts.append(value)
        out = torch.cat(parts, dim=-1)
        # A world whose state went non-finite is terminated and reset this step; keep its
        # observation finite so the policy and the normaliser never see NaN.
        return torch.nan_to_num(out, nan=0.0, posinf=0.0, neginf=0.0)

    def compute(self) -> dict[str, torch.Tensor]:
        return {g: self.compute_group(g) for g in self.groups}

    def describe(self) -> str:
        lines = []
        for group, terms in self.groups.items():
            lines.append(f"[{group}] {self.dims.get(group, '?')} dims: " + ", ".join(n for n, _, _ in terms))
        return "\n".join(lines)
