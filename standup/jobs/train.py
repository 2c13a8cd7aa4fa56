"""The body of tools/train.py: compose env + runner from a resolved Hydra config and train."""

from __future__ import annotations

import gc
import inspect
import shlex
import time
from pathlib import Path

import torch
from omegaconf import DictConfig, OmegaConf

from standup.checkpoint import (config_beside, latest_checkpoint, latest_readable_checkpoint, load_checkpoint,
                                remove_stale_temporaries)
from standup.config import TaskCfg
from standup.motion import provenance
from standup.paths import POLICIES
from standup.profiling import process_age, restart_process_clock
from standup.run_dir import RUN_CONFIG, check_free, choose_log_dir
from standup.jobs.training import StandUpRunner, dist_info, rsl_rl_cfg
from standup.validate import validate

TASK_KEYS = ("task_name", "env", "agent", "init_checkpoint")
# init_checkpoint=auto: the shipped hard stage a task fine-tunes, trained with the observation that task uses
# (last action a_{t-1}, policies/README.md): the paper's for g1_soft (and any other task), the proprioceptive
# actor (obs=proprio) for g1_robust.
SHIPPED_HARD = {"g1_soft": "g1_hard_default.pt", "g1_robust": "g1_hard_proprio_default.pt"}


def to_task(cfg: DictConfig) -> TaskCfg:
    """Validate the composed config against the TaskCfg schema and return dataclass objects."""
    schema = OmegaConf.structured(TaskCfg)
    resolved = OmegaConf.to_container(cfg, resolve=True)
    merged = OmegaConf.merge(schema, {k: resolved[k] for k in TASK_KEYS})
    task = OmegaConf.to_object(merged)
    obs = resolved.get("obs")
    if obs not in (None, "", "task"):  # top-level obs=<set>: replaces the task's observation groups
        from standup.tasks.mdp_tables import OBSERVATION_SETS

        if obs not in OBSERVATION_SETS:
            raise ValueError(f"obs={obs!r}: known observation sets {sorted(OBSERVATION_SETS)} (or null: the task's own)")
        task.env.observations = OBSERVATION_SETS[obs]()
    start = resolved.get("start")
    if start not in (None, "", "task"):  # top-level start=<name> or start={name:<name>,<param>:<value>}
        apply_start(task, start)
    return task


def override_keys(overrides: list[str]) -> set[str]:
    """The dotted keys that command-line overrides set (``agent.num_envs=4096`` -> ``agent.num_envs``)."""
    return {o.lstrip("+~").split("=", 1)[0] for o in overrides if "=" in o}


def apply_recipe(cfg: DictConfig, overrides: list[str]) -> DictConfig:
    """``cfg`` with the settings of its top-level ``recipe`` (``tasks/recipes.py``) for its task, except those of
    the keys ``overrides`` set (the command line wins); ``cfg`` itself when ``recipe`` is null. A resumed run keeps
    its saved config's values (:func:`run` applies a recipe only when a run starts)."""
    name = cfg.get("recipe")
    if name in (None, "", "none", "null"):
        return cfg
    from standup.tasks.recipes import recipe_overrides

    mine = override_keys(overrides)
    out = cfg.copy()
    for key, value in recipe_overrides(str(name), str(cfg.task_name)).items():
        if key not in mine:
            OmegaConf.update(out, key, value, merge=False)
    return out


def apply_start(task: TaskCfg, start) -> None:
    """Where episodes begin (top-level ``start=``): a name of ``tasks/mdp_tables.py START_STATES``, or a mapping
    with its ``name`` and the option's parameters, e.g. ``start={name:curriculum,until:0.5}``."""
    from standup.tasks.mdp_tables import START_STATES

    params = dict(start) if isinstance(start, dict) else {"name": start}
    name = params.pop("name", None)
    if name not in START_STATES:
        raise ValueError(f"start={start!r}: known start states {sorted(START_STATES)} (or null: the task's own); "
                         "parameters as start={name:curriculum,until:0.5}")
    takes = [k for k in inspect.signature(START_STATES[name]).parameters if k != "env"]
    unknown = sorted(set(params) - set(takes))
    if unknown:
        raise ValueError(f"start={name}: unknown parameter(s) {unknown}; it takes {takes or 'none'}")
    if "start_frame" not in task.env.events:
        raise ValueError(f"start={name!r}: task {task.task_name} has no start_frame event to set")
    START_STATES[name](task.env, **params)


