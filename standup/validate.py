"""Numeric sanity of a built config, checked before any world is stepped; errors name the key.

A NaN weight, a zero contact buffer or more minibatches than samples do not crash: they train a
policy on wrong physics or on NaN losses, and exit 0. These checks turn them into errors.
"""

from __future__ import annotations

import difflib
import math
from numbers import Real

# The G1 makes <= 28 contacts (standing; lying <= 20; standup.config.SimCfg): fewer slots drop contacts.
MIN_NCONMAX = 32
MIN_NJMAX = 4 * MIN_NCONMAX  # a pyramidal condim-3 contact takes 4 constraint rows

# rsl_rl.utils.compile_model's modes: the CUDA-graph ones ("reduce-overhead", "max-autotune") replay into one
# output buffer, which the algorithm's several forwards per minibatch overwrite; rsl_rl refuses them late
COMPILE_MODES = (None, "default", "max-autotune-no-cudagraphs")
SCHEDULES = ("adaptive", "fixed")  # rsl_rl's KL-adaptive learning rate, or a fixed one
MATMUL_PRECISIONS = ("highest", "high", "medium")  # torch.set_float32_matmul_precision's


def did_you_mean(name: str, choices, cutoff: float = 0.6) -> str:
    """' Did you mean 'x'?' for the choice nearest ``name`` (difflib), or '' if none is close: the hint every
    unknown-name error in the project ends with."""
    close = difflib.get_close_matches(name, list(choices), n=1, cutoff=cutoff)
    return f" Did you mean {close[0]!r}?" if close else ""


class ConfigValueError(ValueError):
    """A config value is out of range; the message names its key."""


def _numbers(value, key: str):
    """(key, number) for every number in a (nested) dict / list / scalar."""
    if isinstance(value, bool):
        return
    if isinstance(value, Real):
        yield key, value
    elif isinstance(value, dict):
        for k, v in value.items():
            yield from _numbers(v, f"{key}.{k}")
    elif isinstance(value, (list, tuple)):
        for i, v in enumerate(value):
            yield from _numbers(v, f"{key}[{i}]")


def check_finite(value, key: str) -> None:
    for k, v in _numbers(value, key):
        if not math.isfinite(v):
            raise ConfigValueError(f"{k} = {v}: must be a finite number")


def check_at_least(value, minimum, key: str, why: str) -> None:
    if value < minimum:
        raise ConfigValueError(f"{key} = {value}: must be >= {minimum} ({why})")


def check_choice(value, choices, key: str, note: str = "") -> None:
    if value not in choices:
        raise ConfigValueError(f"{key} = {value!r}: must be one of {choices}{note}." + did_you_mean(str(value), choices))


def validate_env(env, prefix: str = "env") -> None:
    """EnvCfg (or the generic ManagerBasedRLEnvCfg): floor contact numbers, action scale, reward scale, every term's weight and numeric params,
    and contact buffers large enough for the robot."""
    for name in ("solref", "solimp", "friction"):
        check_finite(list(getattr(env.floor, name)), f"{prefix}.floor.{name}")
    if hasattr(env, "action_scale"):  # the stand-up EnvCfg's residual scale
        check_finite(env.action_scale, f"{prefix}.action_scale")
    rs = env.reward_scale
    if rs is not None and not (isinstance(rs, Real) and math.isfinite(rs) and rs > 0):
        raise ConfigValueError(f"{prefix}.reward_scale must be a positive number or null (= the policy dt), got {rs!r}")
    for group, terms in (("rewards", env.rewards), ("terminations", env.terminations), ("events", env.events),
                         ("curriculum", env.curriculum)):
        for name, term in terms.items():
            check_finite(dict(term.params), f"{prefix}.{group}.{name}.params")
            if group == "rewards":
                check_finite(term.weight, f"{prefix}.rewards.{name}.weight")
    for group, obs in env.observations.items():
        for name, term in obs.terms.items():
            check_finite(dict(term.params), f"{prefix}.observations.{group}.terms.{name}.params")
    check_at_least(env.sim.nconmax, MIN_NCONMAX, f"{prefix}.sim.nconmax", "the G1 makes up to 28 contacts per world")
    check_at_least(env.sim.preload_workers, 0, f"{prefix}.sim.preload_workers", "threads (0: off)")
    check_at_least(env.sim.njmax, MIN_NJMAX, f"{prefix}.sim.njmax", f"4 constraint rows per contact, {MIN_NCONMAX} "
                   "contacts")


