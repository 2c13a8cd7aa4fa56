"""The proprioceptive observation (what a real G1 measures) and the asymmetric actor-critic built on it:
values for known states against hand computation and CPU MuJoCo, yaw invariance, sensor noise, rsl_rl's
observation groups, ``obs=proprio`` and a one-iteration g1_robust training run on CPU."""

import math
import os
import subprocess
import sys
from pathlib import Path
from types import SimpleNamespace

import mujoco
import numpy as np
import pytest
import torch
from omegaconf import OmegaConf

from standup import tasks
from standup.managers.observation_manager import ObservationGroup
from standup.mdp import observations as O
from standup.mdp.randomization import RootFrame
from standup.sim import floor
from standup.sim.robot import RobotCfg
from standup.sim.scene import build_robot_model
from standup.tasks import mdp_tables as t
from standup.jobs.training import obs_groups, rsl_rl_cfg

ROOT = Path(__file__).resolve().parent.parent


@pytest.fixture(scope="module")
def model():
    return build_robot_model(floor.hard(), RobotCfg())


def _state(model, n=4, seed=0):
    """n random lying-ish states (random root orientation, joints and velocities) and reference states."""
    g = torch.Generator().manual_seed(seed)
    def rand_state():
        q = torch.zeros(n, model.nq)
        q[:, 2] = 0.1
        quat = torch.randn(n, 4, generator=g)
        q[:, 3:7] = quat / quat.norm(dim=-1, keepdim=True)
        q[:, 7:] = 0.3 * torch.randn(n, model.nq - 7, generator=g)
        return q, torch.randn(n, model.nv, generator=g)
    (q, v), (rq, rv) = rand_state(), rand_state()
    return SimpleNamespace(num_envs=n, device=torch.device("cpu"), qpos=q, qvel=v, ref_qpos=rq, ref_qvel=rv,
                           phase=torch.rand(n, generator=g), actions=torch.rand(n, model.nu, generator=g),
                           prev_actions=torch.rand(n, model.nu, generator=g))


def test_projected_gravity_of_a_pitched_pelvis():
    """Pitched by +30 deg about its y axis (nose down), gravity in the pelvis frame is (sin 30, 0, -cos 30)."""
    a = math.radians(30)
    env = SimpleNamespace(qpos=torch.tensor([[0, 0, 0.7, math.cos(a / 2), 0, math.sin(a / 2), 0]]),
                          ref_qpos=torch.tensor([[0, 0, 0.7, 1.0, 0, 0, 0]]))
    torch.testing.assert_close(O.projected_gravity(env), torch.tensor([[math.sin(a), 0.0, -math.cos(a)]]))
    torch.testing.assert_close(O.ref_projected_gravity(env), torch.tensor([[0.0, 0.0, -1.0]]))


def test_imu_terms_match_cpu_mujoco(model):
    """projected gravity = R^T (0, 0, -1) and base angular velocity = R^T w_world from MuJoCo's pelvis xmat and cvel."""
    env = _state(model)
    g, w = O.projected_gravity(env), O.base_ang_vel(env)
    pelvis = 1
    for i in range(env.num_envs):
        d = mujoco.MjData(model)
        d.qpos[:], d.qvel[:] = env.qpos[i].double().numpy(), env.qvel[i].double().numpy()
        mujoco.mj_forward(model, d)
        rot = d.xmat[pelvis].reshape(3, 3)
        np.testing.assert_allclose(g[i].numpy(), rot.T @ np.array([0, 0, -1.0]), atol=1e-5)
        np.testing.assert_allclose(w[i].numpy(), rot.T @ d.cvel[pelvis, :3], atol=1e-5)


def test_proprio_observation_does_not_see_yaw_or_position(model):
    """Turning robot and reference about the vertical and shifting them leaves the actor's observation unchanged
    (and it has no root height, world position, linear velocity or yaw in it)."""
    env = _state(model)
    group = ObservationGroup(t.proprio_observations()["policy"].terms, env)
    before = group.compute()
    frame = RootFrame(env, torch.tensor([0.2, 0.1]))
    frame.yaw, frame.offset = torch.tensor([0.5, -1.0, 3.0, 2.0]), torch.randn(4, 2)
    env.qpos, env.qvel = frame.apply(env.qpos, env.qvel)
    env.ref_qpos, env.ref_qvel = frame(env, env.ref_qpos, env.ref_qvel)  # the reference turns with it (the hook)
    torch.testing.assert_close(group.compute(), before, atol=2e-5, rtol=0)
    env.qpos[:, 2] += 0.3  # root height
    env.qvel[:, :3] += 1.0  # world linear velocity
    torch.testing.assert_close(group.compute(), before, atol=2e-5, rtol=0)
    assert before.shape[1] == 3 + 3 + 29 * 4 + 3 + 1 + 29