def resolve_init_checkpoint(value, motion: str, task_name: str = "g1_soft") -> str | None:
    if value in (None, "", "none", "null"):
        return None
    if value == "auto":
        name = SHIPPED_HARD.get(task_name, SHIPPED_HARD["g1_soft"])
        shipped = POLICIES / name
        if motion != "default":
            raise ValueError(
                f"{task_name} fine-tunes a hard-stage policy, and the shipped one ({name}) is for the default motion "
                f"only: pass init_checkpoint=<your g1_hard run>/model_<iter>.pt for motion={motion!r} "
                "(or init_checkpoint=null to train from scratch)"
            )
        if not shipped.exists():
            raise FileNotFoundError(f"{shipped} not found: pass init_checkpoint=<g1_hard checkpoint> or null")
        return str(shipped)
    path = Path(value)
    if path.is_dir():
        path = latest_checkpoint(path)
    if not path.exists():
        raise FileNotFoundError(f"init_checkpoint {value!r} does not exist")
    return str(path)


def observation_differences(init: str | Path, task: TaskCfg) -> list[str]:
    """Where the observation the checkpoint ``init`` was trained with (its config: ``<name>.yaml`` or the run's
    config.yaml beside it) differs from ``task``'s, as ``<key>: <there> there, <here> here``; a fine-tune from a
    policy that saw another observation starts off the inputs it learned on."""
    cfg = config_beside(init)
    if cfg is None:
        return [f"no config beside {init}: the observation it was trained with is unknown"]
    try:
        theirs = to_task(load_run_config(cfg)).env.observations
    except Exception as e:  # noqa: BLE001 - a config of another version: say so, the fine-tune goes on
        return [f"{cfg} does not read as a task config ({type(e).__name__}: {e}): the observation is not checked"]
    a, b = (OmegaConf.to_container(OmegaConf.structured({"o": o}))["o"] for o in (theirs, task.env.observations))
    out: list[str] = []

    def walk(x, y, key):
        if isinstance(x, dict) and isinstance(y, dict):
            for k in sorted(set(x) | set(y), key=str):
                walk(x.get(k, "unset"), y.get(k, "unset"), f"{key}.{k}" if key else str(k))
        elif x != y:
            out.append(f"{key}: {x} there, {y} here")

    walk(a, b, "")
    return out


def load_run_config(path: Path) -> DictConfig:
    """A run's saved config.yaml; a damaged (e.g. truncated) one is named, not a KeyError later."""
    if not path.exists():
        raise FileNotFoundError(f"cannot resume {path.parent}: no {RUN_CONFIG} there")
    try:
        base = OmegaConf.load(path)
    except Exception as e:  # noqa: BLE001 - yaml's scanner/parser errors
        raise ValueError(f"{path} is damaged (not valid YAML: {type(e).__name__}); restore it to resume the run") from None
    missing = [k for k in (*TASK_KEYS, "seed", "checkpoint_dir") if not isinstance(base, DictConfig) or k not in base]
    if missing:
        raise ValueError(f"{path} is damaged (truncated?): it lacks {missing}; restore it (a copy of the same task's "
                         "config) to resume the run")
    return base


def hydra_context() -> tuple[list[str], str | None]:
    """(command-line overrides, Hydra's run folder), or ([], None) when called from Python without Hydra."""
    from hydra.core.hydra_config import HydraConfig

    if not HydraConfig.initialized():
        return [], None
    hc = HydraConfig.get()
    return list(hc.overrides.task), hc.runtime.output_dir


def resumed_config(cfg: DictConfig, run_dir: Path, overrides: list[str]) -> DictConfig:
    """The config a run was started with (its saved config.yaml) plus this invocation's overrides,
    so ``resume=<run>`` continues the same task even if ``task=`` is not repeated."""
    base = load_run_config(run_dir / RUN_CONFIG)
    extra = [o for o in overrides if not o.lstrip("+~").startswith(("resume=", "task=", "hydra."))]
    for o in overrides:
        if o.startswith("task=") and o != f"task={base.task_name}":
            raise ValueError(f"resume={run_dir} is a {base.task_name} run; drop {o!r} or start a new run")
    merged = OmegaConf.merge(base, OmegaConf.from_dotlist(extra))
    merged.resume = str(run_dir)
    if not any(o.startswith("then=") for o in extra):  # a next stage belongs to the command that names it
        merged.then = None
    return merged


