"""Term configs and the term registry.

A term is a plain function ``f(env, **params) -> Tensor`` (event terms also take a world mask);
command and action terms, which keep state, are classes ``Term(env, **params)``.
Its config names it by string, so configs serialize to YAML and every weight and parameter can
be overridden from the Hydra command line (``env.rewards.pose.weight=3``).

Names resolve through the registry (``@register("reward")``) or as ``"package.module:function"``
for user terms that live outside standup.
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass, field
from typing import Any, Callable

from standup.validate import did_you_mean

KINDS = ("observation", "reward", "termination", "event", "curriculum", "command", "action")
_REGISTRY: dict[str, dict[str, Callable]] = {k: {} for k in KINDS}
_TERM_MODULES = {
    "observation": "standup.mdp.observations",
    "reward": "standup.mdp.rewards",
    "termination": "standup.mdp.terminations",
    "event": ("standup.mdp.events", "standup.mdp.randomization"),
    "curriculum": "standup.mdp.curriculum",
    "command": "standup.mdp.commands",
    "action": "standup.mdp.actions",
}


def register(kind: str, name: str | None = None):
    """Decorator: make ``func`` available to configs as ``name`` (default: the function's name)."""
    if kind not in KINDS:
        raise ValueError(f"unknown term kind {kind!r}; kinds: {KINDS}")

    def deco(func):
        key = name or func.__name__
        if key in _REGISTRY[kind] and _REGISTRY[kind][key] is not func:
            raise ValueError(f"{kind} term {key!r} registered twice")
        _REGISTRY[kind][key] = func
        return func

    return deco


def writes_model_fields(*names: str):
    """Decorator for an event term that writes per-world model fields (``geom_friction``, ...): the event
    manager collects these names so the env can give every world its own copy before stepping (and any
    CUDA graph capture) starts. The term then writes ``env.sim.model_field(name)`` in place."""

    def deco(func):
        func.model_fields = tuple(names)
        return func

    return deco


def resolve(kind: str, name: str) -> Callable:
    """Look a term function up by registered name or ``module:function`` path."""
    if ":" in name:
        mod, _, attr = name.partition(":")
        try:
            return getattr(importlib.import_module(mod), attr)
        except (ImportError, AttributeError) as e:
            raise KeyError(f"{kind} term {name!r} could not be imported: {e}") from e
    _import_builtin(kind)
    table = _REGISTRY[kind]
    if name not in table:
        raise KeyError(f"unknown {kind} term {name!r}.{did_you_mean(name, table)} Known {kind} terms: {sorted(table)}")
    return table[name]


def _import_builtin(kind: str):
    """Import the module(s) whose decorators register ``kind``'s built-in terms."""
    mods = _TERM_MODULES[kind]
    for mod in (mods,) if isinstance(mods, str) else mods:
        importlib.import_module(mod)


def registered(kind: str) -> list[str]:
    _import_builtin(kind)
    return sorted(_REGISTRY[kind])


@dataclass
class TermCfg:
    """A term: registered function name + keyword parameters."""

    func: str = "???"
    params: dict[str, Any] = field(default_factory=dict)


@dataclass
class RewardTermCfg(TermCfg):
    weight: float = 1.0
    # A per-world factor the term is multiplied by, named from those the env supplies (None: ungated).
    # The env's command terms supply them: the reference-motion command (standup.mdp.commands) supplies
    # the paper's phase gates "track" (w_track = 1 - 0.5 w_t) and "stand" (w_t).
    gate: str | None = None


@dataclass
class TerminationTermCfg(TermCfg):
    time_out: bool = False  # a time limit (bootstrapped by PPO), not a failure


EVENT_MODES = ("startup", "reset", "interval")


@dataclass
class EventTermCfg(TermCfg):
    """An event ``f(env, mask, **params)``, applied to the worlds in ``mask``.

    mode "startup":  once, to every world, when the env is built (before the first step and any
                     CUDA graph capture); the place for per-world model fields (friction, softness).
    mode "reset":    to the worlds being reset, writing the staging state ``env.reset_qpos/qvel``.
    mode "interval": to the worlds whose timer ran out; each world draws its next interval from
                     ``interval_range_s`` [min, max] seconds (again at each of its resets).
    """

    mode: str = "reset"
    interval_range_s: list[float] | None = None  # mode "interval" only


@dataclass
class CurriculumTermCfg(TermCfg):
    pass


@dataclass
class CommandTermCfg(TermCfg):
    """A command term: a class ``Term(env, **params)`` that owns a goal (e.g. a reference motion) and
    its per-world state; it may supply reward gates and an episode length (``standup.managers.command_manager``)."""


@dataclass
class ActionTermCfg(TermCfg):
    """An action term: a class ``Term(env, **params)`` that turns its slice of the policy action into
    actuator commands (``standup.managers.action_manager``)."""
