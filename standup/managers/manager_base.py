"""The base every manager shares: resolve its terms and check their parameters when it is built.

A term's parameters are checked against its function's signature once, at build time (and again
on ``set_term_cfg``), so a misspelt or missing parameter fails before the first step, naming the
term, the parameter and the accepted ones. Calls then pass the parameters straight through: a
``TypeError`` raised inside a term is that term's own error and propagates unchanged.
"""

from __future__ import annotations

import inspect
from typing import Callable

from standup.managers.terms import TermCfg, resolve
from standup.validate import did_you_mean


def term_params(func: Callable, num_leading: int) -> tuple[set[str] | None, set[str]]:
    """(accepted, required) keyword parameters of ``func`` after its ``num_leading`` positional ones
    (``env``, and the mask for events). ``accepted`` is None when ``func`` takes ``**kwargs``."""
    sig = inspect.signature(func)
    params = list(sig.parameters.values())
    positional = [p for p in params if p.kind in (p.POSITIONAL_ONLY, p.POSITIONAL_OR_KEYWORD)]
    if len(positional) < num_leading and not any(p.kind == p.VAR_POSITIONAL for p in params):
        raise TypeError(f"takes {len(positional)} positional argument(s), a term needs {num_leading} "
                        f"({'env, mask' if num_leading == 2 else 'env'}) before its parameters")
    rest = [p for p in params[num_leading:] if p.kind in (p.POSITIONAL_OR_KEYWORD, p.KEYWORD_ONLY)]
    required = {p.name for p in rest if p.default is p.empty}
    if any(p.kind == p.VAR_KEYWORD for p in params):
        return None, required
    return {p.name for p in rest}, required


def check_params(kind: str, name: str, term: TermCfg, accepted: set[str] | None, required: set[str]):
    """Raise a ValueError naming the term, the parameter and the accepted ones (with a close match)."""
    where = f"{kind} term {name!r} ({term.func})"
    given = set(term.params)
    if accepted is not None:
        for p in sorted(given - accepted):
            raise ValueError(f"{where}: unknown parameter {p!r}.{did_you_mean(p, accepted)} Accepted parameters: {sorted(accepted)}")
    missing = sorted(required - given)
    if missing:
        raise ValueError(f"{where}: missing parameter(s) {missing}. Accepted parameters: {sorted(accepted or required)}")


class ManagerBase:
    """Terms of one ``kind`` by name: ``self.terms[name] = (func, cfg)`` in config order.

    Subclasses set ``kind`` and ``num_leading`` (positional arguments before the parameters) and may
    override ``_check_term`` for the fields of their own term config (weights, gates, modes)."""

    kind: str = ""
    num_leading: int = 1  # env

    def __init__(self, cfg: dict[str, TermCfg], env):
        self.env = env
        self.terms: dict[str, tuple[Callable, TermCfg]] = {}
        self._signatures: dict[str, tuple[set[str] | None, set[str]]] = {}
        for name, term in cfg.items():
            if term is None:  # a task may drop a term by setting it to null
                continue
            self.terms[name] = self._build_term(name, term)

    @property
    def names(self) -> list[str]:
        return list(self.terms)

    def _build_term(self, name: str, term: TermCfg) -> tuple[Callable, TermCfg]:
        func = resolve(self.kind, term.func)
        if term.func not in self._signatures:
            try:
                self._signatures[term.func] = term_params(func, self.num_leading)
            except TypeError as e:
                raise TypeError(f"{self.kind} term {name!r} ({term.func}) {e}") from None
        check_params(self.kind, name, term, *self._signatures[term.func])
        self._check_term(name, term, func)
        return func, term

    def _check_term(self, name: str, term: TermCfg, func: Callable):
        """Subclass hook: validate the term's manager-specific config fields."""

    def get_term_cfg(self, name: str) -> TermCfg:
        """The live config of term ``name`` (its ``params`` are what the next call receives)."""
        if name not in self.terms:
            raise KeyError(f"no {self.kind} term {name!r}.{did_you_mean(name, self.terms)} Terms: {self.names}")
        return self.terms[name][1]

    def set_term_cfg(self, name: str, cfg: TermCfg):
        """Replace term ``name``'s config (checked like at build time; its function may change too)."""
        self.get_term_cfg(name)  # exists
        self.terms[name] = self._build_term(name, cfg)

    def _call(self, name: str, *args):
        func, term = self.terms[name]
        return func(self.env, *args, **term.params)
