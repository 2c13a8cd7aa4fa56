"""Termination manager: OR of failure terms, and of time-out terms (reported separately)."""

from __future__ import annotations

import torch

from standup.managers.manager_base import ManagerBase
from standup.managers.terms import TerminationTermCfg


class TerminationManager(ManagerBase):
    kind = "termination"

    def __init__(self, cfg: dict[str, TerminationTermCfg], env):
        super().__init__(cfg, env)
        self.last = {n: torch.zeros(env.num_envs, dtype=torch.bool, device=env.device) for n in self.terms}

    def compute(self) -> tuple[torch.Tensor, torch.Tensor]:
        """Return (terminated, time_out), both bool (num_envs,)."""
        n = self.env.num_envs
        terminated = torch.zeros(n, dtype=torch.bool, device=self.env.device)
        time_out = torch.zeros_like(terminated)
        for name, (_, term) in self.terms.items():
            value = self._call(name)
            if value.shape != (n,) or value.dtype != torch.bool:
                raise ValueError(f"termination term {name!r} must return bool (num_envs,), got {value.dtype} {tuple(value.shape)}")
            self.last[name] = value
            if term.time_out:
                time_out |= value
            else:
                terminated |= value
        return terminated, time_out & ~terminated
