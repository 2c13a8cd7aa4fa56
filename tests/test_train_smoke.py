"""tools/train.py end to end on Warp's CPU device: logs reward terms, writes checkpoints, resumes."""

import json
import os
import subprocess
import sys
import time
from pathlib import Path

import pytest
import torch

ROOT = Path(__file__).resolve().parent.parent


def train(*args, timeout=600):
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    cmd = [sys.executable, str(ROOT / "tools" / "train.py"), *args]
    p = subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, text=True, timeout=timeout)
    assert p.returncode == 0, p.stdout[-3000:] + p.stderr[-3000:]
    return p.stdout


COMMON = [
    "device=cpu", "logger=jsonl", "agent.num_envs=4", "agent.num_steps_per_env=6", "agent.save_interval=1",
    # every world fails its height check at once, so episodes end every step and reward terms get logged
    "env.terminations.pelvis_height.params.max_height=0.05",
]


def test_train_logs_checkpoints_and_resumes(tmp_path):
    run = tmp_path / "run"
    t0 = time.time()
    out = train(*COMMON, "agent.max_iterations=2", f"checkpoint_dir={run}", "env.rewards.pose.weight=3.5")
    first_wall = time.time() - t0
    assert (run / "model_0.pt").exists() and (run / "model_1.pt").exists()
    assert not list(run.glob("*.tmp*"))  # atomic writes leave no partial files
    rows = [json.loads(line) for line in (run / "metrics.jsonl").read_text().splitlines()]
    assert [r["iteration"] for r in rows] == [0, 1]
    for name in ("pose", "upright", "foot_slip", "action", "alive"):
        assert f"Episode_Reward/{name}" in rows[0], sorted(rows[0])
    assert rows[0]["Episode_Termination/pelvis_height"] > 0
    saved = (run / "config.yaml").read_text()
    assert "weight: 3.5" in saved and "task_name: g1_hard" in saved  # the resolved config beside checkpoints

    ck1 = torch.load(run / "model_1.pt", weights_only=False)
    assert ck1["iter"] == 1 and ck1["infos"]["env_state"]["common_step_counter"] == 12
    # the checkpoint keeps which reference it tracks: the default motion's record, which a changed one fails
    from standup.motion import load_motion, provenance
    from standup.motion.bones import default_model

    motion = load_motion("default", default_model())
    assert ck1["infos"]["env_state"]["motion"]["preprocessing"]["height"] == "ground"
    assert provenance.check(ck1, motion) == []
    motion.qpos[:, 7] += 0.01
    assert provenance.check(ck1, motion) and "qpos column 7" in provenance.check(ck1, motion)[0]

    # resume repeats neither the task nor its overrides: they come from the run's config.yaml
    t0 = time.time()
    out = train("device=cpu", "logger=jsonl", "agent.max_iterations=3", f"resume={run}")
    resume_wall = time.time() - t0
    assert "resumed" in out and "at iteration 2" in out and "worlds=4" in out
    ck2 = torch.load(run / "model_2.pt", weights_only=False)
    assert ck2["iter"] == 2
    assert ck2["infos"]["env_state"]["common_step_counter"] == 18  # the counter went on from 12
    rows = [json.loads(line) for line in (run / "metrics.jsonl").read_text().splitlines()]
    assert rows[-1]["iteration"] == 2
    assert "weight: 3.5" in (run / "config.yaml").read_text()  # the resumed run kept its overrides

    # each iteration logs its process's age and count: the run's wall-clock goes on over the resume
    from standup.eval.training_log import process_seconds

    assert [r["Perf/process_iteration"] for r in rows] == [1, 2, 1]
    first, second = rows[0]["Perf/process_age"], rows[1]["Perf/process_age"]
    assert 1.0 < first < second < first_wall  # imports and the env's build count; the whole command is longer
    assert 1.0 < rows[2]["Perf/process_age"] < resume_wall
    assert process_seconds(rows) == {0: first, 1: second, 2: second + rows[2]["Perf/process_age"]}


def test_soft_finetune_starts_from_a_checkpoint_with_curriculum(tmp_path):
    base = tmp_path / "hard"
    train(*COMMON, "agent.max_iterations=1", f"checkpoint_dir={base}")
    soft = tmp_path / "soft"
    out = train(*COMMON, "task=g1_soft", "agent.max_iterations=2", f"checkpoint_dir={soft}", f"init_checkpoint={base}")
    assert "initialised from" in out and "floor=soft" in out
    assert "another reference" not in out  # the same motion in both stages
    a = torch.load(base / "model_0.pt", weights_only=False)["actor_state_dict"]
    b = torch.load(soft / "model_1.pt", weights_only=False)["actor_state_dict"]
    # normaliser statistics carried over and then updated by the fine-tuning run
    assert float(b["obs_normalizer.count"]) > float(a["obs_normalizer.count"])
    rows = [json.loads(line) for line in (soft / "metrics.jsonl").read_text().splitlines()]
    assert rows[-1]["Curriculum/joint_noise"] == pytest.approx(0.030)
    assert rows[0]["Curriculum/joint_noise"] == pytest.approx(0.005 + 0.5 * 0.025)
    assert rows[-1]["Loss/learning_rate"] == pytest.approx(1e-4)


