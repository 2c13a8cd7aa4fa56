"""Throughput benchmark: raw MuJoCo Warp vs the full stand-up environment vs end-to-end PPO training,
with single-thread CPU MuJoCo as the baseline. Prints one Markdown table.

  python tools/bench.py                              # GPU: 1024 4096 8192 16384 worlds, hard + soft
  python tools/bench.py --worlds 8 --steps 5 --train-worlds 8 --train-iters 1   # CPU smoke
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import mujoco  # noqa: E402
import numpy as np  # noqa: E402
import torch  # noqa: E402

from standup.sim import floor, scene  # noqa: E402
from standup.sim.warp_sim import WarpSim  # noqa: E402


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


def bench_raw(m, n, steps, device, frame_skip=8):
    """Physics steps/s of bare WarpSim (8 substeps per CUDA-graph launch), from a lying pose."""
    sim = WarpSim(m, n, device=device, substeps=frame_skip)
    q = torch.tensor(lying_states(m, n), dtype=torch.float32, device=sim.torch_device)
    sim.set_state(torch.arange(n, device=sim.torch_device), q, torch.zeros(n, m.nv, device=sim.torch_device), q[:, 7:])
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
    return n * steps * frame_skip / dt, float(contacts.mean()), int(contacts.max())


def bench_env(task_name, n, steps, device, floor_name, motion="default"):
    """Policy and physics steps/s of StandUpEnv.step with random actions (all terms, resets)."""
    from standup import tasks
    from standup.envs.standup_env import StandUpEnv

    task = tasks.make_task(task_name)
    task.env.motion = motion
    task.env.floor = floor.preset(floor_name)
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


def bench_train(n, iters, device, motion="default"):
    """End-to-end PPO (collection + update) policy steps/s at ``n`` worlds, g1_hard."""
    from standup import tasks
    from standup.envs.standup_env import StandUpEnv
    from standup.jobs.training import StandUpRunner, rsl_rl_cfg

    task = tasks.make_task("g1_hard")
    task.env.motion = motion
    env = StandUpEnv(task.env, num_envs=n, device=device, log_interval=task.agent.num_steps_per_env)
    cfg = rsl_rl_cfg(task.agent)
    runner = StandUpRunner(env, cfg, log_dir=None, device=str(env.device))
    runner.learn(1)  # warm-up
    sync(env.device)
    t = time.perf_counter()
    runner.learn(iters)
    sync(env.device)
    dt = time.perf_counter() - t
    return n * task.agent.num_steps_per_env * iters / dt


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


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--worlds", type=int, nargs="+", default=[1024, 4096, 8192, 16384])
    p.add_argument("--floors", nargs="+", default=["hard", "soft"])
    p.add_argument("--steps", type=int, default=100, help="policy steps timed per measurement")
    p.add_argument("--train-worlds", type=int, default=8192)
    p.add_argument("--train-iters", type=int, default=3)
    p.add_argument("--device", default="auto")
    p.add_argument("--motion", default="default")
    a = p.parse_args(argv)

    rows = []
    device = None
    for fl in a.floors:
        m = scene.build_model(floor.preset(fl))
        cpu = bench_cpu_mujoco(m)
        for n in a.worlds:
            raw, c_mean, c_max = bench_raw(m, n, a.steps, a.device)
            env_rate, env = bench_env("g1_hard", n, a.steps, a.device, fl, a.motion)
            device = env.device
            mem = gpu_used_gib(device)
            rows.append((fl, n, raw, env_rate, env_rate * 8 / raw, c_mean, c_max, mem, cpu))
            del env
            print(f"  {fl} {n}: raw {raw:,.0f} phys/s, env {env_rate:,.0f} policy/s", flush=True)
    train = bench_train(a.train_worlds, a.train_iters, a.device, a.motion) if a.train_iters > 0 else float("nan")
    dev_name = torch.cuda.get_device_name() if str(device).startswith("cuda") else "cpu"

    print(f"\n## standup benchmark on {dev_name} (frame skip 8, lying G1 + 0.1 rad joint noise)\n")
    print("| floor | worlds | raw MuJoCo Warp [phys steps/s] | env [policy steps/s] | env [phys steps/s] | env / raw | contacts mean / max | GPU mem in use [GiB] (cumulative) | CPU MuJoCo 1 thread [steps/s] |")
    print("|---|---:|---:|---:|---:|---:|---:|---:|---:|")
    for fl, n, raw, env_rate, ratio, cm, cx, mem, cpu in rows:
        print(f"| {fl} | {n} | {raw:,.0f} | {env_rate:,.0f} | {env_rate * 8:,.0f} | {ratio:.2f} | {cm:.1f} / {cx} | {mem:.1f} | {cpu:,.0f} |")
    raw_at = {r[1]: r[2] for r in rows if r[0] == a.floors[0]}
    if a.train_iters > 0:
        ref = raw_at.get(a.train_worlds, float("nan"))
        print(f"\nEnd-to-end PPO (collection + update), g1_hard, {a.train_worlds} worlds: {train:,.0f} policy steps/s "
              f"= {train * 8:,.0f} phys steps/s = {train * 8 / ref:.2f} x raw ({a.floors[0]} floor)")


if __name__ == "__main__":
    main()
