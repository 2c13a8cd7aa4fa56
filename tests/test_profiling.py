"""standup/profiling.py, standup/jobs/benchmark.py and the training split / ratio lines of tools/bench.py."""

import re
import subprocess
import sys
import time
from pathlib import Path

import pytest
import torch

from standup.jobs import benchmark
from standup.profiling import OUTSIDE, Profiler

ROOT = Path(__file__).resolve().parent.parent


class Loop:
    def outer(self):
        time.sleep(0.03)
        self.inner()
        x = torch.ones(3)
        bool(x.any())            # 1 host-sync point
        x.cpu().numpy()          # 1: the .cpu() transfer; .numpy() of its result is on the host already
        f"{x.sum():.2f}"         # 1: format -> item is counted once

    def inner(self):
        time.sleep(0.01)
        torch.zeros(1).item()    # 1



def load_bench():
    import importlib.util

    spec = importlib.util.spec_from_file_location("bench", ROOT / "tools" / "bench.py")
    bench = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(bench)
    return bench

@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="process_age reads Linux's /proc")
def test_process_age_counts_from_the_process_start_not_from_the_import():
    # a child that sleeps 1.5 s before it imports: its age after the import is at least that, and the parent's
    # wall-clock around the whole child bounds it from above
    code = ("import time; time.sleep(1.5); from standup.profiling import process_age; "
            "t = time.time(); a = process_age(); print(a, time.time() - t)")
    t0 = time.time()
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True,
                         cwd=Path(__file__).resolve().parent.parent).stdout.split()
    wall = time.time() - t0
    age = float(out[0])
    assert 1.5 <= age <= wall + 0.02  # /proc's start time is in clock ticks (10 ms)


def test_nested_sections_are_exclusive_and_add_up_to_the_wall_time():
    loop = Loop()
    with Profiler("cpu") as p:
        assert p.wrap(loop, "outer", "outer") and p.wrap(Loop, "inner", "inner")
        assert not p.wrap(loop, "absent", "nope")
        p.count_syncs()
        t = time.perf_counter()
        loop.outer()
        loop.outer()
        wall = time.perf_counter() - t
    rows = {r["section"]: r for r in p.rows(2)}
    assert set(rows) == {"outer", "inner"} and p.missing == ["nope"]
    assert rows["inner"]["ms"] == pytest.approx(10, abs=8) and rows["outer"]["ms"] == pytest.approx(30, abs=15)
    # disjoint rows: they sum to the outermost section's wall time (only the wrapper's own entry is outside)
    assert sum(r["ms"] for r in rows.values()) * 2 == pytest.approx(1e3 * wall, rel=0.02, abs=1.0)
    assert rows["outer"]["syncs"] == 3 and rows["inner"]["syncs"] == 1
    assert rows["outer"]["calls"] == 1 and rows["inner"]["calls"] == 1
    assert "| **total** |" in p.table(2)


def test_restore_undoes_every_wrap_and_hook():
    loop, bound_inner, tensor_bool = Loop(), Loop.inner, torch.Tensor.__bool__
    p = Profiler("cpu")
    p.wrap(loop, "outer", "outer")
    p.wrap(Loop, "inner", "inner")
    p.count_syncs()
    p.restore()
    assert "outer" not in vars(loop) and Loop.inner is bound_inner and torch.Tensor.__bool__ is tensor_bool
    assert "__bool__" not in vars(torch.Tensor)
    bool(torch.ones(1))
    assert not p.syncs  # nothing counted after restore


def test_syncs_outside_sections_get_their_own_row():
    with Profiler("cpu") as p:
        p.count_syncs()
        torch.ones(2).sum().item()
    assert [r["section"] for r in p.rows(1)] == [OUTSIDE] and p.rows(1)[0]["syncs"] == 1


class Ops:
    x = torch.arange(6.0)

    def outer(self):
        self.inner()
        return self.x.sum()                    # 1 op of its own

    def inner(self):
        y = self.x.view(2, 3).t()              # views: not counted
        return (y + 1) * 2                     # 2 ops

    def host(self):
        return self.x[[0, 2]]                  # 1 op (the index) and 1 tensor from host data (the list)