def check_std_schedule(points, key: str) -> None:
    """``agent.std_max``: ``[[progress, std], ...]``, at least one point, progress in [0, 1] and increasing, std > 0."""
    if not isinstance(points, (list, tuple)) or not points:
        raise ConfigValueError(f"{key} = {points!r}: expected a list of [progress, std] points, e.g. "
                               "[[0.5, 1.5], [1.0, 0.3]] (null: no ceiling)")
    last = -1.0
    for i, pt in enumerate(points):
        if not isinstance(pt, (list, tuple)) or len(pt) != 2 or not all(isinstance(v, Real) for v in pt):
            raise ConfigValueError(f"{key}[{i}] = {pt!r}: expected [progress, std], two numbers")
        p, s = float(pt[0]), float(pt[1])
        if not 0.0 <= p <= 1.0 or p <= last:
            raise ConfigValueError(f"{key}[{i}] = {list(pt)}: progress must lie in [0, 1] and increase from point "
                                   "to point")
        if not (math.isfinite(s) and s > 0.0):
            raise ConfigValueError(f"{key}[{i}] = {list(pt)}: the std must be a finite number > 0")
        last = p


def validate_agent(agent, prefix: str = "agent") -> None:
    """AgentCfg: positive intervals and counts; no more minibatches than samples per iteration."""
    check_at_least(agent.num_envs, 1, f"{prefix}.num_envs", "worlds")
    check_at_least(agent.save_interval, 1, f"{prefix}.save_interval", "iterations between checkpoints")
    check_at_least(agent.num_steps_per_env, 1, f"{prefix}.num_steps_per_env", "steps per world per iteration")
    check_at_least(agent.num_mini_batches, 1, f"{prefix}.num_mini_batches", "minibatches per epoch")
    samples = agent.num_envs * agent.num_steps_per_env
    if agent.num_mini_batches > samples:
        raise ConfigValueError(f"{prefix}.num_mini_batches = {agent.num_mini_batches} exceeds the samples per iteration "
                               f"({prefix}.num_envs x {prefix}.num_steps_per_env = {samples}): empty minibatches make "
                               "every loss NaN")
    for name in ("learning_rate", "gamma", "lam", "clip_param", "entropy_coef", "value_loss_coef", "max_grad_norm",
                 "desired_kl", "init_noise_std"):
        check_finite(getattr(agent, name), f"{prefix}.{name}")
    check_choice(agent.schedule, SCHEDULES, f"{prefix}.schedule")
    check_choice(agent.matmul_precision, MATMUL_PRECISIONS, f"{prefix}.matmul_precision",
                 " (torch.set_float32_matmul_precision)")
    if agent.std_max is not None:
        check_std_schedule(agent.std_max, f"{prefix}.std_max")
    mode = agent.torch_compile_mode
    if mode not in COMPILE_MODES:
        raise ConfigValueError(f"{prefix}.torch_compile_mode = {mode!r}: must be null (off) or one of "
                               f"{COMPILE_MODES[1:]} (the CUDA-graph modes clash with rsl_rl's several forwards per "
                               "minibatch)." + did_you_mean(str(mode), COMPILE_MODES[1:]))


def validate(task) -> None:
    """A TaskCfg, before an env or a runner is built from it."""
    validate_env(task.env)
    validate_agent(task.agent)
