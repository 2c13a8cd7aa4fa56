"""Reliability and security: no code runs from a checkpoint, no lost or mixed runs, no silent NaN training."""

from __future__ import annotations

import builtins
import shutil
from pathlib import Path

import pytest
import torch
from omegaconf import OmegaConf
from tensordict import TensorDict

from standup.config import AgentCfg
from standup.paths import POLICIES
from standup.jobs.training import StandUpRunner, atomic_save, rsl_rl_cfg, strip_checkpoint

ROOT = Path(__file__).resolve().parent.parent


class MarkerOnLoad:
    """Unpickling this calls open(marker, "w"): a file appears if the checkpoint's code ran."""

    def __init__(self, marker: Path):
        self.marker = str(marker)

    def __reduce__(self):
        return builtins.open, (self.marker, "w")


@pytest.fixture
def crafted(tmp_path):
    """A checkpoint-shaped file whose actor weights would run code when unpickled."""
    marker = tmp_path / "code_ran"
    path = tmp_path / "model_3.pt"
    torch.save({"actor_state_dict": MarkerOnLoad(marker), "critic_state_dict": {}, "iter": 3, "infos": {},
                "optimizer_state_dict": {}}, path)
    shutil.copyfile(POLICIES / "g1_soft_default.yaml", tmp_path / "model_3.yaml")  # play's config beside it
    return path, marker


def expect_refused(path: Path, marker: Path, call):
    with pytest.raises(ValueError) as err:  # standup.checkpoint.NotWeightsOnlyError
        call()
    assert str(path) in str(err.value) and "not a weights-only checkpoint" in str(err.value)
    assert not marker.exists(), "the checkpoint's code ran"


def test_resume_runs_no_code_from_a_checkpoint(crafted):
    path, marker = crafted
    expect_refused(path, marker, lambda: StandUpRunner.resume(object.__new__(StandUpRunner), str(path)))


def test_init_checkpoint_runs_no_code_from_a_checkpoint(crafted):
    path, marker = crafted
    expect_refused(path, marker, lambda: StandUpRunner.init_from(object.__new__(StandUpRunner), str(path)))


def test_ship_policy_runs_no_code_from_a_checkpoint(crafted, tmp_path):
    path, marker = crafted
    expect_refused(path, marker, lambda: strip_checkpoint(path, tmp_path / "shipped.pt"))
    assert not (tmp_path / "shipped.pt").exists()


def test_play_runs_no_code_from_a_checkpoint(crafted, tmp_path):
    from standup.jobs import play as play_job

    path, marker = crafted
    expect_refused(path, marker, lambda: play_job.run(checkpoint=str(path), out=str(tmp_path / "play"), device="cpu",
                                                       video=False, snapshots=0, plots=False))


def test_shipped_policies_load_weights_only():
    from standup.checkpoint import load_checkpoint

    shipped = sorted(POLICIES.glob("*.pt"))
    assert len(shipped) >= 5
    for p in shipped:
        saved = load_checkpoint(p)
        assert {"actor_state_dict", "critic_state_dict", "iter"} <= set(saved), p


# ---------------------------------------------------------------- resume after a killed run


