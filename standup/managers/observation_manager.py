"""Observation manager: concatenates observation terms, in config order, into groups."""

from __future__ import annotations

import torch

from standup.managers.manager_base import ManagerBase
from standup.managers.terms import TermCfg


class ObservationGroup(ManagerBase):
    """One group's terms, concatenated in config order into (num_envs, d)."""

    kind = "observation"

    def __init__(self, cfg: dict, env, noise: dict[str, float] | None = None, history: int = 1):
        super().__init__(cfg, env)
        self.noise = {k: float(v) for k, v in (noise or {}).items()}
        if isinstance(history, bool) or int(history) != history or history < 1:
            raise ValueError(f"observation history must be a whole number of policy steps >= 1, got {history!r}")
        self.history = int(history)
        self._stack: torch.Tensor | None = None  # (num_envs, history, d): o_t, o_{t-1}, ...
        for name, std in self.noise.items():
            if name not in self.terms:
                raise ValueError(f"observation noise for {name!r}: no such term in the group; terms: {self.names}")
            if not std >= 0:
                raise ValueError(f"observation noise for {name!r}: std must be >= 0, got {std}")

    def compute(self) -> torch.Tensor:
        parts = []
        for name in self.terms:
            value = self._call(name)
            if value.ndim == 1:
                value = value.unsqueeze(-1)
            if value.shape[0] != self.env.num_envs or value.ndim != 2:
                raise ValueError(f"observation term {name!r} returned shape {tuple(value.shape)}, expected (num_envs, d)")
            std = self.noise.get(name, 0.0)
            if std > 0:
                value = value + std * torch.randn_like(value)
            parts.append(value)
        out = torch.cat(parts, dim=-1)
        # A world whose state went non-finite is terminated and reset this step; keep its
        # observation finite so the policy and the normaliser never see NaN.
        out = torch.nan_to_num(out, nan=0.0, posinf=0.0, neginf=0.0)
        return out if self.history == 1 else self._stacked(out)

    def _stacked(self, frame: torch.Tensor) -> torch.Tensor:
        """Push this step's ``frame`` onto the history (call once per env step: the env computes its observation
        once after each step and after a reset). Worlds whose episode has just begun (``episode_length_buf`` 0)
        fill their whole history with it. Masked writes only (no host sync)."""
        filled = frame.unsqueeze(1).expand(-1, self.history, -1)
        if self._stack is None:
            self._stack = filled.clone()
        else:
            fresh = (self.env.episode_length_buf == 0).view(-1, 1, 1)
            shifted = torch.cat((frame.unsqueeze(1), self._stack[:, :-1]), dim=1)
            self._stack = torch.where(fresh, filled, shifted)
        return self._stack.reshape(frame.shape[0], -1)


class ObservationManager:
    def __init__(self, groups: dict, env):
        self.env = env
        self.groups = {group: ObservationGroup(gcfg.terms, env, getattr(gcfg, "noise", None),
                                               getattr(gcfg, "history", 1))
                       for group, gcfg in groups.items()}
        self.dims = {group: value.shape[-1] for group, value in self.compute().items()}

    def compute_group(self, group: str) -> torch.Tensor:
        return self.groups[group].compute()

    def compute(self) -> dict[str, torch.Tensor]:
        return {g: self.compute_group(g) for g in self.groups}

    def get_term_cfg(self, name: str, group: str = "policy") -> TermCfg:
        return self.groups[group].get_term_cfg(name)

    def set_term_cfg(self, name: str, cfg: TermCfg, group: str = "policy"):
        self.groups[group].set_term_cfg(name, cfg)

    def describe(self) -> str:
        lines = []
        for group, terms in self.groups.items():
            stack = f" (x{terms.history} policy steps, newest first)" if terms.history > 1 else ""
            lines.append(f"[{group}] {self.dims.get(group, '?')} dims{stack}: " + ", ".join(terms.names))
        return "\n".join(lines)
