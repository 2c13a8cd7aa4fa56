"""OverlapPPO (agent.overlap_update): the decoupled update equals SyncFreePPO's without lag, its weights are
pi_prox / pi_behaviour, and the runner collects each rollout with the learner as it was one update before (or the
learner itself after a checkpoint's drain); checkpoints hold every update up to their iteration."""

import copy
from types import SimpleNamespace

import pytest
import torch
from tensordict import TensorDict

from standup.config import AgentCfg
from standup.jobs.overlap_ppo import OverlapPPO
from standup.jobs.sync_free_ppo import SyncFreePPO, UpdateSteps
from standup.jobs.training import StandUpRunner, rsl_rl_cfg
from test_sync_free_ppo import ACT, N, OBS, T, make_alg  # tests/ is on sys.path (pytest's default import mode)


def agent(**kw):
    return AgentCfg(num_envs=N, num_steps_per_env=T, hidden_dims=[32, 16], num_mini_batches=4, num_learning_epochs=2,
                    **kw)


def rollout(alg, seed: int):
    g = torch.Generator().manual_seed(seed)
    torch.manual_seed(seed)
    with torch.inference_mode():  # as the runner collects
        for _ in range(T):
            obs = TensorDict({"policy": torch.randn(N, OBS, generator=g)}, batch_size=[N])
            a = alg.act(obs)
            alg.process_env_step(obs, -(a ** 2).sum(-1), (torch.rand(N, generator=g) < 0.1).long(), {})
        alg.compute_returns(TensorDict({"policy": torch.randn(N, OBS, generator=g)}, batch_size=[N]))


def flat(*modules):
    return torch.cat([p.detach().flatten() for m in modules for p in m.parameters()])


def test_config_selects_overlap_ppo_and_refuses_several_gpus():
    assert type(make_alg(False, overlap_update=True)) is OverlapPPO and issubclass(OverlapPPO, SyncFreePPO)
    cfg = rsl_rl_cfg(agent(overlap_update=True), logger="jsonl")
    cfg["multi_gpu"] = {"global_rank": 0, "local_rank": 0, "world_size": 2}
    obs = TensorDict({"policy": torch.randn(N, OBS)}, batch_size=[N])
    with pytest.raises(ValueError, match="runs on one GPU"):
        OverlapPPO.construct_algorithm(obs, SimpleNamespace(num_envs=N, num_actions=ACT), cfg, "cpu")


def test_without_lag_the_decoupled_update_is_sync_free_ppos():
    ref, new = make_alg(True), make_alg(False, overlap_update=True)
    assert torch.equal(flat(ref.actor, ref.critic), flat(new.actor, new.critic))
    p0 = flat(ref.actor).clone()
    for k in range(3):
        rollout(ref, seed=100 + k)
        new.storage = copy.deepcopy(ref.storage)
        new.sync_behaviour()  # behaviour = learner: no lag
        torch.manual_seed(k)
        l_ref = ref.update()
        torch.manual_seed(k)
        l_new = UpdateSteps(new.overlapped_update(new.storage)).finish()
        assert l_new["behaviour_weight_mean"] == pytest.approx(1.0, abs=1e-5)
        assert l_new["behaviour_weight_max"] == pytest.approx(1.0, abs=1e-5)
        for key in l_ref:
            assert l_new[key] == pytest.approx(l_ref[key], rel=1e-4, abs=1e-6), key
        assert new.learning_rate == pytest.approx(ref.learning_rate, rel=1e-5)
    assert not torch.allclose(flat(ref.actor), p0)
    torch.testing.assert_close(flat(new.actor, new.critic), flat(ref.actor, ref.critic), rtol=1e-4, atol=1e-5)


def test_decouple_writes_the_proximal_policy_and_weights_the_advantages():
    alg = make_alg(False, overlap_update=True)
    rollout(alg, seed=1)  # collected by the behaviour copy (= the learner now)
    with torch.no_grad():  # the learner moves on: it is now one update ahead of the behaviour
        for p in alg.actor.parameters():
            p.add_(0.05 * torch.randn_like(p))
        for p in alg.critic.parameters():
            p.add_(0.05 * torch.randn_like(p))
    st = alg.storage
    obs, actions = st.observations.flatten(0, 1), st.actions.flatten(0, 1)
    with torch.no_grad():
        def dist(model):
            mean = model.mlp(model.get_latent(obs))
            return torch.distributions.Normal(mean, model.distribution.std_param.expand_as(mean))
        behaviour, prox = dist(alg.behaviour_actor), dist(alg.actor)
        lp_b, lp_p = behaviour.log_prob(actions).sum(-1), prox.log_prob(actions).sum(-1)
        values = alg.critic(obs)
    torch.testing.assert_close(st.actions_log_prob.flatten(), lp_b, rtol=1e-5, atol=1e-5)  # what act stored
    adv = st.advantages.clone()
    weights = alg.decouple(st)
    assert not torch.allclose(lp_p, lp_b, atol=1e-3)  # the two policies differ
    torch.testing.assert_close(weights.flatten(), torch.exp(lp_p - lp_b), rtol=1e-4, atol=1e-6)
    torch.testing.assert_close(st.advantages.flatten(), (adv.flatten() * torch.exp(lp_p - lp_b)), rtol=1e-4, atol=1e-6)
    torch.testing.assert_close(st.actions_log_prob.flatten(), lp_p, rtol=1e-5, atol=1e-5)
    torch.testing.assert_close(st.distribution_params[0].flatten(0, 1), prox.mean, rtol=1e-5, atol=1e-6)
    torch.testing.assert_close(st.values.flatten(), values.flatten(), rtol=1e-5, atol=1e-6)


