"""Curriculum manager: terms that update other terms' parameters from training progress."""

from __future__ import annotations

from standup.managers.terms import CurriculumTermCfg, call, resolve


class CurriculumManager:
    def __init__(self, cfg: dict[str, CurriculumTermCfg], env):
        self.env = env
        self.terms = [(n, resolve("curriculum", t.func), t) for n, t in cfg.items() if t is not None]
        self.state: dict[str, float] = {}

    def update(self):
        for name, func, term in self.terms:
            value = call(func, self.env, term.params)
            if value is not None:
                self.state[name] = value