def test_sensor_noise_is_per_term(model):
    env = _state(model, n=2000)
    terms = {"joint_pos": t.T("joint_pos"), "phase": t.T("phase")}
    group = ObservationGroup(terms, env, noise={"joint_pos": 0.05})
    out = group.compute()
    assert torch.equal(out[:, -1], env.phase)  # no noise on phase
    err = out[:, :29] - env.qpos[:, 7:]
    assert 0.047 < float(err.std()) < 0.053 and abs(float(err.mean())) < 0.002
    with pytest.raises(ValueError, match="no such term"):
        ObservationGroup(terms, env, noise={"gravity": 0.1})


def test_history_stacks_the_last_steps_newest_first_and_restarts_at_a_reset(model):
    """history 3: [o_t, o_{t-1}, o_{t-2}] of the group's own vectors; a world whose episode has just begun
    (episode_length_buf 0) holds its first vector in every slot, the others go on; a bad history is refused."""
    env = _state(model, n=2)
    env.episode_length_buf = torch.zeros(2, dtype=torch.long)
    terms = {"joint_pos": t.T("joint_pos"), "phase": t.T("phase")}
    single, stacked = ObservationGroup(terms, env), ObservationGroup(terms, env, history=3)
    frames = []
    for step in range(4):
        if step:
            env.qpos = env.qpos + 0.1
            env.phase = env.phase + 0.01
            env.episode_length_buf = env.episode_length_buf + 1
        frames.append(single.compute())
        out = stacked.compute()
        want = [frames[max(0, step - k)] for k in range(3)]  # before the first step: the first vector
        torch.testing.assert_close(out, torch.cat(want, dim=-1), rtol=0, atol=0)
    env.qpos = env.qpos + 0.1
    env.episode_length_buf = torch.tensor([0, 4])  # world 0 was reset this step
    frame, out = single.compute(), stacked.compute().view(2, 3, -1)
    torch.testing.assert_close(out[0], frame[0].expand(3, -1), rtol=0, atol=0)
    torch.testing.assert_close(out[1], torch.stack([frame[1], frames[3][1], frames[2][1]]), rtol=0, atol=0)
    assert out.shape[-1] == 30 and not torch.equal(out[1, 0], out[1, 1])
    for bad in (0, 1.5, True):
        with pytest.raises(ValueError, match="history must be a whole number"):
            ObservationGroup(terms, env, history=bad)