class Env:
    """A 5-observation, 3-action VecEnv that records the behaviour actor's weights at each step."""

    def __init__(self):
        self.num_envs, self.num_actions, self.max_episode_length = N, ACT, 50
        self.episode_length_buf = torch.zeros(N, dtype=torch.long)
        self.device, self.cfg, self.alg, self.seen = "cpu", {}, None, []

    def get_observations(self):
        return TensorDict({"policy": torch.randn(N, OBS)}, batch_size=[N])

    def step(self, actions):
        self.seen.append(flat(self.alg.behaviour_actor))
        return self.get_observations(), -(actions ** 2).sum(-1), (torch.rand(N) < 0.1).long(), {}


def overlapped_runner(log_dir, save_interval, monkeypatch):
    env = Env()
    runner = StandUpRunner(env, rsl_rl_cfg(agent(overlap_update=True, save_interval=save_interval), logger="jsonl"),
                           log_dir=log_dir, device="cpu")
    env.alg, prox = runner.alg, []
    update_steps = OverlapPPO.update_steps

    def recorded(self, storage):  # the learner at the start of each update (after decouple: not changed by it)
        prox.append(flat(self.actor))
        return (yield from update_steps(self, storage))

    monkeypatch.setattr(OverlapPPO, "update_steps", recorded)
    return runner, env, prox


def test_each_rollout_is_collected_by_the_learner_one_update_behind(monkeypatch):
    runner, env, prox = overlapped_runner(None, 25, monkeypatch)  # no log dir: no checkpoints, no drains
    runner.learn(num_learning_iterations=4)
    rollouts = [env.seen[r * T] for r in range(4)]
    assert all(torch.equal(env.seen[r * T + t], rollouts[r]) for r in range(4) for t in range(T))
    assert len(prox) == 4  # one update per rollout, the last after the loop
    assert all(not torch.equal(prox[u], prox[u - 1]) for u in range(1, 4))  # each update moved the learner
    assert torch.equal(rollouts[0], prox[0]) and torch.equal(rollouts[1], prox[0])  # update 0 ran beside rollout 1
    assert torch.equal(rollouts[2], prox[1]) and torch.equal(rollouts[3], prox[2])  # one update behind
    assert torch.equal(flat(runner.alg.behaviour_actor), flat(runner.alg.actor))  # synced after the last update


def test_checkpoints_hold_every_update_up_to_their_iteration(tmp_path, monkeypatch):
    from standup.checkpoint import load_checkpoint

    runner, env, prox = overlapped_runner(str(tmp_path), 2, monkeypatch)
    runner.learn(num_learning_iterations=4)  # checkpoints at 0, 2 and 3 (the last): the pipeline drains there
    rollouts = [env.seen[r * T] for r in range(4)]
    assert len(prox) == 4
    assert torch.equal(rollouts[1], prox[1])  # drained at 0: rollout 1 by the learner after update 0
    assert torch.equal(rollouts[2], prox[1])  # update 1 beside rollout 2: one behind
    assert torch.equal(rollouts[3], prox[3])  # drained at 2
    final = flat(runner.alg.actor)
    for it, after in ((0, prox[1]), (2, prox[3]), (3, final)):
        saved = load_checkpoint(tmp_path / f"model_{it}.pt")
        assert saved["iter"] == it
        weights = torch.cat([v.flatten() for k, v in saved["actor_state_dict"].items()
                             if "normalizer" not in k and k.split(".")[-1] in ("weight", "bias", "std_param")])
        assert torch.equal(weights, after), it
    assert not torch.equal(final, prox[3])
    rows = (tmp_path / "metrics.jsonl").read_text().splitlines()
    assert len(rows) == 4 and "Loss/behaviour_weight_mean" in rows[2] and "Loss/value" not in rows[1]  # 1: no update
