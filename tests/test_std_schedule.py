"""agent.std_max: a ceiling on the action std over training progress (standup/jobs/std_schedule.py)."""

import pytest
import torch
from tensordict import TensorDict

from standup.config import AgentCfg
from standup.jobs.std_schedule import std_ceiling
from standup.jobs.training import StandUpRunner, rsl_rl_cfg
from standup.validate import ConfigValueError, validate_agent


def test_the_ceiling_is_piecewise_linear_and_held_outside_its_points():
    points = [[0.5, 1.5], [1.0, 0.3]]
    assert std_ceiling(points, 0.0) == std_ceiling(points, 0.5) == 1.5  # before the first point: its std
    assert std_ceiling(points, 0.75) == pytest.approx(0.9)
    assert std_ceiling(points, 1.0) == pytest.approx(0.3)
    assert std_ceiling([[0.2, 0.4]], 0.0) == std_ceiling([[0.2, 0.4]], 1.0) == 0.4
    three = [[0.0, 1.0], [0.5, 1.0], [1.0, 0.5]]
    assert [std_ceiling(three, p) for p in (0.25, 0.5, 0.9)] == pytest.approx([1.0, 1.0, 0.6])


@pytest.mark.parametrize("bad, says", [
    ([], "expected a list of [progress, std] points"),
    ([[0.5, 1.0], [0.4, 0.5]], "std_max[1] = [0.4, 0.5]: progress must lie in [0, 1] and increase"),
    ([[0.5, 1.0], [1.5, 0.5]], "std_max[1] = [1.5, 0.5]: progress must lie in [0, 1]"),
    ([[0.5, 0.0]], "std_max[0] = [0.5, 0.0]: the std must be a finite number > 0"),
    ([0.5, 1.0], "std_max[0] = 0.5: expected [progress, std], two numbers"),
])
def test_a_bad_schedule_is_refused_naming_the_point(bad, says):
    with pytest.raises(ConfigValueError) as err:
        validate_agent(AgentCfg(std_max=bad))
    assert says in str(err.value)


class ProgressEnv:
    """A 3-observation, 2-action VecEnv with the training progress of ManagerBasedRLEnv (steps over the horizon);
    each step records the std of the distribution the actions were just sampled from."""

    def __init__(self, runner_ref, horizon, num_envs=4):
        self.num_envs, self.num_actions, self.max_episode_length = num_envs, 2, 50
        self.episode_length_buf = torch.zeros(num_envs, dtype=torch.long)
        self.device, self.cfg, self.steps, self.horizon = "cpu", {}, 0, horizon
        self.runner_ref, self.stds = runner_ref, []

    def training_progress(self) -> float:
        return min(1.0, self.steps / self.horizon)

    def get_observations(self):
        return TensorDict({"policy": torch.randn(self.num_envs, 3)}, batch_size=[self.num_envs])

    def step(self, actions):
        self.steps += 1
        std = self.runner_ref[0].alg.get_policy().output_std
        self.stds.append((float(std.min()), float(std.max())))
        return self.get_observations(), torch.randn(self.num_envs), torch.zeros(self.num_envs, dtype=torch.long), {}


def train(std_max, iterations=3, steps=2):
    agent = AgentCfg(num_envs=4, num_steps_per_env=steps, hidden_dims=[8], num_mini_batches=2, std_max=std_max,
                     init_noise_std=1.0)
    ref = []
    env = ProgressEnv(ref, horizon=iterations * steps)
    runner = StandUpRunner(env, rsl_rl_cfg(agent, logger="jsonl"), log_dir=None, device="cpu")
    ref.append(runner)
    runner.learn(num_learning_iterations=iterations)
    return runner, env


def test_the_rollouts_sample_under_the_ceiling_of_their_iteration_and_the_std_parameter_is_kept():
    torch.manual_seed(0)
    runner, env = train([[0.0, 0.8], [1.0, 0.2]])  # progress 0, 1/3, 2/3 at the three iterations' starts
    caps = [0.8, 0.6, 0.4]
    assert [v for lo_hi in env.stds for v in lo_hi] == pytest.approx([c for c in caps for _ in range(4)])  # all at caps
    dist = runner.alg.get_policy().distribution
    assert dist.std_range[1] == pytest.approx(0.2)  # set after the last update for a next iteration (progress 1)
    assert torch.equal(dist.std_param.detach(), torch.ones(2))  # clamped: no gradient reached it, nothing written
    torch.manual_seed(0)
    _, free = train(None)  # without a ceiling the same runs sample at the learned std, ~1
    assert all(lo > 0.9 for lo, _ in free.stds) and max(hi for _, hi in free.stds) > 0.99


def test_a_ceiling_above_the_std_changes_nothing():
    torch.manual_seed(0)
    capped, env = train([[0.0, 5.0]])
    torch.manual_seed(0)
    free, free_env = train(None)
    assert env.stds == free_env.stds
    for a, b in zip(capped.alg.get_policy().parameters(), free.alg.get_policy().parameters()):
        assert torch.equal(a, b)


def test_a_played_policy_samples_under_the_ceiling_its_training_ended_at():
    from types import SimpleNamespace

    from standup.jobs.play import load_policy

    torch.manual_seed(0)
    schedule = [[0.0, 0.8], [1.0, 0.2]]
    runner, env = train(schedule)
    saved = dict(runner.alg.save(), iter=2)
    env.observation_manager = SimpleNamespace(groups={"policy": None})
    obs = env.get_observations()
    for std_max, std in ((schedule, 0.2), (None, 1.0)):  # the learned std parameter is still 1.0 (above)
        agent = AgentCfg(num_envs=4, num_steps_per_env=2, hidden_dims=[8], num_mini_batches=2, std_max=std_max)
        policy = load_policy(env, SimpleNamespace(agent=agent), saved)
        with torch.inference_mode():
            spread = torch.stack([policy(obs, stochastic_output=True) for _ in range(400)]) - policy(obs)
        assert float(spread.std()) == pytest.approx(std, rel=0.05), std_max