def started(what: str, since: str = "the process started") -> None:
    """Print how long after the process's start ``what`` happened (imports, CUDA and Warp set-up before the env is
    built; the first iteration's kernel loading and graph capture are in its own time)."""
    age = process_age()
    if age is not None:
        print(f"[standup] {what} {age:.1f} s after {since}", flush=True)


def run(cfg: DictConfig, context: tuple[list[str], str | None] | None = None,
        since: str = "the process started") -> Path:
    """Train from a composed config (tools/train.py) or one built with OmegaConf (a notebook: no Hydra).
    ``context``: (command-line overrides, Hydra's run folder), by default Hydra's (:func:`hydra_context`). Without
    Hydra, the overrides name the keys that win over a ``recipe`` (:func:`apply_recipe`): ``run(cfg)`` alone applies
    every key of the recipe over ``cfg``'s."""
    from standup.envs.standup_env import StandUpEnv

    overrides, hydra_dir = hydra_context() if context is None else context
    if cfg.get("resume"):
        cfg = resumed_config(cfg, Path(cfg.resume), overrides)
    else:
        cfg = apply_recipe(cfg, overrides)
    task = to_task(cfg)
    validate(task)
    agent = task.agent
    rank, local_rank, world = dist_info()
    device = cfg.get("device", "auto")
    if world > 1 and device in ("auto", "cuda"):
        from standup.sim.warp_sim import resolve_device

        device = f"cuda:{local_rank}" if resolve_device("auto").startswith("cuda") else "cpu"
    writer = rank == 0
    log_dir = choose_log_dir(cfg, hydra_dir, check=writer)
    ckpt = None
    if cfg.get("resume"):
        if writer:
            remove_stale_temporaries(log_dir)
        ckpt = latest_readable_checkpoint(log_dir)
    torch.manual_seed(int(cfg.get("seed", 1)) + rank)  # each rank explores differently
    if writer:
        log_dir.mkdir(parents=True, exist_ok=True)
    else:
        print(f"[standup] rank {rank}/{world}: stepping its own worlds; rank 0 logs and writes checkpoints", flush=True)

    env = StandUpEnv(task.env, num_envs=agent.num_envs, device=device, log_interval=agent.num_steps_per_env,
                     training_horizon=agent.max_iterations * agent.num_steps_per_env)
    print(f"[standup] task={task.task_name} device={env.device} worlds={env.num_envs} floor={task.env.floor.name} "
          f"motion={env.motion.source} ({env.num_frames} frames, {env.motion.duration:.2f} s) "
          f"episode={env.max_episode_length} steps of {env.dt * 1000:.0f} ms", flush=True)
    print(env.observation_manager.describe(), flush=True)
    started("env built", since)

    train_cfg = rsl_rl_cfg(agent, logger=cfg.get("logger", "tensorboard"),
                           wandb_project=cfg.get("wandb_project", "standup"), run_name=task.task_name,
                           env_groups=list(env.observation_manager.groups))
    if writer:
        OmegaConf.save(cfg, log_dir / RUN_CONFIG, resolve=True)  # the resolved config beside the checkpoints
    env.stagger_episodes()
    torch.set_float32_matmul_precision(agent.matmul_precision)  # process-wide: the actor's and critic's matmuls
    if agent.matmul_precision != "highest":
        print(f"[standup] float32 matmul precision: {agent.matmul_precision}", flush=True)
    runner = StandUpRunner(env, train_cfg, log_dir=str(log_dir) if writer else None, device=str(env.device))
    if ckpt is not None:
        runner.resume(str(ckpt))
        print(f"[standup] resumed {ckpt} at iteration {runner.current_learning_iteration}", flush=True)
    else:
        init = resolve_init_checkpoint(task.init_checkpoint, task.env.motion, task.task_name)
        if init:
            runner.init_from(init)
            print(f"[standup] initialised from {init}", flush=True)
            for d in observation_differences(init, task):
                print(f"[standup] warning: {init} was trained with another observation: {d}", flush=True)
            for d in provenance.check(load_checkpoint(init), env.motion) or []:
                print(f"[standup] warning: {init} was trained on another reference: {d}", flush=True)
    started("runner ready", since)
    remaining = agent.max_iterations - runner.current_learning_iteration
    t0 = time.time()
    if remaining > 0:
        runner.learn(num_learning_iterations=remaining)
    dt = time.time() - t0
    steps = max(remaining, 0) * agent.num_steps_per_env * env.num_envs
    print(f"[standup] rank {rank}/{world}: trained {remaining} iterations, {steps} policy steps in {dt:.1f} s "
          f"({steps / max(dt, 1e-9):.0f} steps/s) -> {log_dir}", flush=True)
    started("trained", since)
    if world > 1:
        checksum = sum(float(p.detach().double().sum()) for p in runner.alg.get_policy().parameters())
        print(f"[standup] rank {rank}/{world}: actor parameter checksum {checksum:.12e}", flush=True)
        torch.distributed.barrier()
        torch.distributed.destroy_process_group()
    return log_dir


