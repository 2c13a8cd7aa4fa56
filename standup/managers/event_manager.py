"""Event manager: events ``f(env, mask, **params)`` by mode, applied in config order.

* ``startup`` events run once on every world (``apply_startup``), when the env is built.
* ``reset`` events write the env's staging state (``env.reset_qpos``/``env.reset_qvel``) for all
  worlds; the env then commits it only where the reset mask is set.
* ``interval`` events fire on the worlds whose timer ran out (``apply_interval(dt)``, once a policy
  step); each world then draws its next interval from the term's ``interval_range_s``, and draws a
  fresh one when it is reset.

Masks, not index lists: no host syncs. ``model_fields`` lists the per-world model fields the terms
declare (``standup.managers.terms.writes_model_fields``), for the env to expand before stepping.
"""

from __future__ import annotations

import torch

from standup.managers.manager_base import ManagerBase
from standup.managers.terms import EVENT_MODES, EventTermCfg


class EventManager(ManagerBase):
    kind = "event"
    num_leading = 2  # env, mask

    def __init__(self, cfg: dict[str, EventTermCfg], env):
        super().__init__(cfg, env)
        n = env.num_envs
        self.time_left = {k: torch.zeros(n, device=env.device) for k in self.mode_names("interval")}
        all_worlds = torch.ones(n, dtype=torch.bool, device=env.device)
        for name in self.time_left:
            self._draw_interval(name, all_worlds)

    def _check_term(self, name, term, func):
        if term.mode not in EVENT_MODES:
            raise ValueError(f"event term {name!r}: mode must be one of {EVENT_MODES}, got {term.mode!r}")
        r = term.interval_range_s
        if term.mode == "interval":
            if r is None or len(r) != 2 or not 0 < r[0] <= r[1]:
                raise ValueError(f"event term {name!r}: mode 'interval' needs interval_range_s = [min, max] "
                                 f"seconds with 0 < min <= max, got {r!r}")
        elif r is not None:
            raise ValueError(f"event term {name!r}: interval_range_s is for mode 'interval' only (mode {term.mode!r})")

    def mode_names(self, mode: str) -> list[str]:
        return [k for k, (_, t) in self.terms.items() if t.mode == mode]

    @property
    def model_fields(self) -> tuple[str, ...]:
        """Model fields the terms write per world, in first-use order, without repeats."""
        out: dict[str, None] = {}
        for func, _ in self.terms.values():
            out.update(dict.fromkeys(getattr(func, "model_fields", ())))
        return tuple(out)

    def _draw_interval(self, name: str, mask: torch.Tensor):
        lo, hi = self.terms[name][1].interval_range_s
        t = lo + (hi - lo) * torch.rand(self.env.num_envs, device=self.env.device)
        self.time_left[name] = torch.where(mask, t, self.time_left[name])

    def apply_startup(self):
        mask = torch.ones(self.env.num_envs, dtype=torch.bool, device=self.env.device)
        for name in self.mode_names("startup"):
            self._call(name, mask)

    def apply_reset(self, mask: torch.Tensor):
        for name in self.mode_names("reset"):
            self._call(name, mask)
        for name in self.time_left:  # a reset world starts a fresh interval
            self._draw_interval(name, mask)

    def apply_interval(self, dt: float):
        for name in self.time_left:
            self.time_left[name] -= dt
            due = self.time_left[name] <= 1e-6
            self._call(name, due)
            self._draw_interval(name, due)