def test_ops_are_counted_per_innermost_section_views_excluded_until_restore():
    ops = Ops()
    p = Profiler("cpu")
    p.wrap(ops, "outer", "outer")
    p.wrap(ops, "inner", "inner")
    p.wrap(ops, "host", "host")
    p.count_ops()
    for _ in range(3):
        ops.outer()
        ops.host()
    ops.x.add(1)                               # outside any section
    p.restore()
    ops.outer()                                # after restore: neither timed nor counted
    ops.host()
    assert dict(p.ops) == {"inner": 6, "outer": 3, "host": 3, OUTSIDE: 1}
    assert p.ops_per_iteration(3) == {"inner": 2, "outer": 1, "host": 1, OUTSIDE: pytest.approx(1 / 3)}
    assert p.host_data_per_iteration(3) == {"host": 1}
    rows = {r["section"]: r for r in p.rows(3)}
    assert rows["inner"]["ops"] == 2 and rows["outer"]["ops"] == 1 and rows[OUTSIDE]["ops"] == pytest.approx(1 / 3)
    assert rows["host"]["host_data"] == 1 and rows["inner"]["host_data"] == 0
    table = p.table(3, ops={"outer": 1, "inner": 2}, host_data={"inner": 4})
    assert "| torch ops / iteration | tensors from host data / iteration |" in table.splitlines()[0]
    assert table.splitlines()[2].endswith("| 1 | 0 |") and table.splitlines()[-1].endswith("| 3 | 4 |")
    assert "torch ops" not in p.table(3)      # no column unless asked for


def test_mode_falls_back_to_wall_clock_off_cuda_and_rejects_unknown_modes():
    assert Profiler("cpu", "events").mode == "wall" and Profiler("cpu", "sync").mode == "wall"
    with pytest.raises(ValueError):
        Profiler("cpu", "gpu")


