"""Throughput measurements behind ``tools/bench.py``: bare MuJoCo Warp, the full env's step, end-to-end PPO with
its parts timed (``standup/profiling.py``), single-thread CPU MuJoCo and the first env build. The tool runs them
and prints the tables; nothing here prints."""

from __future__ import annotations

import time

import mujoco
import numpy as np
import torch

from standup.config import SimCfg
from standup.sim import floor
from standup.sim.warp_sim import WarpSim


def lying_states(m, n, noise=0.1, seed=0):
    """The ``fallen`` keyframe with N(0, noise^2) joint noise per world (full lying contacts)."""
    rng = np.random.default_rng(seed)
    q = np.tile(m.key("fallen").qpos, (n, 1))
    q[:, 7:] += noise * rng.standard_normal((n, m.nu))
    q[:, 7:] = np.clip(q[:, 7:], m.jnt_range[1:, 0], m.jnt_range[1:, 1])
    return q


def sync(device):
    if str(device).startswith("cuda"):
        torch.cuda.synchronize()


def gpu_used_gib(device) -> float:
    if not str(device).startswith("cuda"):
        return float("nan")
    free, total = torch.cuda.mem_get_info()
    return (total - free) / 2**30


def bench_raw(m, n, steps, device, frame_skip=8, states=None, njmax=None):
    """(physics steps/s, mean and max active contacts a world, max constraint rows a world) of bare WarpSim (8
    substeps per CUDA-graph launch), from a lying pose or from ``states`` (qpos, qvel, ctrl) of ``n`` worlds, e.g. a
    training's, with the actuators held at ``ctrl``. ``njmax``: the constraint rows allocated a world (None: the
    env's ``SimCfg.njmax``); a count too small for these states raises ContactOverflowError, never a rate."""
    sim = WarpSim(m, n, device=device, substeps=frame_skip, njmax=SimCfg.njmax if njmax is None else njmax)
    ids = torch.arange(n, device=sim.torch_device)
    if states is None:
        q = torch.tensor(lying_states(m, n), dtype=torch.float32, device=sim.torch_device)
        sim.set_state(ids, q, torch.zeros(n, m.nv, device=sim.torch_device), q[:, 7:])
    else:
        sim.set_state(ids, *(x.to(sim.torch_device) for x in states))
    sim.forward()
    sim.step()  # compile / capture
    sync(sim.torch_device)
    t = time.perf_counter()
    for _ in range(steps):
        sim.step()
    sync(sim.torch_device)
    dt = time.perf_counter() - t
    sim.check_overflow()
    contacts = sim.contacts_per_world().float()
    return n * steps * frame_skip / dt, float(contacts.mean()), int(contacts.max()), int(sim.nefc.max())


def bench_env(task_name, n, steps, device, floor_name, motion="default", njmax=None):
    """Policy and physics steps/s of StandUpEnv.step with random actions (all terms, resets)."""
    from standup import tasks
    from standup.envs.standup_env import StandUpEnv

    task = tasks.make_task(task_name)
    task.env.motion = motion
    task.env.floor = floor.preset(floor_name)
    if njmax is not None:
        task.env.sim.njmax = njmax
    env = StandUpEnv(task.env, num_envs=n, device=device)
    act = torch.zeros(n, env.num_actions, device=env.device)
    for _ in range(3):
        env.step(act.normal_(0.0, 0.3))
    sync(env.device)
    t = time.perf_counter()
    for _ in range(steps):
        env.step(act.normal_(0.0, 0.3))
    sync(env.device)
    dt = time.perf_counter() - t
    env.sim.check_overflow()
    return n * steps / dt, env


class _NullWriter:
    """Stands in for the tensorboard/jsonl writer: rsl_rl's logger then does its production per-step and
    per-iteration work (episode bookkeeping, host copies, the console block) without writing files."""

    def add_scalar(self, *args, **kwargs):
        pass


def production_logging(runner):
    """Make ``runner.learn`` log as a training run does (writer set, rank 0) but save no checkpoints."""
    logger = runner.logger
    logger.init_logging_writer = lambda: setattr(logger, "writer", _NullWriter())
    logger.log_dir = "bench-no-checkpoints"  # only joined into the (skipped) checkpoint paths
    runner.save = lambda *args, **kwargs: None