def test_soft_finetune_from_the_shipped_policy(tmp_path):
    """task=g1_soft's init_checkpoint=auto is policies/g1_hard_default.pt, a weights-only file trained
    with the observation the soft stage uses (no warning that it saw another one)."""
    soft = tmp_path / "soft"
    out = train(*COMMON, "task=g1_soft", "agent.max_iterations=1", f"checkpoint_dir={soft}")
    assert "initialised from" in out and "g1_hard_default.pt" in out
    assert "trained with another observation" not in out
    shipped = torch.load(ROOT / "policies" / "g1_hard_default.pt", weights_only=False)["actor_state_dict"]
    tuned = torch.load(soft / "model_0.pt", weights_only=False)["actor_state_dict"]
    # started from the shipped normaliser (millions of samples), then updated by 4 x 6 more
    assert float(tuned["obs_normalizer.count"]) == pytest.approx(float(shipped["obs_normalizer.count"]) + 24)
    assert not torch.equal(tuned["mlp.0.weight"], shipped["mlp.0.weight"])  # and trained one iteration


def test_then_trains_the_next_stage_in_the_same_process_from_the_first_ones_end(tmp_path):
    hard, soft = tmp_path / "hard", tmp_path / "soft"
    t0 = time.time()
    out = train(*COMMON, "agent.max_iterations=2", "seed=5", f"checkpoint_dir={hard}", "recipe=fast",
                f"then='task=g1_soft agent.num_envs=4 agent.num_steps_per_env=6 agent.max_iterations=2 "
                f"checkpoint_dir={soft}'")
    wall = time.time() - t0
    assert out.count("MuJoCo Warp on cpu") == 2 and "initialised from" in out and "floor=soft" in out
    assert "env built" in out and "after the stage before it ended" in out
    from omegaconf import OmegaConf

    cfg = OmegaConf.load(soft / "config.yaml")  # the first stage's seed carried over; its last checkpoint the start
    assert (cfg.task_name, cfg.seed, cfg.init_checkpoint, cfg.then) == ("g1_soft", 5, str(hard), None)
    # recipe=fast in both stages' saved configs, as trained: its values where the command line named none
    first = OmegaConf.load(hard / "config.yaml")
    assert (first.recipe, cfg.recipe, first.start, cfg.start) == ("fast", "fast", "curriculum", None)
    assert (first.agent.init_noise_std, first.agent.num_envs, first.agent.max_iterations) == (0.8, 4, 2)
    assert first.agent.sync_free_update and cfg.agent.sync_free_update and cfg.agent.matmul_precision == "high"
    a = torch.load(hard / "model_1.pt", weights_only=False)["actor_state_dict"]
    b = torch.load(soft / "model_0.pt", weights_only=False)["actor_state_dict"]
    assert float(b["obs_normalizer.count"]) == pytest.approx(float(a["obs_normalizer.count"]) + 24)
    # the next stage's clock starts where the first one ended: the two add up to no more than the command's time
    rows = {d: [json.loads(line) for line in (d / "metrics.jsonl").read_text().splitlines()] for d in (hard, soft)}
    assert [r["Perf/process_iteration"] for r in rows[soft]] == [1, 2]
    assert 0.0 < rows[soft][0]["Perf/process_age"] < rows[soft][1]["Perf/process_age"]
    assert rows[hard][-1]["Perf/process_age"] + rows[soft][-1]["Perf/process_age"] < wall


def test_then_with_a_bad_next_stage_fails_before_the_first_trains(tmp_path):
    hard = tmp_path / "hard"
    p = subprocess.run([sys.executable, str(ROOT / "tools" / "train.py"), *COMMON, "agent.max_iterations=1",
                        f"checkpoint_dir={hard}", "then='task=g1_soft env.rewards.no_such_term.weight=1'"],
                       cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert p.returncode != 0 and "no_such_term" in p.stdout + p.stderr
    assert not list(hard.glob("model_*.pt"))
    taken = tmp_path / "taken"  # a next stage's folder that holds another run: named before the first stage trains
    taken.mkdir()
    (taken / "config.yaml").write_text("task_name: g1_soft\n")
    p = subprocess.run([sys.executable, str(ROOT / "tools" / "train.py"), *COMMON, "agent.max_iterations=1",
                        f"checkpoint_dir={tmp_path / 'hard2'}", f"then='task=g1_soft checkpoint_dir={taken}'"],
                       cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert p.returncode != 0 and "already holds a run" in p.stdout + p.stderr
    assert not list((tmp_path / "hard2").glob("model_*.pt"))