@pytest.mark.slow
def test_bench_prints_the_training_split_adding_up_to_the_iteration_and_the_ratio_line():
    p = subprocess.run([sys.executable, "tools/bench.py", "--worlds", "--steps", "2", "--train-worlds", "4",
                        "--train-iters", "1", "--train-steps", "8", "--device", "cpu"], cwd=ROOT, capture_output=True,
                       text=True, timeout=600, check=False)  # 8 steps a rollout (the task: 24): the profiled
    # iteration (steps 17-24) holds the overflow check of step 24 (sim.overflow_check_interval)
    assert p.returncode == 0, p.stderr[-3000:]
    out = p.stdout
    assert "g1_hard, 4 worlds x 8 steps a rollout: " in out, out
    ratio = re.search(r"Training / raw physics, g1_hard, 4 worlds, same process: ([\d,]+) policy steps/s x 8 = "
                      r"([\d,]+) phys steps/s vs raw MuJoCo Warp ([\d,]+) phys steps/s = ([\d.]+)x", out)
    assert ratio, out
    pol, phys, raw, x = (float(g.replace(",", "")) for g in ratio.groups())
    assert phys == pytest.approx(8 * pol, abs=8) and x == pytest.approx(phys / raw, abs=0.01)
    own = re.search(r"raw from the training's own states \(.*, ([\d.]+) contacts a world, at most (\d+) of its (\d+) "
                    r"constraint rows\): ([\d,]+) phys steps/s = ([\d.]+)x", out)
    assert own, out
    assert 4 * float(own.group(1)) <= int(own.group(2)) <= int(own.group(3)) == 400  # 4 rows a contact; SimCfg.njmax
    own = re.search(r"\): ([\d,]+) phys steps/s = ([\d.]+)x$", own.group(0))
    assert float(own.group(2)) == pytest.approx(phys / float(own.group(1).replace(",", "")), abs=0.01)

    profiled = float(re.search(r"profiled ([\d.]+) ms", out).group(1))
    rows = {}
    for line in out.splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if line.startswith("| ") and len(cells) == 8 and re.fullmatch(r"[\d.]+", cells[1]):
            rows[cells[0]] = (float(cells[1]), cells[3], int(cells[6].replace(",", "")), float(cells[7]))
    total, _, total_ops, _ = rows.pop("**total**")
    for name in ("physics (env.sim.step)", "observation terms", "reward terms", "termination terms",
                 "resets (event manager + masked writes)", "policy + value forward (alg.act)",
                 "PPO update (alg.update)", "rsl_rl logger, per step",
                 "overflow check (every sim.overflow_check_interval steps)"):
        assert name in rows, (name, out)
    assert rows["physics (env.sim.step)"][1] == "8" and rows["PPO update (alg.update)"][1] == "1"
    # The rows are exclusive times of nested wrappers whose outermost is runner.learn, and the profiled
    # iteration is perf_counter around that same call: they differ only by one wrapper's entry and exit
    # (microseconds) and the table's 2-decimal rounding -- 1 % (+1 ms) leaves room for neither to matter.
    assert sum(ms for ms, *_ in rows.values()) == pytest.approx(profiled, rel=0.01, abs=1.0)
    assert total == pytest.approx(profiled, rel=0.01, abs=1.0)
    # the wrapped sections cover the loop: what rsl_rl does between them is a small rest
    assert rows["rsl_rl loop: rest"][0] < 0.1 * profiled
    # torch ops of the counted iteration: none in the physics (Warp kernels), some in every manager's terms
    assert "Torch ops: the non-view aten ops of one more, untimed iteration" in out
    assert rows["physics (env.sim.step)"][2] == 0 and total_ops == sum(r[2] for r in rows.values())
    for name in ("observation terms", "reward terms", "termination terms", "PPO update (alg.update)"):
        assert rows[name][2] > 0, (name, out)
    # no tensor from Python data in the env's step (on a GPU each would be a hidden host sync a step)
    for name in ("physics (env.sim.step)", "observation terms", "reward terms", "termination terms",
                 "resets (event manager + masked writes)", "env.step: rest (actions, reference, extras)"):
        assert rows[name][3] == 0, (name, out)


def _loggers(n):
    from rsl_rl.utils.logger import Logger

    from standup.jobs.training import EpisodeLogger

    out = []
    for cls in (Logger, EpisodeLogger):
        lg = Logger(None, {"algorithm": {}, "num_steps_per_env": 4}, {}, n, False, 1, 0, "cpu")
        lg.__class__ = cls
        lg.writer = object()  # a writer is set: the per-step bookkeeping runs (as on rank 0 of a training)
        out.append(lg)
    return out


def test_bench_trains_each_matmul_precision_and_restores_float32(monkeypatch):
    """tools/bench.py --matmul-precision: the variant is trained with agent.matmul_precision set as train.py sets
    it (before its runner is built), labelled in its lines, and "highest" is set again after it."""
    bench = load_bench()
    from standup.jobs.training import StandUpRunner

    calls = []
    monkeypatch.setattr(benchmark.torch, "set_float32_matmul_precision", calls.append)
    built = StandUpRunner.__init__

    def runner_init(self, *args, **kwargs):
        calls.append("runner")
        built(self, *args, **kwargs)

    monkeypatch.setattr(StandUpRunner, "__init__", runner_init)
    out, prof = benchmark.bench_train(2, 1, "cpu", profile="off", raw_steps=1, matmul_precision="high")
    assert calls == ["high", "runner", "highest"] and prof is None
    assert out["steps_per_env"] == 24  # the task's rollout length where none is asked for
    assert out["matmul_precision"] == "high" and bench.variant(out) == "rsl_rl PPO update, matmul precision high"
    assert bench.variant(dict(out, matmul_precision="highest")) == "rsl_rl PPO update"


