"""Termination manager: OR of failure terms, and of time-out terms (reported separately)."""

from __future__ import annotations

import torch

from standup.managers.terms import TerminationTermCfg, call, resolve


class TerminationManager:
    def __init__(self, cfg: dict[str, TerminationTermCfg], env):
        self.env = env
        self.terms = [(n, resolve("termination", t.func), t) for n, t in cfg.items() if t is not None]
        self.last = {n: torch.zeros(env.num_envs, dtype=torch.bool, device=env.device) for n, _, _ in self.terms}

    def compute(self) -> tuple[torch.Tensor, torch.Tensor]:
        """Return (terminated, time_out), both bool (num_envs,)."""
        n = self.env.num_envs
        terminated = torch.zeros(n, dtype=torch.bool, device=self.env.device)
        time_out = torch.zeros_like(terminated)
        for name, func, term in self.terms:
            value = call(func, self.env, term.params)
            if value.shape != (n,) or value.dtype != torch.bool:
                raise ValueError(f"termination term {name!r} must return bool (num_envs,), got {value.dtype} {tuple(value.shape)}")
            self.last[name] = value
            if term.time_out:
                time_out |= value
            else:
                terminated |= value
        return terminated, time_out & ~terminated
