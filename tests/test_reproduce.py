"""tools/reproduce.sh: the end-to-end experiment script continues where it stopped (time-limited jobs).

A tiny CPU run of the complete-reward stages (2 iterations of 2 worlds each, warm-started from the
shipped hard policy, HARD_ARGS for the hard stage only), then the same command again: it must train
and evaluate nothing twice. A DEADLINE too short for any work exits 75 (re-run to continue) and
starts nothing."""

import os
import re
import subprocess
from pathlib import Path

from omegaconf import OmegaConf

ROOT = Path(__file__).resolve().parent.parent
TINY = {
    "STAGES": "complete",
    "INIT": "policies/g1_hard_default.pt",
    "TRAIN_ARGS": "device=cpu agent.num_envs=2 agent.num_steps_per_env=4 agent.max_iterations=2",
    "PLAY_ARGS": "device=cpu video=false snapshots=0 plots=false",
    "STAT_WORLDS": "2",
    # a hard-stage-only override (the soft stage keeps the task's 6); RSI would pass the motion's frame count
    "HARD_ARGS": "env.events.start_frame.params.start_frames=5",
}


def reproduce(out, timeout=1500, **env):
    # OUT as a batch system exports it (its own output folder): reproduce.sh must not write there
    e = {**os.environ, "RESULTS": str(out), "OUT": str(out.parent / "exported_out"), **TINY, **env}
    p = subprocess.run(["bash", "tools/reproduce.sh"], cwd=ROOT, env=e, capture_output=True, text=True,
                       timeout=timeout, check=False)
    return p.returncode, p.stdout + p.stderr


def checkpoints(out):
    return {str(f.relative_to(out)): f.stat().st_mtime_ns for f in sorted(out.glob("*/model_*.pt"))}


def test_runs_warm_started_then_a_second_call_skips_everything(tmp_path):
    import json

    out = tmp_path / "rep"
    rc, log = reproduce(out, EXPECTED="1")
    assert rc == 0, log[-4000:]
    assert "initialised from policies/g1_hard_default.pt" in log  # INIT reached the hard stage
    # the soft stage followed the hard one in its process (train.py then=), then was found finished
    assert log.count("next stage (then=)") == 1 and f"{out}/g1_soft: finished, skipped" in log
    assert f"initialised from {out}/g1_hard" in log
    assert not re.search(re.escape(f"{out}/g1_soft: ") + r"\d+ s wall-clock", log)  # no command of its own
    first = checkpoints(out)
    assert {"g1_hard/model_1.pt", "g1_soft/model_1.pt"} <= set(first), first
    assert not (out / "track_hard").exists()  # STAGES=complete: no ablation
    start = {st: OmegaConf.load(out / st / "config.yaml").env.events.start_frame.params.start_frames
             for st in ("g1_hard", "g1_soft")}
    assert start == {"g1_hard": 5, "g1_soft": 6}, start  # HARD_ARGS reached the hard stage, not the soft one
    assert not (tmp_path / "exported_out").exists()  # RESULTS, not the environment's OUT
    plays = ("play_g1_soft", "play_g1_hard", "stat_g1_soft", "play_g1_soft_expected", "stat_g1_soft_expected")
    actions = {d: json.loads((out / d / "metrics.json").read_text())["actions"] for d in plays}
    # EXPECTED=1: the soft stage also with the executed action's mean, beside (not instead of) the mean action
    assert actions == {"play_g1_soft": "deterministic", "play_g1_hard": "deterministic",
                       "stat_g1_soft": "deterministic", "play_g1_soft_expected": "expected",
                       "stat_g1_soft_expected": "expected"}, actions
    assert json.loads((out / "stat_g1_soft_expected" / "metrics.json").read_text())["num_worlds"] == 2  # STAT_WORLDS
    table = (out / "table.md").read_text()
    assert "complete_reward" in table and "Paper" in table and "complete_reward_noisy_expected" in table

    rc, log = reproduce(out, EXPECTED="1")
    assert rc == 0, log[-4000:]
    assert log.count("finished, skipped") == 2 and log.count("done, skipped") == 5, log[-3000:]
    assert "[standup]" not in log  # train.py never started
    assert checkpoints(out) == first  # nothing re-trained or re-written