def test_bench_reports_a_failed_op_count_and_keeps_the_timed_profile(monkeypatch):
    """The op-counting iteration runs after the timed ones: if it fails, the report says why and the timed
    profile is still printed (a GPU run loses nothing to the diagnostic)."""
    from standup.profiling import Profiler

    bench = load_bench()

    def fail(self):
        raise RuntimeError("no dispatch mode here")

    monkeypatch.setattr(Profiler, "count_ops", fail)
    out, prof = benchmark.bench_train(2, 1, "cpu", profile="wall", raw_steps=0)
    assert out["ops_error"] == "RuntimeError: no dispatch mode here" and "ops" not in out
    report = bench.profile_report(out, prof)
    assert "Torch ops not counted: the counting iteration failed (RuntimeError: no dispatch mode here)." in report
    assert "| physics (env.sim.step) |" in report and "torch ops / iteration" not in report


def test_raw_physics_steps_from_the_states_it_is_given():
    """bench_raw from given states (a training's): worlds held 1 m above the floor touch nothing, lying ones do."""
    from standup.sim import floor, scene

    m = scene.build_model(floor.preset("hard"))
    q = torch.tensor(benchmark.lying_states(m, 2, noise=0.0), dtype=torch.float32)  # the keyframe: no self-contact
    _, lying, lying_most, lying_rows = benchmark.bench_raw(m, 2, 5, "cpu", states=(q, torch.zeros(2, m.nv), q[:, 7:]))
    q[:, 2] += 1.0
    _, flying, most, flying_rows = benchmark.bench_raw(m, 2, 5, "cpu", states=(q, torch.zeros(2, m.nv), q[:, 7:]))
    assert lying >= 8 and flying == 0 and most == 0  # settled lying: 11 contacts
    # a pyramidal condim-3 contact takes 4 constraint rows; in the air only joint limits are left
    assert lying_rows >= 4 * lying_most and flying_rows < lying_rows


def test_raw_physics_with_too_few_constraint_rows_is_an_error_not_a_rate():
    """--njmax: a row count the lying robot overflows raises (the solver dropped rows), and the table says so."""
    from standup.sim import floor, scene
    from standup.sim.warp_sim import ContactOverflowError

    bench = load_bench()
    m = scene.build_model(floor.preset("hard"))
    with pytest.raises(ContactOverflowError, match="NEFC"):  # 32 rows hold qpos0's 29, not the settled lying
        benchmark.bench_raw(m, 2, 2, "cpu", njmax=32)
    with pytest.raises(ContactOverflowError, match="njmax must be >= 29.*njmax=8: raise sim.nconmax / sim.njmax"):
        benchmark.bench_raw(m, 2, 2, "cpu", njmax=8)  # below qpos0's own rows: refused when the data is made
    table = bench.raw_env_table([("hard", 2, 8, None, None, None, None, None, None, None, 30000.0),
                                 ("hard", 2, 400, 950.0, 110.0, 0.93, 11.0, 12, 52, float("nan"), 30000.0)])
    assert "| hard | 2 | 8 | overflow | | | | | > 8 | | 30,000 |" in table
    assert "| hard | 2 | 400 | 950 | 110 | 880 | 0.93 | 11.0 / 12 | 52 | nan | 30,000 |" in table


def test_bench_refuses_an_njmax_the_env_would_refuse(capsys):
    bench = load_bench()
    with pytest.raises(SystemExit):
        bench.main(["--worlds", "4", "--njmax", "400", "64", "--train-iters", "0", "--device", "cpu"])
    assert "--njmax 64: the env refuses fewer than 128 constraint rows a world" in capsys.readouterr().err


def test_largest_fit_doubles_then_bisects_between_the_last_fit_and_the_first_failure():
    bench = load_bench()
    seen = []

    def fits(n):
        seen.append(n)
        return n <= 300_000

    best, tried = bench.largest_fit(fits, 16384, 1 << 20, refine=2)
    assert tried == seen == [16384, 32768, 65536, 131072, 262144, 524288, 393216, 327680]
    assert best == 262144  # 327680 and 393216 did not fit; two bisection steps asked for
    assert bench.largest_fit(lambda n: n <= 5 * 16384, 16384, 1 << 20, refine=3)[0] == 5 * 16384  # 65536..131072
    assert bench.largest_fit(lambda n: True, 4, 16, refine=2) == (16, [4, 8, 16])  # the limit: nothing to bisect
    assert bench.largest_fit(lambda n: False, 4, 16, refine=2) == (None, [4])


