"""Event manager: reset events applied, in config order, to the worlds in a mask.

Reset events write into the env's staging state (``env.reset_qpos``/``env.reset_qvel``) for all
worlds; the env then commits it only where the mask is set. No index lists, no host syncs.
"""

from __future__ import annotations

import torch

from standup.managers.terms import EventTermCfg, call, resolve


class EventManager:
    def __init__(self, cfg: dict[str, EventTermCfg], env):
        self.env = env
        self.cfg = cfg
        self.terms = []
        for name, term in cfg.items():
            if term is None:
                continue
            if term.mode != "reset":
                raise ValueError(f"event term {name!r}: unsupported mode {term.mode!r} (only 'reset')")
            self.terms.append((name, resolve("event", term.func), term))

    def apply_reset(self, mask: torch.Tensor):
        for _, func, term in self.terms:
            call(func, self.env, term.params, mask)
