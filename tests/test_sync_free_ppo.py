"""SyncFreePPO: the same update as rsl_rl's PPO (parameters, losses, learning rate), one host sync per update,
and checkpoints either class resumes."""

import copy
from types import SimpleNamespace

import pytest
import torch
from rsl_rl.algorithms import PPO
from rsl_rl.utils import resolve_callable
from tensordict import TensorDict

from standup.config import AgentCfg
from standup.jobs.sync_free_ppo import SyncFreePPO, adapt_learning_rate
from standup.jobs.training import rsl_rl_cfg
from standup.profiling import Profiler

N, OBS, ACT, T = 16, 5, 3, 8


def make_alg(sync_free: bool, seed: int = 0, **agent_kw):
    """A PPO of rsl_rl_cfg's settings on a 16-world, 5-observation, 3-action stand-in env."""
    agent = AgentCfg(num_envs=N, num_steps_per_env=T, hidden_dims=[32, 16], num_mini_batches=4,
                     num_learning_epochs=2, sync_free_update=sync_free, **agent_kw)
    cfg = rsl_rl_cfg(agent, logger="jsonl")
    cfg["multi_gpu"] = None
    torch.manual_seed(seed)
    obs = TensorDict({"policy": torch.randn(N, OBS)}, batch_size=[N])
    env = SimpleNamespace(num_envs=N, num_actions=ACT)
    return resolve_callable(cfg["algorithm"]["class_name"]).construct_algorithm(obs, env, cfg, "cpu")


def rollout(alg, seed: int):
    """Fill the storage with a rollout of a fixed random 'environment' (rewards favour small actions)."""
    g = torch.Generator().manual_seed(seed)
    torch.manual_seed(seed)
    for _ in range(T):
        obs = TensorDict({"policy": torch.randn(N, OBS, generator=g)}, batch_size=[N])
        a = alg.act(obs)
        dones = (torch.rand(N, generator=g) < 0.1).long()
        alg.process_env_step(obs, -(a ** 2).sum(-1), dones, {})
    alg.compute_returns(TensorDict({"policy": torch.randn(N, OBS, generator=g)}, batch_size=[N]))


def params(alg):
    return torch.cat([p.detach().flatten() for p in [*alg.actor.parameters(), *alg.critic.parameters()]])


def paired_updates(ref, new, n_updates=3):
    """The same rollouts and minibatch orders for both; returns each update's (ref, new) loss dicts and rates."""
    out = []
    for k in range(n_updates):
        rollout(ref, seed=100 + k)
        new.storage = copy.deepcopy(ref.storage)
        torch.manual_seed(k)
        l_ref = ref.update()
        torch.manual_seed(k)
        l_new = new.update()
        out.append((l_ref, l_new, ref.learning_rate, new.learning_rate))
    return out


@pytest.mark.parametrize("schedule,desired_kl,lr", [("adaptive", 0.01, 3e-4),   # KL below target/2: rate rises
                                                    ("adaptive", 1e-6, 1e-2),   # KL above 2x target: rate falls
                                                    ("fixed", 0.01, 1e-3)])
def test_update_matches_rsl_rl(schedule, desired_kl, lr):
    ref = make_alg(False, schedule=schedule, desired_kl=desired_kl, learning_rate=lr)
    new = make_alg(True, schedule=schedule, desired_kl=desired_kl, learning_rate=lr)
    assert type(ref) is PPO and type(new) is SyncFreePPO
    assert torch.equal(params(ref), params(new))  # same seed, same initial weights
    p0 = params(ref).clone()
    for l_ref, l_new, lr_ref, lr_new in paired_updates(ref, new):
        assert l_ref.keys() == l_new.keys() == {"value", "surrogate", "entropy"}
        for k in l_ref:
            assert isinstance(l_new[k], float)
            assert l_new[k] == pytest.approx(l_ref[k], rel=1e-4, abs=1e-6), k
        assert isinstance(lr_new, float) and lr_new == pytest.approx(lr_ref, rel=1e-5)
    assert not torch.allclose(params(ref), p0)  # the updates changed the weights ...
    torch.testing.assert_close(params(new), params(ref), rtol=1e-4, atol=1e-5)  # ... the same way
    if schedule == "fixed":
        assert ref.learning_rate == lr
    elif desired_kl < 1e-3:
        assert ref.learning_rate < lr  # the decreasing branch was exercised
    else:
        assert ref.learning_rate > lr  # the increasing branch was exercised