def test_kernel_cache_report_times_cold_warm_and_cold_preloaded_in_their_own_caches(monkeypatch):
    """--kernel-cache: the warm process reuses the cold one's cache, the preloaded cold one gets an empty cache of
    its own, and only it is asked for sim.preload_workers; the rows and the closing lines use each child's times."""
    import json

    bench = load_bench()
    calls = []
    child_s = {"0": [(0.6, 35.0), (0.5, 0.9)], "2": [(13.7, 17.9)]}  # (env build, first step) per child, in order

    def child(cmd, env=None, **kwargs):
        workers = cmd[cmd.index("--preload-workers") + 1]
        calls.append((workers, env["WARP_CACHE_PATH"]))
        build, step = child_s[workers].pop(0)
        return subprocess.CompletedProcess(cmd, 0, json.dumps({"env_build_s": build, "first_step_s": step}) + "\n", "")

    clock = iter([0.0, 45.5, 100.0, 109.8, 200.0, 240.2])  # the walls: 45.5, 9.8 and 40.2 s
    monkeypatch.setattr(subprocess, "run", child)
    monkeypatch.setattr(bench.time, "perf_counter", lambda: next(clock))
    report = bench.kernel_cache_report(4, "cpu", preload_workers=2)
    (w1, cold), (w2, warm), (w3, preloaded) = calls
    assert (w1, w2, w3) == ("0", "0", "2") and cold == warm != preloaded
    assert "| cold (empty WARP_CACHE_PATH) | 9.9 | 0.6 | 35.0 | 45.5 |" in report
    assert "| warm (same cache, second process) | 8.4 | 0.5 | 0.9 | 9.8 |" in report
    assert "| cold, the step's static modules preloaded by 2 threads (env.sim.preload_workers=2; another empty " \
           "cache) | 8.6 | 13.7 | 17.9 | 40.2 |" in report
    assert "Cold start costs 35.7 s more than warm (45.5 s vs 9.8 s)." in report
    assert "With the preload, cold costs 30.4 s more than warm (40.2 s)." in report


def test_scale_report_tells_out_of_memory_from_other_failures(monkeypatch, capsys):
    """--scale: a child that runs out of memory ends the doubling; one that fails otherwise is an error."""
    import json

    bench = load_bench()

    def child(cmd, **kwargs):
        n = int(cmd[cmd.index("--scale-child") + 1])
        if n >= 32:
            return subprocess.CompletedProcess(cmd, 1, "", "RuntimeError: Warp CUDA error 2: out of memory")
        row = {"worlds": n, "steps_per_s": 1000.0 * n, "iter_ms": 24.0, "gpu_used_gib": n / 8, "torch_peak_gib": n / 16}
        return subprocess.CompletedProcess(cmd, 0, "compile log\n" + json.dumps(row) + "\n", "")

    monkeypatch.setattr(subprocess, "run", child)
    report = bench.scale_report(8, 1024, 1, "cuda", "default")
    assert "| 16 | yes | 16,000 | 24 | 2.0 | 1.0 |" in report and "| 32 | no: out of memory |" in report
    assert "| 24 | yes |" in report  # the bisection step between 16 and 32
    assert "Largest world count that trained: 24 (the search stopped at an out-of-memory count)." in report
    # each count's progress line has its memory too: a search cut by a timeout prints no table
    assert "  scale 16: fits, 16,000 policy steps/s, 2.0 GiB in use (torch peak 1.0 GiB)\n" in capsys.readouterr().out
    monkeypatch.setattr(subprocess, "run", lambda cmd, **kw: subprocess.CompletedProcess(cmd, 1, "", "KeyError: x"))
    with pytest.raises(RuntimeError, match="--scale-child 8 failed .1., not for memory"):
        bench.scale_report(8, 1024, 1, "cuda", "default")