TRAIN_SECTIONS = (  # (object path from (runner, env), attribute, row) in the table's order
    ("env.sim", "step", "physics (env.sim.step)"),
    ("env.observation_manager", "compute", "observation terms"),
    ("env.reward_manager", "compute", "reward terms"),
    ("env.termination_manager", "compute", "termination terms"),
    ("env", "_reset", "resets (event manager + masked writes)"),
    ("env.event_manager", "apply_interval", "interval events"),
    ("env", "_accumulate_log", "episode sums for the log"),
    ("env", "step", "env.step: rest (actions, reference, extras)"),
    ("env", "_flush_log", "env log flush (every log_interval)"),
    ("env.sim", "check_overflow", "overflow check (every sim.overflow_check_interval steps)"),
    ("runner.alg", "act", "policy + value forward (alg.act)"),
    ("runner.alg", "process_env_step", "rollout storage (alg.process_env_step)"),
    ("opr", "check_nan", "rsl_rl check_nan (per step)"),  # off (check_for_nan=False): RolloutFlag instead
    ("RolloutFlag", "step", "NaN/inf flag, obs + rewards (per step, on device)"),
    ("runner.logger", "process_env_step", "rsl_rl logger, per step"),
    ("runner.alg", "compute_returns", "returns + advantages"),
    ("alg_class", "update", "PPO update (alg.update)"),
    ("FiniteGuard", "check_rollout", "NaN guard on the rollout flag (per iteration, before the update)"),
    ("FiniteGuard", "check", "NaN guard on losses + policy std (per iteration)"),
    ("runner.logger", "log", "rsl_rl logger, per iteration (+ console)"),
    ("runner", "learn", "rsl_rl loop: rest"),
)


def wrap_training(prof, runner, env, syncs: bool = True) -> None:
    """Time the training loop's parts by wrapping the live objects' methods (this process only;
    ``prof.restore()`` undoes it). The PPO update and the NaN guard and flag are wrapped on their classes:
    StandUpRunner.learn rebinds ``alg.update`` and ``alg.process_env_step`` on the instance. ``syncs``: count
    host-sync points too (``prof.count_syncs()``)."""
    import rsl_rl.runners.on_policy_runner as opr

    from standup.jobs.training import FiniteGuard, RolloutFlag

    roots = {"env": env, "runner": runner, "opr": opr, "alg_class": type(runner.alg), "FiniteGuard": FiniteGuard,
             "RolloutFlag": RolloutFlag}
    for path, attr, row in TRAIN_SECTIONS:
        head, *rest = path.split(".")
        obj = roots[head]
        for part in rest:
            obj = getattr(obj, part, None)
        prof.wrap(obj, attr, row)
    if syncs:
        prof.count_syncs()


def timed_learn(runner, iters, device, quiet) -> float:
    """Seconds for ``runner.learn(iters)`` (device synchronised before and after; console output to ``quiet``)."""
    import contextlib

    sync(device)
    t = time.perf_counter()
    with contextlib.redirect_stdout(quiet):
        runner.learn(iters)
    sync(device)
    return time.perf_counter() - t