def test_adapt_learning_rate_rule_and_bounds():
    lr = torch.tensor(1e-3)
    f = lambda kl, lr=lr: adapt_learning_rate(lr, torch.tensor(kl), 0.01).item()
    assert f(0.03) == pytest.approx(1e-3 / 1.5)   # above 2x target
    assert f(0.004) == pytest.approx(1e-3 * 1.5)  # below target/2
    assert f(0.01) == pytest.approx(1e-3)         # in the band
    assert f(0.0) == pytest.approx(1e-3)          # zero KL: rsl_rl leaves the rate
    assert f(0.03, torch.tensor(1.2e-5)) == pytest.approx(1e-5)  # floor
    assert f(0.001, torch.tensor(8e-3)) == pytest.approx(1e-2)   # ceiling


def count_update_syncs(alg) -> int:
    rollout(alg, seed=7)
    prof = Profiler("cpu")
    prof.wrap(alg, "update", "update")
    prof.count_syncs()
    try:
        alg.update()
    finally:
        prof.restore()
    return prof.syncs["update"]


def test_one_host_sync_per_update():
    minibatches = 4 * 2
    assert count_update_syncs(make_alg(True)) == 1
    # rsl_rl: 3 loss .item()s and at least one KL comparison per minibatch (on CPU also Adam's step counters)
    assert count_update_syncs(make_alg(False)) >= 4 * minibatches


def test_checkpoints_resume_across_classes():
    new = make_alg(True, learning_rate=1e-3)
    rollout(new, 1)
    new.update()
    saved = new.save()
    groups = saved["optimizer_state_dict"]["param_groups"]
    assert all(type(g["lr"]) is float and g["lr"] == new.learning_rate and g["fused"] is None for g in groups)
    assert all(st["step"].device.type == "cpu" for st in saved["optimizer_state_dict"]["state"].values())
    assert isinstance(new.optimizer.param_groups[0]["lr"], torch.Tensor)  # saving left the live optimizer alone

    # rsl_rl's PPO resumes it and takes the same next step as the sync-free one resumed from it
    ref, again = make_alg(False, seed=5), make_alg(True, seed=6)
    ref.load(copy.deepcopy(saved), None, True)
    again.load(copy.deepcopy(saved), None, True)
    assert ref.learning_rate == again.learning_rate == new.learning_rate
    assert again.optimizer.param_groups[0]["lr"] is again._lr and again.optimizer.param_groups[0]["fused"]
    assert torch.equal(params(ref), params(new)) and torch.equal(params(again), params(new))
    paired_updates(ref, again, n_updates=1)
    torch.testing.assert_close(params(again), params(ref), rtol=1e-4, atol=1e-5)

    # and the sync-free one resumes rsl_rl's checkpoint (host step counters, float rate)
    third = make_alg(True, seed=9)
    third.load(copy.deepcopy(ref.save()), None, True)
    assert third.learning_rate == ref.learning_rate and float(third._lr) == pytest.approx(ref.learning_rate)
    rollout(third, 3)
    assert all(map(lambda v: v == v, third.update().values()))  # a finite update after the resume


def test_refuses_what_it_does_not_implement():
    alg = make_alg(False)
    with pytest.raises(ValueError, match="fused Adam.*sgd"):
        SyncFreePPO(alg.actor, alg.critic, alg.storage, optimizer="sgd")


@pytest.mark.parametrize("sync_free", [False, True])
def test_compiled_models_update_like_eager_and_save_plain_weights(sync_free):
    """agent.torch_compile_mode reaches rsl_rl: actor and critic are torch.compile'd, an update moves the weights
    as the eager one does (to float rounding), and the checkpoint holds the plain modules' keys."""
    ref = make_alg(sync_free)
    new = make_alg(sync_free, torch_compile_mode="default")
    assert isinstance(new.actor, torch._dynamo.eval_frame.OptimizedModule)
    assert not isinstance(ref.actor, torch._dynamo.eval_frame.OptimizedModule)
    p0 = params(ref).clone()
    paired_updates(ref, new, n_updates=1)
    assert not torch.allclose(params(ref), p0)
    torch.testing.assert_close(params(new), params(ref), rtol=1e-4, atol=1e-5)
    saved = new.save()
    assert saved["actor_state_dict"].keys() == ref.save()["actor_state_dict"].keys()
    assert not any("_orig_mod" in k for k in saved["actor_state_dict"])