def test_scale_child_trains_the_full_env_without_a_raw_sim_beside_it(monkeypatch):
    bench = load_bench()
    monkeypatch.setattr(benchmark, "bench_raw", lambda *a, **k: pytest.fail("the scale child built a raw sim"))
    r = bench.scale_child(2, "cpu", "default")
    assert r["worlds"] == 2 and r["steps_per_s"] > 0 and r["iter_ms"] > 0


def test_episode_logger_keeps_rsl_rls_buffers_without_per_step_host_syncs():
    n, g = 6, torch.Generator().manual_seed(0)
    ref, ours = _loggers(n)
    prof = Profiler("cpu")
    prof.wrap(ours, "process_env_step", "ours")
    prof.count_syncs()  # rsl_rl's own steps and the flushes count outside the section
    for step in range(30):
        rewards = torch.randn(n, generator=g)
        dones = torch.rand(n, generator=g) < 0.3
        extras = {"log": {"x": float(step)}} if step % 4 == 3 else {}
        ref.process_env_step(rewards, dones, extras)
        ours.process_env_step(rewards, dones, extras)
        if step % 10 == 9:  # rsl_rl's log() at the end of an iteration flushes
            ours.flush_episodes()
            assert list(ours.rewbuffer) == pytest.approx(list(ref.rewbuffer))
            assert list(ours.lenbuffer) == list(ref.lenbuffer) and len(ref.lenbuffer) > 0
    prof.restore()
    assert not prof.syncs.get("ours") and prof.calls["ours"] == 30
    assert prof.syncs[OUTSIDE] >= 3 * 30  # rsl_rl's: nonzero + 2 host copies per step
    assert torch.equal(ours.cur_reward_sum, ref.cur_reward_sum)
    assert torch.equal(ours.cur_episode_length, ref.cur_episode_length)
    assert ours.ep_extras == ref.ep_extras and len(ours.ep_extras) == 7


@pytest.mark.parametrize("sync_free", [False, True])
def test_bench_split_has_no_per_step_nan_check_host_syncs(sync_free):
    """tools/bench.py's training split on a toy env: rsl_rl's check_nan (72 host syncs an iteration at 24
    steps) does not run; the RolloutFlag that replaces it runs every step with none, read by the guard.
    With agent.sync_free_update the PPO update row shows its one host sync an iteration."""
    import contextlib
    import io

    from test_reliability import ExplodingEnv

    from standup.config import AgentCfg
    from standup.jobs.training import StandUpRunner, rsl_rl_cfg

    agent = AgentCfg(num_envs=4, num_steps_per_env=6, hidden_dims=[8], num_mini_batches=2,
                     sync_free_update=sync_free)
    env = ExplodingEnv(calm_steps=10**9)
    with contextlib.redirect_stdout(io.StringIO()):
        runner = StandUpRunner(env, rsl_rl_cfg(agent, logger="jsonl"), log_dir=None, device="cpu")
        benchmark.production_logging(runner)
        prof = Profiler("cpu")
        benchmark.wrap_training(prof, runner, env)
        try:
            runner.learn(2)
        finally:
            prof.restore()
    rows = {r["section"]: r for r in prof.rows(2)}
    assert rows.get("rsl_rl check_nan (per step)", {"syncs": 0})["syncs"] == 0
    flag = rows["NaN/inf flag, obs + rewards (per step, on device)"]
    assert flag["calls"] == 6 and flag["syncs"] == 0
    for section in ("NaN guard on the rollout flag (per iteration, before the update)",
                    "NaN guard on losses + policy std (per iteration)"):
        assert rows[section]["calls"] == 1 and rows[section]["syncs"] == 1, section  # one copy each
    assert rows["rollout storage (alg.process_env_step)"]["calls"] == 6
    update = rows["PPO update (alg.update)"]
    assert update["calls"] == 1
    if sync_free:
        assert update["syncs"] == 1
    else:  # 5 epochs x 2 minibatches, each >= 3 loss .item()s + a KL comparison
        assert update["syncs"] >= 4 * 10
