"""Curriculum manager: terms that update other terms' configs from training progress (through the
managers' ``get_term_cfg``/``set_term_cfg``); the value each returns is logged as ``Curriculum/<name>``."""

from __future__ import annotations

from standup.managers.manager_base import ManagerBase
from standup.managers.terms import CurriculumTermCfg


class CurriculumManager(ManagerBase):
    kind = "curriculum"

    def __init__(self, cfg: dict[str, CurriculumTermCfg], env):
        super().__init__(cfg, env)
        self.state: dict[str, float] = {}

    def update(self):
        for name in self.terms:
            value = self._call(name)
            if value is not None:
                self.state[name] = value