def test_an_actor_widened_to_a_history_acts_on_the_newest_step_as_before(tmp_path):
    """widen_actor_history (a fine-tune from a policy trained without the history): the shipped robust actor
    widened to 3 steps gives the same actions whatever the older steps hold; sizes that are no whole history
    of it are refused by name."""
    from standup.checkpoint import widen_actor_history
    from standup.deploy.export import actor_actions, load_actor

    shipped = ROOT / "policies" / "g1_robust_default.pt"
    saved = torch.load(shipped, weights_only=True)
    d = saved["actor_state_dict"]["obs_normalizer._mean"].shape[-1]
    torch.save(dict(saved, actor_state_dict=widen_actor_history(saved["actor_state_dict"], 3 * d)), tmp_path / "w.pt")
    agent = tasks.make_task("g1_robust").agent
    narrow, wide = load_actor(shipped, agent), load_actor(tmp_path / "w.pt", agent)
    g = torch.Generator().manual_seed(0)
    obs, older = torch.randn(8, d, generator=g), 3.0 * torch.randn(8, 2 * d, generator=g)
    a = actor_actions(narrow, obs)
    torch.testing.assert_close(actor_actions(wide, torch.cat([obs, older], dim=-1)), a, rtol=0, atol=1e-6)
    assert a.abs().max() > 0.05
    assert widen_actor_history(saved["actor_state_dict"], d) is saved["actor_state_dict"]
    for bad in (d + 10, d // 2):
        with pytest.raises(ValueError, match="not a history of whole steps"):
            widen_actor_history(saved["actor_state_dict"], bad)


def test_rsl_rl_gets_a_privileged_critic():
    assert obs_groups(["policy"]) == {"actor": ["policy"], "critic": ["policy"]}
    assert obs_groups(["policy", "critic"]) == {"actor": ["policy"], "critic": ["critic"]}
    task = tasks.make_task("g1_robust")
    assert rsl_rl_cfg(task.agent, env_groups=list(task.env.observations))["obs_groups"]["critic"] == ["critic"]


def test_obs_proprio_replaces_the_task_observation():
    from standup.jobs.train import to_task

    cfg = OmegaConf.create(OmegaConf.to_container(OmegaConf.structured(tasks.make_task("g1_hard"))))
    cfg.obs = "proprio"  # as conf/config.yaml's top-level key
    task = to_task(cfg)
    assert set(task.env.observations) == {"policy", "critic"}
    assert "gravity" in task.env.observations["policy"].terms and "qpos" in task.env.observations["critic"].terms
    cfg.obs = None
    assert set(to_task(cfg).env.observations) == {"policy"}  # the paper's tasks keep their observation
    cfg.obs = "nonsense"
    with pytest.raises(ValueError, match="proprio"):
        to_task(cfg)


def test_g1_robust_trains_one_iteration_with_two_observation_groups(tmp_path):
    run = tmp_path / "run"
    cmd = [sys.executable, str(ROOT / "tools" / "train.py"), "task=g1_robust", "device=cpu", "agent.num_envs=2",
           "agent.max_iterations=1", "agent.num_steps_per_env=4", "logger=jsonl", f"checkpoint_dir={run}"]
    p = subprocess.run(cmd, cwd=ROOT, env=dict(os.environ, PYTHONUNBUFFERED="1"), capture_output=True, text=True,
                       timeout=600)
    assert p.returncode == 0, p.stdout[-3000:] + p.stderr[-3000:]
    assert "[policy] 155 dims" in p.stdout and "[critic] 259 dims" in p.stdout
    saved = torch.load(run / "model_0.pt", weights_only=True)
    actor_in = [v for k, v in saved["actor_state_dict"].items() if k.endswith("0.weight")][0].shape[1]
    critic_in = [v for k, v in saved["critic_state_dict"].items() if k.endswith("0.weight")][0].shape[1]
    assert (actor_in, critic_in) == (155, 259)
    assert "task_name: g1_robust" in (run / "config.yaml").read_text()


@pytest.mark.parametrize("delay", [0, 1])
def test_deploy_blocks_equal_the_torch_terms(model, delay):
    """standup/deploy/observation.py's numpy blocks (float64) rebuild the g1_robust actor observation term by term."""
    from standup.deploy import observation as D

    env = _state(model, n=8, seed=3)
    for k in ("qpos", "qvel", "ref_qpos", "ref_qvel", "phase", "actions", "prev_actions"):
        setattr(env, k, getattr(env, k).double())
    terms = dict(t.proprio_observations()["policy"].terms)
    terms["last_action"] = t.T("last_action", {"delay": delay})
    blocks = D.layout(terms)
    assert sum(b["size"] for b in blocks) == 155
    group = ObservationGroup(terms, env)
    for i in range(env.num_envs):
        n = lambda x: x[i].numpy()
        s = D.State(qpos=n(env.qpos), qvel=n(env.qvel), ref_qpos=n(env.ref_qpos), ref_qvel=n(env.ref_qvel),
                    stand_qpos=np.zeros(model.nq), phase=float(env.phase[i]), action=n(env.actions),
                    prev_action=n(env.prev_actions))
        for b in blocks:
            ref = group._call(b["name"])[i].reshape(-1).numpy()
            np.testing.assert_allclose(D.block_of(b["term"], b["params"]).fn(s), ref, rtol=0, atol=1e-12,
                                       err_msg=b["name"])
        np.testing.assert_allclose(D.build(blocks, s), group.compute()[i].numpy(), rtol=0, atol=1e-12)