# What a next stage (then=) takes from the stage before it unless it names them itself: the demonstration, the seed,
# where and how it runs, and the recipe. Everything else (iterations, worlds, start states, ...) is the next task's own,
# its recipe's settings for it, or its overrides.
INHERITED = ("motion", "seed", "device", "logger", "wandb_project", "recipe")


def next_stage_overrides(cfg: DictConfig, first_dir: Path | None) -> list[str]:
    """The overrides of the stage ``cfg.then`` names: a task name (``then=g1_soft``) or a quoted string of
    overrides (``then='task=g1_soft agent.max_iterations=100 checkpoint_dir=logs/soft'``), plus the
    :data:`INHERITED` values of ``cfg`` and ``init_checkpoint=<first_dir>`` (the first stage's folder: its last
    checkpoint) where it names none of them; None ``first_dir``: the init checkpoint is left out (a check of the
    rest before the first stage trains)."""
    then = cfg.get("then")
    if not isinstance(then, str) or not then.strip():
        raise ValueError(f"then={then!r}: expected a task name (then=g1_soft) or a quoted string of overrides "
                         "(then='task=g1_soft agent.max_iterations=100')")
    words = shlex.split(then)
    if len(words) == 1 and "=" not in words[0]:
        words = [f"task={words[0]}"]
    bad = [w for w in words if "=" not in w]
    if bad:
        raise ValueError(f"then={then!r}: {bad} are not overrides (key=value)")
    keys = {w.split("=", 1)[0].lstrip("+~") for w in words}
    if "task" not in keys:
        raise ValueError(f"then={then!r}: name the next stage's task (task=<name>)")
    for k in ("resume", "then"):
        if k in keys:
            raise ValueError(f"then={then!r}: {k}= has no place in a next stage (it starts a new run)")
    out = [f"{k}={cfg.get(k)}" for k in INHERITED if k not in keys and cfg.get(k) is not None]
    if first_dir is not None and "init_checkpoint" not in keys:
        out.append(f"init_checkpoint={first_dir}")
    return out + words


def compose_next_stage(cfg: DictConfig, first_dir: Path | None) -> tuple[DictConfig, list[str]]:
    """The next stage's config, composed by Hydra as ``tools/train.py <its overrides>`` would, and the overrides."""
    from hydra import compose

    overrides = next_stage_overrides(cfg, first_dir)
    return compose(config_name="config", overrides=overrides), overrides


def run_stages(cfg: DictConfig) -> list[Path]:
    """``run(cfg)``, then the stage ``then=`` names in the same process (tools/train.py task=g1_hard then=g1_soft):
    it fine-tunes the first stage's last checkpoint without a second process's start-up (imports, CUDA set-up,
    loading the compiled kernels). Its clock (``Perf/process_age``) starts where the first stage ended, so the two
    stages' logs add up to the process's wall-clock as two processes' would. The next stage is checked before the
    first trains (its task, overrides, config and folder)."""
    if not cfg.get("then"):
        return [run(cfg)]
    if dist_info()[2] > 1:  # each rank would build, train and tear down its process group twice
        raise ValueError("then= trains the next stage in the same process, which torchrun's ranks do not: run the "
                         "stages as two commands (init_checkpoint=<the first stage's folder>)")
    this = resumed_config(cfg, Path(cfg.resume), hydra_context()[0]) if cfg.get("resume") else cfg
    nxt, words = compose_next_stage(this, None)
    # an error in the next stage's settings (its recipe's included) or folder is named now, not after the first stage
    validate(to_task(apply_recipe(nxt, words)))
    if nxt.get("checkpoint_dir"):
        check_free(Path(nxt.checkpoint_dir))
    first = run(cfg)
    gc.collect()  # the first stage's env and runner: their GPU memory back before the next one is built
    if torch.cuda.is_available():
        torch.cuda.empty_cache()
    nxt, overrides = compose_next_stage(this, first)
    nxt.then = None
    print(f"[standup] next stage (then=): {' '.join(overrides)}", flush=True)
    restart_process_clock()
    return [first, run(nxt, context=(overrides, None), since="the stage before it ended")]