def bench_train(n, iters, device, motion="default", profile="auto", raw_steps=100, logging=True, update="rsl_rl",
                compile_mode=None, matmul_precision="highest", steps_per_env=None):
    """End-to-end PPO (collection + update) at ``n`` worlds, g1_hard, and in the same process the raw
    MuJoCo Warp rate of the same model and world count (``raw_steps`` = 0: not measured, no second sim).
    ``steps_per_env``: ``agent.num_steps_per_env``, the steps of each world a rollout (None: the task's).
    ``update``: "rsl_rl" (its PPO) or "sync_free"
    (:class:`standup.jobs.sync_free_ppo.SyncFreePPO`, ``agent.sync_free_update=true``); ``compile_mode``:
    ``agent.torch_compile_mode`` (None: eager); ``matmul_precision``: ``agent.matmul_precision`` (set for this
    measurement, "highest" again after it). The first, untimed iteration's wall time is returned as
    ``warmup_s`` (it holds torch.compile's compilation). Then, if ``profile`` is not "off", the same number of
    iterations again with section timers: returns (result dict, Profiler or None)."""
    import contextlib
    import io

    from standup import tasks
    from standup.envs.standup_env import StandUpEnv
    from standup.profiling import Profiler
    from standup.jobs.training import StandUpRunner, rsl_rl_cfg

    task = tasks.make_task("g1_hard")
    task.env.motion = motion
    task.agent.sync_free_update = {"rsl_rl": False, "sync_free": True}[update]
    task.agent.torch_compile_mode = compile_mode
    task.agent.matmul_precision = matmul_precision
    if steps_per_env is not None:  # checked by main (--train-steps)
        task.agent.num_steps_per_env = steps_per_env
    fs = task.env.sim.frame_skip
    env = StandUpEnv(task.env, num_envs=n, device=device, log_interval=task.agent.num_steps_per_env)
    raw = bench_raw(env.mj_model, n, raw_steps, device, frame_skip=fs)[0] if raw_steps else float("nan")
    cfg = rsl_rl_cfg(task.agent)
    torch.set_float32_matmul_precision(matmul_precision)  # as tools/train.py sets it
    try:
        quiet = io.StringIO()
        with contextlib.redirect_stdout(quiet):
            runner = StandUpRunner(env, cfg, log_dir=None, device=str(env.device))
            if logging:
                production_logging(runner)
            t0 = time.perf_counter()
            runner.learn(1)  # warm-up (torch.compile compiles here)
            sync(env.device)
            warmup = time.perf_counter() - t0
        dt = timed_learn(runner, iters, env.device, quiet)
        steps = n * task.agent.num_steps_per_env * iters
        out = {"update": update, "compile": compile_mode, "matmul_precision": matmul_precision, "warmup_s": warmup,
               "worlds": n, "steps_per_env": task.agent.num_steps_per_env, "iters": iters, "frame_skip": fs,
               "steps_per_s": steps / dt, "raw": raw, "iter_ms": 1e3 * dt / iters, "logging": logging,
               "device": str(env.device)}
        if raw_steps:  # the same bare stepping from the worlds' states where training left them (rising, standing)
            states = (env.sim.qpos.clone(), env.sim.qvel.clone(), env.sim.ctrl.clone())
            out["raw_train"], out["raw_train_contacts"], _, out["raw_train_rows"] = bench_raw(
                env.mj_model, n, raw_steps, device, fs, states)
        prof = None
        if profile != "off":
            mode = ("sync" if str(env.device).startswith("cuda") else "wall") if profile == "auto" else profile
            prof = Profiler(env.device, mode)
            wrap_training(prof, runner, env)
            try:
                pdt = timed_learn(runner, iters, env.device, quiet)
            finally:
                prof.restore()
            out.update(profiled_iter_ms=1e3 * pdt / iters, profile_mode=prof.mode)
            if compile_mode is None:  # one more iteration, untimed, counting each section's torch ops
                counter = Profiler(env.device, "wall")
                wrap_training(counter, runner, env, syncs=False)
                try:
                    counter.count_ops()
                    timed_learn(runner, 1, env.device, quiet)
                    out["ops"] = counter.ops_per_iteration(1)
                    out["host_data"] = counter.host_data_per_iteration(1)
                except Exception as e:  # a diagnostic after the timed results: its failure is reported, not fatal
                    out["ops_error"] = f"{type(e).__name__}: {e}"
                finally:
                    counter.restore()
        return out, prof
    finally:
        torch.set_float32_matmul_precision("highest")


def bench_cpu_mujoco(m, seconds=2.0):
    d = mujoco.MjData(m)
    d.qpos[:] = lying_states(m, 1)[0]
    d.ctrl[:] = d.qpos[7:]
    mujoco.mj_forward(m, d)
    n, t = 0, time.perf_counter()
    while time.perf_counter() - t < seconds:
        for _ in range(100):
            mujoco.mj_step(m, d)
        n += 100
    return n / (time.perf_counter() - t)


def first_build(n, device, preload_workers=0) -> dict:
    """Seconds to build a g1_hard env (model upload, per-world fields; with ``preload_workers``, the step's
    static modules compiled side by side first) and run its first step (kernels compile, or load from the cache,
    and the CUDA graph is captured). Run in a fresh process."""
    from standup import tasks
    from standup.envs.standup_env import StandUpEnv

    task = tasks.make_task("g1_hard")
    task.env.sim.preload_workers = preload_workers
    t1 = time.perf_counter()
    env = StandUpEnv(task.env, num_envs=n, device=device)
    t2 = time.perf_counter()
    env.step(torch.zeros(n, env.num_actions, device=env.device))
    sync(env.device)
    return {"env_build_s": t2 - t1, "first_step_s": time.perf_counter() - t2}