def test_resume_skips_a_truncated_newest_checkpoint_and_names_it(tmp_path, capsys):
    from standup.checkpoint import latest_readable_checkpoint

    w = {"actor_state_dict": {"w": torch.randn(64, 64)}, "critic_state_dict": {}, "iter": 1, "infos": {}}
    atomic_save(w, tmp_path / "model_1.pt")
    atomic_save(dict(w, iter=2), tmp_path / "model_2.pt")
    data = (tmp_path / "model_2.pt").read_bytes()
    (tmp_path / "model_2.pt").write_bytes(data[: len(data) // 2])  # the disk filled up mid-write
    assert latest_readable_checkpoint(tmp_path) == tmp_path / "model_1.pt"
    assert f"skipping {tmp_path / 'model_2.pt'}" in capsys.readouterr().out


def test_resume_removes_stale_temporary_checkpoints(tmp_path):
    from standup.checkpoint import remove_stale_temporaries

    (tmp_path / "model_5.pt.tmp4242").write_bytes(b"half a checkpoint")
    (tmp_path / "model_5.pt").write_bytes(b"keep")
    assert remove_stale_temporaries(tmp_path) == [tmp_path / "model_5.pt.tmp4242"]
    assert sorted(f.name for f in tmp_path.iterdir()) == ["model_5.pt"]


def test_fine_tuning_names_an_init_checkpoint_trained_with_another_observation(tmp_path):
    from standup.jobs.train import observation_differences
    from tasks import make_task

    soft = make_task("g1_soft")  # observes the last action a_{t-1} (delay 0, the term's default)
    assert observation_differences(POLICIES / "bones_bal_rsi_g1_hard.pt", soft) == [
        "policy.terms.last_action.params.delay: 1 there, unset here"]  # trained before the last-action fix
    assert observation_differences(POLICIES / "g1_hard_default.pt", soft) == []
    soft.env.observations["policy"].terms["phase"].params = {"scale": 2.0}
    assert observation_differences(POLICIES / "g1_hard_default.pt", soft) == [
        "policy.terms.phase.params.scale: unset there, 2.0 here"]
    (tmp_path / "model_3.pt").write_bytes(b"")
    assert observation_differences(tmp_path / "model_3.pt", soft) == [
        f"no config beside {tmp_path / 'model_3.pt'}: the observation it was trained with is unknown"]
    (tmp_path / "config.yaml").write_text("task_name: g1_hard\n")  # not a whole run config
    (d,) = observation_differences(tmp_path / "model_3.pt", soft)
    assert d.startswith(f"{tmp_path / 'config.yaml'} does not read as a task config (ValueError") and "not checked" in d


def test_truncated_run_config_is_named(tmp_path):
    from standup.jobs.train import resumed_config, to_task

    text = (POLICIES / "g1_hard_default.yaml").read_text()
    (tmp_path / "config.yaml").write_text(text[: len(text) // 3])
    with pytest.raises(ValueError) as err:
        to_task(resumed_config(OmegaConf.create({"resume": str(tmp_path)}), tmp_path, []))
    assert f"{tmp_path / 'config.yaml'} is damaged" in str(err.value)


def test_checkpoint_dir_of_another_run_is_refused(tmp_path):
    from standup.jobs.train import run

    (tmp_path / "config.yaml").write_text("task_name: g1_hard\n")
    (tmp_path / "model_0.pt").write_bytes(b"")
    cfg = notebook_config(checkpoint_dir=str(tmp_path))
    with pytest.raises(FileExistsError, match=f"already holds a run.*resume={tmp_path}"):
        run(cfg)
    assert (tmp_path / "config.yaml").read_text() == "task_name: g1_hard\n"


def notebook_config(**top):
    """A training config built in Python (no Hydra), as in a notebook."""
    from standup import tasks

    cfg = OmegaConf.create(OmegaConf.to_container(OmegaConf.structured(tasks.make_task("g1_hard"))))
    return OmegaConf.merge(cfg, {"agent": {"num_envs": 2, "num_steps_per_env": 4, "max_iterations": 2,
                                           "save_interval": 1},
                                 "motion": "default", "device": "cpu", "logger": "jsonl", "wandb_project": "standup", "seed": 1,
                                 "resume": None,
                                 "checkpoint_dir": None, **top})


def test_bad_minibatch_count_is_refused_before_training(tmp_path):
    from standup.jobs.train import run

    cfg = notebook_config(checkpoint_dir=str(tmp_path / "run"))
    cfg.agent.num_mini_batches = 9  # 2 worlds x 4 steps = 8 samples: every loss would be NaN
    with pytest.raises(ValueError, match="agent.num_mini_batches = 9 exceeds the samples per iteration"):
        run(cfg)
    assert not (tmp_path / "run").exists()


def test_training_sets_the_configured_matmul_precision_before_the_runner(tmp_path, monkeypatch):
    """agent.matmul_precision reaches torch.set_float32_matmul_precision in the training process, before the
    runner (and its actor and critic) is built; the default keeps float32 ("highest")."""
    import standup.jobs.train as job

    calls = []
    monkeypatch.setattr(job.torch, "set_float32_matmul_precision", calls.append)
    built = job.StandUpRunner.__init__

    def runner_init(self, *args, **kwargs):
        calls.append("runner")
        built(self, *args, **kwargs)

    monkeypatch.setattr(job.StandUpRunner, "__init__", runner_init)
    for precision in ("high", "highest"):
        cfg = notebook_config(checkpoint_dir=str(tmp_path / precision))
        cfg.agent.matmul_precision = precision
        cfg.agent.max_iterations = 1
        job.run(cfg)
    assert calls == ["high", "runner", "highest", "runner"]
    from standup import tasks

    assert tasks.make_task("g1_hard").agent.matmul_precision == "highest"  # float32 unless a run asks for less


def test_a_run_saved_before_matmul_precision_existed_resumes_in_float32(tmp_path):
    from standup.jobs.train import resumed_config, to_task

    saved = OmegaConf.load(POLICIES / "g1_hard_default.yaml")
    saved.agent.pop("matmul_precision", None)  # as every config.yaml written before the setting
    OmegaConf.save(saved, tmp_path / "config.yaml")
    task = to_task(resumed_config(OmegaConf.create({"resume": str(tmp_path)}), tmp_path, []))
    assert task.agent.matmul_precision == "highest" and task.agent.num_envs == saved.agent.num_envs


# ---------------------------------------------------------------- NaN losses stop training


class ExplodingEnv:
    """A 3-observation, 2-action VecEnv whose rewards jump to 1e30 after ``calm_steps``: the value loss
    overflows to inf and the update turns the weights into NaN."""

    def __init__(self, num_envs=4, calm_steps=4):
        self.num_envs, self.num_actions, self.max_episode_length = num_envs, 2, 50
        self.episode_length_buf = torch.zeros(num_envs, dtype=torch.long)
        self.device, self.cfg, self.steps, self.calm_steps = "cpu", {}, 0, calm_steps

    def get_observations(self):
        return TensorDict({"policy": torch.randn(self.num_envs, 3)}, batch_size=[self.num_envs])

    def step(self, actions):
        self.steps += 1
        reward = torch.full((self.num_envs,), 1.0 if self.steps <= self.calm_steps else 1e30)
        return self.get_observations(), reward, torch.zeros(self.num_envs, dtype=torch.long), {}


def test_nan_losses_stop_training_naming_the_iteration():
    agent = AgentCfg(num_envs=4, num_steps_per_env=4, hidden_dims=[8], num_mini_batches=2)
    runner = StandUpRunner(ExplodingEnv(), rsl_rl_cfg(agent, logger="jsonl"), log_dir=None, device="cpu")
    with pytest.raises(RuntimeError) as err:  # standup.jobs.training.NonFiniteTrainingError
        runner.learn(num_learning_iterations=5)
    msg = str(err.value)
    assert "training stopped at iteration 1: non-finite value" in msg, msg
    assert "the last finite iteration was 0" in msg, msg


class NanRewardEnv(ExplodingEnv):
    """ExplodingEnv whose reward is NaN for one world at one step (``nan_step``, counted from 1), finite otherwise."""

    def __init__(self, nan_step, num_envs=4):
        super().__init__(num_envs=num_envs, calm_steps=10**9)
        self.nan_step = nan_step

    def step(self, actions):
        obs, reward, dones, extras = super().step(actions)
        if self.steps == self.nan_step:
            reward[1] = float("nan")
        return obs, reward, dones, extras


def test_nan_reward_in_the_rollout_stops_training_naming_the_iteration_without_per_step_host_syncs():
    from standup.jobs.training import RolloutFlag
    from standup.profiling import Profiler

    agent = AgentCfg(num_envs=4, num_steps_per_env=4, hidden_dims=[8], num_mini_batches=2)
    env = NanRewardEnv(nan_step=7)  # iteration 1's third step
    runner = StandUpRunner(env, rsl_rl_cfg(agent, logger="jsonl"), log_dir=None, device="cpu")
    with Profiler("cpu") as prof:
        prof.wrap(env, "step", "env.step")
        prof.wrap(RolloutFlag, "step", "flag")
        prof.count_syncs()
        with pytest.raises(RuntimeError) as err:  # standup.jobs.training.NonFiniteTrainingError
            runner.learn(num_learning_iterations=5)
    msg = str(err.value)
    assert "training stopped at iteration 1: non-finite rewards from the env" in msg, msg
    assert "observations" not in msg and "the last finite iteration was 0" in msg, msg
    # the flag is on the device: the per-step parts of the rollout wait for nothing
    assert prof.calls["flag"] == 8 and prof.calls["env.step"] == 8
    assert not prof.syncs.get("flag") and not prof.syncs.get("env.step")
    assert "update" not in vars(runner.alg) and "process_env_step" not in vars(runner.alg)


def test_nan_observation_is_named_and_rsl_rls_per_step_check_is_off():
    class NanObsEnv(NanRewardEnv):
        def step(self, actions):
            self.steps += 1
            obs = self.get_observations()
            if self.steps == self.nan_step:
                obs["policy"][0, 2] = float("inf")  # rsl_rl's check_nan (isnan) would not see this one
            return obs, torch.ones(self.num_envs), torch.zeros(self.num_envs, dtype=torch.long), {}

    agent = AgentCfg(num_envs=4, num_steps_per_env=4, hidden_dims=[8], num_mini_batches=2)
    cfg = rsl_rl_cfg(agent, logger="jsonl")
    assert cfg["check_for_nan"] is False
    runner = StandUpRunner(NanObsEnv(nan_step=2), cfg, log_dir=None, device="cpu")
    with pytest.raises(RuntimeError, match="training stopped at iteration 0: non-finite observations 'policy' "
                                           "from the env in the rollout"):
        runner.learn(num_learning_iterations=3)


# ---------------------------------------------------------------- a run from Python, resumed after a kill


def test_notebook_run_gets_its_own_folder_and_resumes_after_a_damaged_checkpoint(tmp_path, monkeypatch, capsys):
    from standup.jobs.train import run

    monkeypatch.chdir(tmp_path)
    log_dir = run(notebook_config())
    assert log_dir.parent == Path("logs") / "g1_hard" and log_dir.name.endswith("_seed1")
    assert sorted(f.name for f in log_dir.glob("model_*.pt")) == ["model_0.pt", "model_1.pt"]
    assert sorted(Path("logs").rglob("config.yaml")) == [log_dir / "config.yaml"]  # one run, one folder

    ck = log_dir / "model_1.pt"  # killed while writing: a truncated newest checkpoint and a stale temporary
    ck.write_bytes(ck.read_bytes()[:1000])
    (log_dir / "model_1.pt.tmp999").write_bytes(b"partial")
    capsys.readouterr()
    assert run(notebook_config(resume=str(log_dir))) == log_dir
    out = capsys.readouterr().out
    assert f"skipping {ck}" in out and f"resumed {log_dir / 'model_0.pt'} at iteration 1" in out, out[-2000:]
    assert not list(log_dir.glob("*.tmp*"))
    assert torch.load(ck, weights_only=True)["iter"] == 1  # iteration 1 trained again and saved whole