def test_init_warm_starts_the_complete_reward_only_never_the_ablation(tmp_path):
    out = tmp_path / "rep"
    rc, log = reproduce(out, STAGES="ablation", ONE_PROCESS="0")
    assert rc == 0, log[-4000:]
    assert "next stage (then=)" not in log  # ONE_PROCESS=0: the soft stage in a process of its own
    assert re.search(re.escape(f"{out}/track_soft: ") + r"\d+ s wall-clock", log)
    assert "the ablation starts from scratch" in log
    assert "initialised from policies/g1_hard_default.pt" not in log  # warm-started, it would not be an ablation
    assert {"track_hard/model_1.pt", "track_soft/model_1.pt"} <= set(checkpoints(out))
    assert "tracking_only" in (out / "table.md").read_text()


def test_deadline_too_short_exits_75_and_starts_nothing(tmp_path):
    out = tmp_path / "rep"
    rc, log = reproduce(out, timeout=120, DEADLINE="5")
    assert rc == 75, log[-2000:]
    assert "DEADLINE=5 s reached before" in log and "g1_hard" in log and "re-run the same command" in log
    assert not list(out.glob("*/model_*.pt"))


def test_unknown_stage_is_refused(tmp_path):
    rc, log = reproduce(tmp_path / "rep", timeout=60, STAGES="complete tracking")
    assert rc == 2 and "unknown stage 'tracking'" in log, log[-2000:]
    rc, log = reproduce(tmp_path / "rep", timeout=60, STAGES="robust robust_staged")
    assert rc == 2 and "robust and robust_staged both train" in log, log[-2000:]


def test_robust_stage_trains_g1_robust_and_fills_its_grid_then_skips_it(tmp_path):
    """STAGES=robust: one g1_robust stage from scratch (INIT is the complete reward's only), its soft-floor plays
    and tools/robustness.py's grid from the run, every cell over STAT_WORLDS worlds; a second call does nothing."""
    import json

    out = tmp_path / "rep"
    rc, log = reproduce(out, STAGES="robust", HARD_ARGS="", GRID_ARGS="--device cpu --steps 3")
    assert rc == 0, log[-4000:]
    assert "initialised from" not in log  # from scratch: the paper's policies observe another observation
    assert OmegaConf.load(out / "robust" / "config.yaml").task_name == "g1_robust"
    assert {"robust/model_1.pt"} <= set(checkpoints(out)) and not (out / "g1_hard").exists()
    grid = json.loads((out / "robustness" / "robustness.json").read_text())["rep"]  # labelled as RESULTS' folder
    assert len(grid) == 21 and all(r["worlds"] == 2 for r in grid.values())
    assert "robust" in (out / "table.md").read_text() and (out / "stat_robust" / "metrics.json").is_file()
    first = checkpoints(out)
    rc, log = reproduce(out, STAGES="robust", HARD_ARGS="", GRID_ARGS="--device cpu --steps 3")
    assert rc == 0 and "robustness: done, skipped" in log and "[standup]" not in log, log[-3000:]
    assert checkpoints(out) == first


def test_robust_staged_starts_g1_robust_from_a_proprioceptive_hard_stage(tmp_path):
    """STAGES=robust_staged: g1_hard with obs=proprio (HARD_ARGS), then g1_robust initialised from it (SOFT_ARGS),
    then the robust stage's evaluations and grid, as for STAGES=robust."""
    import json

    out = tmp_path / "rep"
    rc, log = reproduce(out, STAGES="robust_staged", HARD_ARGS="", SOFT_ARGS="seed=7",
                        GRID_ARGS="--device cpu --steps 2")
    assert rc == 0, log[-4000:]
    hard = OmegaConf.load(out / "proprio_hard" / "config.yaml")
    robust = OmegaConf.load(out / "robust" / "config.yaml")
    from standup.jobs.train import to_task

    actor = to_task(hard).env.observations["policy"].terms  # obs=proprio, applied from the run's config
    assert hard.task_name == "g1_hard" and hard.obs == "proprio" and "gravity" in actor and "qpos" not in actor
    assert robust.task_name == "g1_robust" and robust.seed == 7 and hard.seed == 1  # SOFT_ARGS: the robust stage only
    assert f"initialised from {out / 'proprio_hard'}" in log
    assert {"proprio_hard/model_1.pt", "robust/model_1.pt"} <= set(checkpoints(out))
    assert len(json.loads((out / "robustness" / "robustness.json").read_text())["rep"]) == 21
