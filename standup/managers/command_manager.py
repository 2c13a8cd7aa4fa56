"""Command manager: stateful command terms (goals the policy is asked to follow, e.g. a reference motion).

A command term is a class ``Term(env, **params)`` with

* ``update(stage)``: called by the env after the physics (``"step"``) and after the rewards (``"reward"``)
  of every policy step; a term updates at the stage it is configured for;
* ``reset(mask)``: after the worlds in ``mask`` were reset (masked tensor ops, no host sync);

and optionally ``gate_names``/``gates()`` (per-world factors reward terms may name as their ``gate``),
``episode_steps`` (the episode length it defines, in policy steps) and ``episode_log(done)`` (sums over
the finished episodes, logged as ``Episode/<key>`` per episode).
"""

from __future__ import annotations

import torch

from standup.managers.manager_base import ManagerBase
from standup.managers.terms import CommandTermCfg

UPDATE_STAGES = ("step", "reward")


class CommandManager(ManagerBase):
    kind = "command"

    def __init__(self, cfg: dict[str, CommandTermCfg], env):
        super().__init__(cfg, env)
        self.active = {name: func(env, **term.params) for name, (func, term) in self.terms.items()}

    def set_term_cfg(self, name: str, cfg: CommandTermCfg):
        raise NotImplementedError(f"command term {name!r} keeps per-world state and is built once with the env")

    def get_term(self, name: str):
        """The live term object ``name``."""
        self.get_term_cfg(name)  # exists (KeyError with a close match otherwise)
        return self.active[name]

    def update(self, stage: str) -> None:
        for term in self.active.values():
            term.update(stage)

    def reset(self, mask: torch.Tensor) -> None:
        for term in self.active.values():
            term.reset(mask)

    @property
    def gate_names(self) -> tuple[str, ...]:
        return tuple(g for term in self.active.values() for g in getattr(term, "gate_names", ()))

    def gates(self) -> dict[str, torch.Tensor]:
        out: dict[str, torch.Tensor] = {}
        for term in self.active.values():
            if getattr(term, "gate_names", ()):
                out.update(term.gates())
        return out

    def episode_steps(self) -> int | None:
        """The longest episode any term defines (policy steps), or None if none does."""
        steps = [int(t.episode_steps) for t in self.active.values() if getattr(t, "episode_steps", None) is not None]
        return max(steps) if steps else None

    def episode_log(self, done: torch.Tensor) -> dict[str, torch.Tensor]:
        out: dict[str, torch.Tensor] = {}
        for term in self.active.values():
            if hasattr(term, "episode_log"):
                out.update(term.episode_log(done))
        return out
