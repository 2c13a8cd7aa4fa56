"""Action manager: splits the policy action over action terms, in config order.

An action term is a class ``Term(env, **params)`` with ``dim`` (its slice of the action vector),
``process(a) -> a`` (e.g. clipped; what the env then exposes as ``env.actions``), ``apply()`` (write the
actuator commands for the next physics steps) and ``reset(mask)`` (the command a reset world holds).
"""

from __future__ import annotations

import torch

from standup.managers.manager_base import ManagerBase
from standup.managers.terms import ActionTermCfg


class ActionManager(ManagerBase):
    kind = "action"

    def __init__(self, cfg: dict[str, ActionTermCfg], env):
        super().__init__(cfg, env)
        if not self.terms:
            raise ValueError("the env needs at least one action term")
        self.active = {name: func(env, **term.params) for name, (func, term) in self.terms.items()}
        self.action_dim = sum(int(t.dim) for t in self.active.values())
        self.action = torch.zeros(env.num_envs, self.action_dim, device=env.device)
        self.prev_action = torch.zeros_like(self.action)

    def set_term_cfg(self, name: str, cfg: ActionTermCfg):
        raise NotImplementedError(f"action term {name!r} is built once with the env")

    def get_term(self, name: str):
        self.get_term_cfg(name)
        return self.active[name]

    def process_action(self, actions: torch.Tensor) -> None:
        """Store the processed action (the previous one becomes ``prev_action``)."""
        self.prev_action = self.action
        parts, i = [], 0
        for term in self.active.values():
            parts.append(term.process(actions[:, i:i + term.dim]))
            i += term.dim
        self.action = parts[0] if len(parts) == 1 else torch.cat(parts, dim=-1)

    def apply_action(self) -> None:
        for term in self.active.values():
            term.apply()

    def reset(self, mask: torch.Tensor) -> None:
        m2 = mask.unsqueeze(-1)
        self.action.masked_fill_(m2, 0.0)
        self.prev_action.masked_fill_(m2, 0.0)
        for term in self.active.values():
            term.reset(mask)
