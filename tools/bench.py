"""Throughput benchmark: raw MuJoCo Warp vs the full stand-up environment vs end-to-end PPO training,
with single-thread CPU MuJoCo as the baseline. Prints one Markdown table.

  python tools/bench.py                              # GPU: 1024 4096 8192 16384 worlds, hard + soft
  python tools/bench.py --worlds 8 --steps 5 --train-worlds 8 --train-iters 1   # CPU smoke
  python tools/bench.py --worlds --train-worlds 8192 --profile events --kernel-cache  # training only
  python tools/bench.py --worlds --train-worlds 8192 --profile events --update rsl_rl sync_free --matmul-precision highest high
  python tools/bench.py --worlds --train-iters 0 --scale 16384   # the largest world count that trains on this card
  python tools/bench.py --worlds 8192 --njmax 400 256 200 --train-iters 0   # the solver's allocated rows a world
  python tools/bench.py --worlds --train-worlds 8192 --train-steps 12 --train-iters 25 --profile off  # 4096 x 24's samples

After the throughput table: end-to-end PPO at --train-worlds (rsl_rl's logger working as in a training
run, with a null writer), its ratio to raw MuJoCo Warp on the same model, world count and process (from the lying
pose, and from the states the training left its worlds in), and
a table of where an iteration's time goes (section timers wrapped around the env's and runner's
methods in this process only, see standup/profiling.py). The measurements are in standup/jobs/benchmark.py;
this file runs them and prints the tables. --kernel-cache adds the first env build's
cost with a cold and a warm Warp kernel cache, and cold with MuJoCo Warp's static step modules compiled by
--preload-workers threads first (env.sim.preload_workers).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import torch  # noqa: E402

from standup.config import SimCfg  # noqa: E402
from standup.sim import floor, scene  # noqa: E402
from standup.sim.warp_sim import ContactOverflowError  # noqa: E402
from standup.jobs.benchmark import (  # noqa: E402
    bench_cpu_mujoco, bench_env, bench_raw, bench_train, first_build, gpu_used_gib,
)
from standup.validate import COMPILE_MODES, MATMUL_PRECISIONS, MIN_NJMAX  # noqa: E402


def raw_env_table(rows) -> str:
    """The raw/env table, a row per (floor, worlds, njmax); a row whose states overflowed its njmax has no rates."""
    lines = ["| floor | worlds | njmax | raw MuJoCo Warp [phys steps/s] | env [policy steps/s] | env [phys steps/s] | "
             "env / raw | contacts mean / max | constraint rows max | GPU mem in use [GiB] (cumulative) | "
             "CPU MuJoCo 1 thread [steps/s] |",
             "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for fl, n, nj, raw, env_rate, ratio, cm, cx, efc, mem, cpu in rows:
        if raw is None:
            lines.append(f"| {fl} | {n} | {nj} | overflow | | | | | > {nj} | | {cpu:,.0f} |")
        else:
            lines.append(f"| {fl} | {n} | {nj} | {raw:,.0f} | {env_rate:,.0f} | {env_rate * 8:,.0f} | {ratio:.2f} | "
                         f"{cm:.1f} / {cx} | {efc} | {mem:.1f} | {cpu:,.0f} |")
    return "\n".join(lines)


def variant(r) -> str:
    """'rsl_rl PPO update' / 'sync_free PPO update, torch.compile default, matmul precision high'."""
    precision = r.get("matmul_precision", "highest")
    return (f"{r['update']} PPO update" + (f", torch.compile {r['compile']}" if r.get("compile") else "")
            + (f", matmul precision {precision}" if precision != "highest" else ""))


def ratio_line(r) -> str:
    phys = r["steps_per_s"] * r["frame_skip"]
    line = (f"Training / raw physics, g1_hard, {r['worlds']} worlds, same process: {r['steps_per_s']:,.0f} policy "
            f"steps/s x {r['frame_skip']} = {phys:,.0f} phys steps/s vs raw MuJoCo Warp {r['raw']:,.0f} phys steps/s "
            f"= {phys / r['raw']:.2f}x (target >= 0.85x)")
    if "raw_train" in r:
        line += (f"; raw from the training's own states (where its worlds were after the timed iterations, "
                 f"{r['raw_train_contacts']:.1f} contacts a world, at most {r['raw_train_rows']} of its "
                 f"{SimCfg.njmax} constraint rows): {r['raw_train']:,.0f} phys steps/s = "
                 f"{phys / r['raw_train']:.2f}x")
    return line


def profile_report(r, prof) -> str:
    how = {"wall": "wall clock (CPU: every op is synchronous)",
           "sync": "wall clock with torch.cuda.synchronize() at every section boundary -- this removes the CPU/GPU "
                   "overlap, so the profiled iteration is slower than the unprofiled one",
           "events": "CUDA events at every boundary (no added syncs): 'ms' = CPU wall time of the section, "
                     "'GPU ms' = GPU-timeline time between its boundaries (idle gaps included)"}[r["profile_mode"]]
    return (f"### Where a training iteration goes: g1_hard, {r['worlds']} worlds x {r['steps_per_env']} steps, "
            f"{r['iters']} iterations, "
            f"{variant(r)}\n\n"
            f"Exclusive time per section (nested sections are subtracted from the one around them), timed by {how}. "
            f"Unprofiled iteration {r['iter_ms']:.1f} ms, profiled {r['profiled_iter_ms']:.1f} ms; logging: "
            f"{'rsl_rl logger with a null writer (as in training)' if r['logging'] else 'off (log_dir=None)'}. "
            "Host-sync points: calls that wait for the device (.item/.cpu/.tolist/nonzero/bool()/float()...); "
            "on CPU counted as if on a GPU. "
            + ("Torch ops: the non-view aten ops of one more, untimed iteration (on a GPU each is a kernel launch; "
               "Warp's physics kernels are not torch ops); tensors from host data: tensors the same iteration made from "
               "Python data (on a GPU, a blocking copy to the device: a host sync the sync column misses)." if "ops" in r else
               f"Torch ops not counted: the counting iteration failed ({r['ops_error']})." if "ops_error" in r else
               "Torch ops not counted under torch.compile.")
            + "\n\n" + prof.table(r["iters"], ops=r.get("ops"), host_data=r.get("host_data")))


def kernel_cache_report(n, device, preload_workers=4) -> str:
    """First-env-build cost with an empty Warp kernel cache (a fresh temp WARP_CACHE_PATH), warm (the same
    folder again, as the default cache is after a first run), and cold again in another empty folder with the
    step's static modules compiled by ``preload_workers`` threads first (``sim.preload_workers``; 0: no such row),
    each in a fresh process."""
    import json
    import os
    import subprocess
    import tempfile

    runs = [("cold (empty WARP_CACHE_PATH)", "a", 0), ("warm (same cache, second process)", "a", 0)]
    if preload_workers:
        runs.append((f"cold, the step's static modules preloaded by {preload_workers} threads "
                     f"(env.sim.preload_workers={preload_workers}; another empty cache)", "b", preload_workers))
    rows = []
    with tempfile.TemporaryDirectory(prefix="warp-cache-") as root:
        for label, cache, workers in runs:
            env = dict(os.environ, WARP_CACHE_PATH=os.path.join(root, cache))
            t = time.perf_counter()
            p = subprocess.run([sys.executable, __file__, "--first-build", "--train-worlds", str(n), "--device", device,
                                "--preload-workers", str(workers)], env=env, capture_output=True, text=True,
                               check=False)
            wall = time.perf_counter() - t
            if p.returncode != 0:
                raise RuntimeError(f"first-build child failed ({p.returncode}):\n{p.stderr[-3000:]}")
            r = json.loads(p.stdout.strip().splitlines()[-1])
            rows.append((label, r, wall))
    lines = [f"### Warp kernel cache: first env build, g1_hard, {n} worlds, device {device}\n",
             "| cache | imports + Warp init [s] | env build [s] | first env.step: kernels + graph capture [s] | process wall [s] |",
             "|---|---:|---:|---:|---:|"]
    for label, r, wall in rows:
        rest = wall - r["env_build_s"] - r["first_step_s"]
        lines.append(f"| {label} | {rest:.1f} | {r['env_build_s']:.1f} | {r['first_step_s']:.1f} | {wall:.1f} |")
    cold, warm = rows[0][2], rows[1][2]
    lines.append(f"\nCold start costs {cold - warm:.1f} s more than warm ({cold:.1f} s vs {warm:.1f} s).")
    if preload_workers:
        lines.append(f"With the preload, cold costs {rows[2][2] - warm:.1f} s more than warm ({rows[2][2]:.1f} s).")
    return "\n".join(lines)


OUT_OF_MEMORY = ("out of memory", "outofmemoryerror", "cudaerrormemoryallocation", "failed to allocate")


def largest_fit(fits, start: int, limit: int, refine: int = 2) -> tuple[int | None, list[int]]:
    """The largest world count ``n`` (a multiple of ``start``) with ``fits(n)`` true: ``start`` doubled until
    ``fits`` fails or ``limit`` is passed, then ``refine`` bisection steps between the last fit and the first
    failure. ``fits`` is called once per count, in the order returned (second value); None if ``start`` fails."""
    tried, best, fail = [], None, None
    n = start
    while n <= limit:
        tried.append(n)
        if not fits(n):
            fail = n
            break
        best, n = n, 2 * n
    for _ in range(refine if best is not None and fail is not None else 0):
        mid = (best + fail) // 2 // start * start
        if mid in (best, fail):
            break
        tried.append(mid)
        if fits(mid):
            best = mid
        else:
            fail = mid
    return best, tried


def scale_child(n, device, motion) -> dict:
    """One PPO iteration of g1_hard at ``n`` worlds (after a warm-up one), the full env, no raw sim beside it:
    policy steps/s and the device memory in use. Run in a fresh process (an out-of-memory error leaves it)."""
    r, _ = bench_train(n, 1, device, motion, profile="off", raw_steps=0)
    cuda = r["device"].startswith("cuda")
    return {"worlds": n, "steps_per_s": r["steps_per_s"], "iter_ms": r["iter_ms"],
            "gpu_used_gib": gpu_used_gib(r["device"]),
            "torch_peak_gib": torch.cuda.max_memory_allocated(r["device"]) / 2**30 if cuda else float("nan")}


def scale_report(start, limit, refine, device, motion) -> str:
    """The largest world count whose training (full env + PPO) fits the card: ``largest_fit`` over fresh
    processes (``--scale-child``). A child that fails for another reason than memory stops the search."""
    import json
    import subprocess

    rows = {}

    def fits(n):
        p = subprocess.run([sys.executable, __file__, "--scale-child", str(n), "--device", device, "--motion", motion],
                           capture_output=True, text=True, check=False)
        if p.returncode == 0:
            rows[n] = json.loads(p.stdout.strip().splitlines()[-1])
            r = rows[n]  # the memory on this line too: a search cut by a timeout keeps it (no table then)
            print(f"  scale {n}: fits, {r['steps_per_s']:,.0f} policy steps/s, {r['gpu_used_gib']:.1f} GiB in use "
                  f"(torch peak {r['torch_peak_gib']:.1f} GiB)", flush=True)
            return True
        if any(k in (p.stdout + p.stderr).lower() for k in OUT_OF_MEMORY):
            rows[n] = None
            print(f"  scale {n}: out of memory", flush=True)
            return False
        raise RuntimeError(f"--scale-child {n} failed ({p.returncode}), not for memory:\n{p.stderr[-3000:]}")

    best, tried = largest_fit(fits, start, limit, refine)
    lines = [f"### Scale: g1_hard training (full env + rsl_rl PPO, 1 iteration after a warm-up), device {device}\n",
             "| worlds | fits | training [policy steps/s] | ms / iteration | device memory in use [GiB] | torch peak [GiB] |",
             "|---:|---|---:|---:|---:|---:|"]
    for n in sorted(tried):
        r = rows[n]
        lines.append(f"| {n} | no: out of memory | | | | |" if r is None else
                     f"| {n} | yes | {r['steps_per_s']:,.0f} | {r['iter_ms']:.0f} | {r['gpu_used_gib']:.1f} | "
                     f"{r['torch_peak_gib']:.1f} |")
    stop = "an out-of-memory count" if any(rows[n] is None for n in tried) else f"--scale-max {limit}"
    lines.append(f"\nLargest world count that trained: {best if best is not None else 'none'} (the search stopped at "
                 f"{stop}).")
    return "\n".join(lines)


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--worlds", type=int, nargs="*", default=[1024, 4096, 8192, 16384],
                   help="world counts of the raw/env table (none: skip the table)")
    p.add_argument("--floors", nargs="+", default=["hard", "soft"])
    p.add_argument("--njmax", type=int, nargs="+", default=[SimCfg.njmax],
                   help="constraint rows allocated a world (env.sim.njmax), each a row of the raw/env table: the "
                        "solver's kernels launch over all of them; a count the states overflow prints 'overflow'")
    p.add_argument("--steps", type=int, default=100, help="policy steps timed per measurement")
    p.add_argument("--train-worlds", type=int, default=8192)
    p.add_argument("--train-iters", type=int, default=3)
    p.add_argument("--train-steps", type=int, default=None, metavar="T",
                   help="steps of each world a rollout (agent.num_steps_per_env; default: the task's), e.g. "
                        "--train-worlds 8192 --train-steps 12 for the samples of 4096 x 24 an iteration")
    p.add_argument("--profile", choices=["auto", "sync", "events", "off"], default="auto",
                   help="time the training iteration's sections (auto: sync on CUDA, wall clock on CPU)")
    p.add_argument("--update", nargs="+", choices=["rsl_rl", "sync_free"], default=["rsl_rl"],
                   help="PPO update(s) to train with, one after the other in this process: rsl_rl's, or "
                        "SyncFreePPO's (agent.sync_free_update=true: one host sync per update)")
    p.add_argument("--compile", nargs="+", choices=["off", *COMPILE_MODES[1:]], default=["off"],
                   help="agent.torch_compile_mode(s) of actor and critic, each trained with every --update")
    p.add_argument("--matmul-precision", nargs="+", choices=list(MATMUL_PRECISIONS), default=["highest"],
                   help="agent.matmul_precision(s), each with every --update and --compile (high: TF32 on the GPU)")
    p.add_argument("--no-train-logging", action="store_true",
                   help="train with log_dir=None (rsl_rl's logger idle) instead of a null writer as in training")
    p.add_argument("--kernel-cache", action="store_true",
                   help="also time the first env build with a cold and a warm Warp kernel cache (2 fresh processes)")
    p.add_argument("--first-build", action="store_true", help=argparse.SUPPRESS)  # the child of --kernel-cache
    p.add_argument("--preload-workers", type=int, default=4, metavar="K",
                   help="--kernel-cache's third row: cold with env.sim.preload_workers=K (0: no such row)")
    p.add_argument("--scale", type=int, default=None, metavar="N",
                   help="also find the largest world count that trains (full env + PPO): N, 2N, 4N, ... each in a "
                        "fresh process until one runs out of memory, then --scale-refine bisection steps")
    p.add_argument("--scale-max", type=int, default=1 << 20, help="largest world count --scale tries")
    p.add_argument("--scale-refine", type=int, default=2, help="bisection steps after the first failure")
    p.add_argument("--scale-child", type=int, default=None, help=argparse.SUPPRESS)  # one count of --scale
    p.add_argument("--device", default="auto")
    p.add_argument("--motion", default="default")
    a = p.parse_args(argv)

    if a.first_build:
        import json

        print(json.dumps(first_build(a.train_worlds, a.device, a.preload_workers)))
        return
    if a.scale_child:
        import json

        print(json.dumps(scale_child(a.scale_child, a.device, a.motion)))
        return
    if a.train_steps is not None and a.train_steps < 1:
        p.error(f"--train-steps {a.train_steps}: need >= 1")
    if min(a.njmax) < MIN_NJMAX:
        p.error(f"--njmax {min(a.njmax)}: the env refuses fewer than {MIN_NJMAX} constraint rows a world "
                "(standup/validate.py MIN_NJMAX)")
    if a.scale is not None and (a.scale < 1 or a.scale_max < a.scale or a.scale_refine < 0):
        p.error(f"--scale {a.scale} --scale-max {a.scale_max} --scale-refine {a.scale_refine}: need 1 <= N <= max, "
                "refine >= 0")

    rows = []
    device = None
    for fl in a.floors if a.worlds else []:
        m = scene.build_model(floor.preset(fl))
        cpu = bench_cpu_mujoco(m)
        for n in a.worlds:
            for nj in a.njmax:
                try:
                    raw, c_mean, c_max, efc_max = bench_raw(m, n, a.steps, a.device, njmax=nj)
                    env_rate, env = bench_env("g1_hard", n, a.steps, a.device, fl, a.motion, njmax=nj)
                except ContactOverflowError as e:  # too few rows for these states: no rate to report
                    rows.append((fl, n, nj, None, None, None, None, None, None, None, cpu))
                    print(f"  {fl} {n} njmax {nj}: overflow ({str(e).splitlines()[0][:120]})", flush=True)
                    continue
                device = env.device
                mem = gpu_used_gib(device)
                rows.append((fl, n, nj, raw, env_rate, env_rate * 8 / raw, c_mean, c_max, efc_max, mem, cpu))
                del env
                print(f"  {fl} {n} njmax {nj}: raw {raw:,.0f} phys/s, env {env_rate:,.0f} policy/s", flush=True)
    dev_name = torch.cuda.get_device_name() if torch.cuda.is_available() and a.device != "cpu" else "cpu"
    print(f"\n## standup benchmark on {dev_name} (frame skip 8, lying G1 + 0.1 rad joint noise)\n", flush=True)
    if rows:
        print(raw_env_table(rows))
    variants = ([(u, None if c == "off" else c, m) for m in a.matmul_precision for c in a.compile for u in a.update]
                if a.train_iters > 0 else [])
    for update, compile_mode, precision in variants:  # each variant printed when measured (time-limited runs)
        train, prof = bench_train(a.train_worlds, a.train_iters, a.device, a.motion, a.profile, a.steps,
                                  logging=not a.no_train_logging, update=update, compile_mode=compile_mode,
                                  matmul_precision=precision, steps_per_env=a.train_steps)
        print(f"\nEnd-to-end PPO (collection + {variant(train)}), g1_hard, {a.train_worlds} worlds x "
              f"{train['steps_per_env']} steps a rollout: "
              f"{train['steps_per_s']:,.0f} policy steps/s ({train['iter_ms']:.1f} ms / iteration; first "
              f"iteration {train['warmup_s']:.1f} s)")
        print(ratio_line(train))
        if prof is not None:
            print()
            print(profile_report(train, prof))
            if prof.missing:
                print(f"\n(not found, not timed: {', '.join(prof.missing)})")
        sys.stdout.flush()
    if a.kernel_cache:
        print()
        print(kernel_cache_report(a.train_worlds, a.device, a.preload_workers))
    if a.scale is not None:
        print()
        print(scale_report(a.scale, a.scale_max, a.scale_refine, a.device, a.motion))


if __name__ == "__main__":
    main()
