"""StandUpEnv on Warp's CPU device: timing of the reference, resets, action clipping, observations."""

import math

import pytest
import torch

from standup import tasks
from standup.envs.standup_env import StandUpEnv

N = 3


@pytest.fixture(scope="module")
def env():
    task = tasks.make_task("g1_hard")
    task.env.motion = "default"
    return StandUpEnv(task.env, num_envs=N, device="cpu")


def test_episode_length_and_reference_timing(env):
    dt = env.dt
    assert dt == pytest.approx(0.016)  # frame skip 8 x 2 ms
    assert env.max_episode_length == math.ceil(env.motion.duration / dt) + round(2.0 / dt)
    env.reset()
    start = env.start_frame.clone()
    assert (start >= 0).all() and (start < 6).all()
    for k in range(1, 4):
        env.step(torch.zeros(N, env.num_actions))
        expect = (start + round(k * dt * env.motion_fps)).clamp(max=env.num_frames - 1)
        assert torch.equal(env.ref_index, expect)
        torch.testing.assert_close(env.phase, expect.float() / (env.num_frames - 1))


def test_actions_are_residuals_clipped_to_joint_limits(env):
    env.reset()
    big = torch.full((N, env.num_actions), 50.0)
    env.step(big)
    assert torch.equal(env.actions, torch.ones(N, env.num_actions))  # clipped to [-1, 1]
    ctrl = env.sim.ctrl
    assert (ctrl <= env.ctrl_high + 1e-6).all() and (ctrl >= env.ctrl_low - 1e-6).all()
    # where the limit is not reached, q_cmd = q_ref + 0.25 a, with the reference of the stepped frame
    free = (env.ref_qpos_at_action + 0.25 < env.ctrl_high)
    torch.testing.assert_close(ctrl[free], (env.ref_qpos_at_action + 0.25)[free])


def test_masked_reset_only_touches_finished_worlds(env):
    env.reset()
    for _ in range(5):
        env.step(torch.zeros(N, env.num_actions))
    before = env.qpos.clone()
    mask = torch.tensor([True, False, False])
    env._reset(mask)
    assert torch.equal(env.qpos[1:], before[1:])
    assert int(env.episode_length_buf[0]) == 0 and int(env.episode_length_buf[1]) == 5
    torch.testing.assert_close(env.qpos[0, :7], env.motion_qpos[env.start_frame[0], :7])


def test_failure_terminates_and_resets(env):
    env.reset()
    env.qpos[1, 2] = 2.5  # pelvis above 1.8 m
    _, rew, done, extras = env.step(torch.zeros(N, env.num_actions))
    assert done.tolist() == [False, True, False]
    assert extras["terminated"].tolist() == [False, True, False] and not extras["time_outs"].any()
    assert int(env.episode_length_buf[1]) == 0 and float(env.qpos[1, 2]) < 0.5
    assert torch.isfinite(rew).all()


def test_time_out_is_reported_for_bootstrapping(env):
    env.reset()
    env.episode_length_buf[:] = env.max_episode_length - 1
    _, _, done, extras = env.step(torch.zeros(N, env.num_actions))
    assert done.all() and extras["time_outs"].all() and not extras["terminated"].any()


def test_observations_are_finite_and_sized(env):
    env.reset()
    obs = env.get_observations()
    assert obs["policy"].shape == (N, 255)
    assert torch.isfinite(obs["policy"]).all()
    o = obs["policy"][0]
    torch.testing.assert_close(o[:34], env.qpos[0, 2:])  # qpos[2:] first
    assert float(o[34 + 35 + 34 + 35 + 29 * 3]) == pytest.approx(float(env.phase[0]))  # phase before a_{t-1}


def test_foot_velocity_and_contact_match_cpu_mujoco(env):
    """The terms' foot velocity (from cvel) and foot contact (from the contact buffer) vs plain MuJoCo."""
    import mujoco
    import numpy as np

    env.reset()
    for _ in range(20):
        env.step(0.5 * torch.randn(N, env.num_actions))
    env.sim.forward()  # derived quantities at the current state
    m = env.mj_model
    d = mujoco.MjData(m)
    d.qpos[:] = env.qpos[0].double().numpy()
    d.qvel[:] = env.qvel[0].double().numpy()
    mujoco.mj_forward(m, d)
    v = np.zeros(6)
    for k, b in enumerate(env.robot.foot_bodies):
        mujoco.mj_objectVelocity(m, d, mujoco.mjtObj.mjOBJ_XBODY, b, v, 0)  # world frame, at the body origin
        np.testing.assert_allclose(env.foot_lin_vel()[0, k].numpy(), v[3:], atol=2e-4)
    feet = [set(g for g in env.robot.foot_geoms if m.geom_bodyid[g] == b) for b in env.robot.foot_bodies]
    cpu = [any(set(d.contact[i].geom) & f and env.robot.floor_geom in d.contact[i].geom for i in range(d.ncon)) for f in feet]
    assert env.foot_contact()[0].tolist() == cpu
    # a standing world has both feet on the floor, a lifted one none
    q = torch.as_tensor(env.robot.stand_qpos, dtype=torch.float32).repeat(N, 1)
    q[:, 2] -= 0.003
    q[2, 2] += 0.5
    env.sim.set_state(torch.arange(N), q, torch.zeros(N, m.nv))
    env.sim.forward()
    assert env.foot_contact().tolist()[1:] == [[True, True], [False, False]]


def test_ppo_reward_is_table_reward_times_policy_dt(env):
    """step() hands PPO sum_i w_i r_i scaled by dt (env.reward_scale=None); the terms stay in Table I units."""
    env.reset()
    _, rew, _, _ = env.step(torch.zeros(N, env.num_actions))
    table = sum(env.reward_manager.step_values.values())
    assert env.reward_scale == pytest.approx(0.016)
    torch.testing.assert_close(rew, table * 0.016)
    assert float(table.abs().max()) > 0.1  # the terms are not all zero


@pytest.mark.parametrize("bad", [0.0, -1.0, float("nan")])
def test_bad_reward_scale_is_refused_before_building_anything(bad):
    task = tasks.make_task("g1_hard")
    task.env.reward_scale = bad
    with pytest.raises(ValueError, match="reward_scale"):
        StandUpEnv(task.env, num_envs=1, device="cpu")


def test_last_action_observation_is_the_action_just_applied(env):
    """o_{t+1} carries a_t (paper: a_{t-1} in o_t), not the action before it; zero after a reset;
    the smoothness penalty still sees a_t - a_{t-1}."""
    env.reset()
    last = slice(255 - 29, 255)  # the last block of the paper's observation
    assert torch.equal(env.obs["policy"][:, last], torch.zeros(N, 29))
    g = torch.Generator().manual_seed(3)
    a1 = 3.0 * torch.rand(N, env.num_actions, generator=g) - 1.5  # some entries outside [-1, 1]
    a2 = 2.0 * torch.rand(N, env.num_actions, generator=g) - 1.0
    obs, _, _, _ = env.step(a1)
    torch.testing.assert_close(obs["policy"][:, last], a1.clamp(-1, 1))
    obs, _, _, _ = env.step(a2)
    torch.testing.assert_close(obs["policy"][:, last], a2)
    torch.testing.assert_close(env.prev_actions, a1.clamp(-1, 1))
    torch.testing.assert_close(env.reward_manager.step_values["action_smoothness"],
                               -0.005 * (a2 - a1.clamp(-1, 1)).square().mean(-1))
    env.reset()
    assert torch.equal(env.get_observations()["policy"][:, last], torch.zeros(N, 29))


@pytest.mark.parametrize("frame", ["next", "commanded"])
def test_reward_is_scored_against_the_configured_reference_frame(frame):
    """env.reward_frame: "next" scores the stepped state against i_{t+1}, "commanded" against the
    frame i_t the action aimed at (the authors' code); the observation shows i_{t+1} either way."""
    task = tasks.make_task("g1_hard")
    task.env.motion = "default"
    task.env.reward_frame = frame
    task.env.ref_root_velocity = "zero"
    e = StandUpEnv(task.env, num_envs=2, device="cpu")
    assert torch.equal(e.motion_qvel[:, :6], torch.zeros(e.num_frames, 6))
    torch.testing.assert_close(e.motion_qvel[:, 6:], torch.as_tensor(e.motion.qvel[:, 6:], dtype=torch.float32))
    e.reset()
    for _ in range(3):
        before = e.ref_index.clone()
        obs, _, _, _ = e.step(torch.zeros(2, e.num_actions))
        assert not torch.equal(before, e.ref_index)
        scored = before if frame == "commanded" else e.ref_index
        err = e.qpos[:, 7:] - e.motion_qpos[scored, 7:]
        pose = 2.0 * torch.exp(-4.0 * err.square().mean(-1))  # weight 2, tracking gate 1 while phase < 0.65
        torch.testing.assert_close(e.reward_manager.step_values["pose"], pose)
        torch.testing.assert_close(obs["policy"][:, 69:103], e.motion_qpos[e.ref_index, 2:])  # ref_qpos block
    task.env.reward_frame = "previous"
    with pytest.raises(ValueError, match="env.reward_frame must be one of"):
        StandUpEnv(task.env, num_envs=1, device="cpu")


@pytest.fixture(scope="module")
def env_events():
    """g1_hard with startup (per-world floor friction and softness), interval (push) and a noise curriculum."""
    from standup.managers.terms import CurriculumTermCfg, EventTermCfg

    task = tasks.make_task("g1_hard")
    task.env.motion = "default"
    task.env.events.update({
        "friction": EventTermCfg("floor_friction", {"friction_range": [0.05, 1.5]}, mode="startup"),
        "softness": EventTermCfg("floor_solref_timeconst", {"timeconst_range": [0.02, 0.1]}, mode="startup"),
        "push": EventTermCfg("push_by_velocity", {"velocity_range": {"x": [3.0, 3.0]}}, mode="interval",
                             interval_range_s=[100.0, 100.0]),  # fires only where a test runs the timer out
    })
    task.env.curriculum = {"joint_noise": CurriculumTermCfg(
        "linear_param", {"term": "joint_noise", "param": "std", "start": 0.0, "end": 0.5})}
    return StandUpEnv(task.env, num_envs=N, device="cpu")


def test_startup_events_give_each_world_its_own_floor(env_events):
    """floor_friction / floor_solref_timeconst: per-world values in range in the Warp model (other geoms
    keep the compiled values), and the physics uses them: on a slippery floor a pushed robot slides further."""
    e = env_events
    m, f = e.mj_model, e.robot.floor_geom
    friction, solref = e.sim.model_field("geom_friction"), e.sim.model_field("geom_solref")
    assert friction.shape == (N, m.ngeom, 3) and solref.shape == (N, m.ngeom, 2)
    mu, tc = friction[:, f, 0], solref[:, f, 0]
    assert ((mu >= 0.05) & (mu <= 1.5)).all() and len(set(mu.tolist())) == N
    assert ((tc >= 0.02) & (tc <= 0.1)).all() and len(set(tc.tolist())) == N
    others = [g for g in range(m.ngeom) if g != f]
    torch.testing.assert_close(friction[:, others], torch.as_tensor(m.geom_friction[others], dtype=torch.float32).expand(N, -1, -1))
    torch.testing.assert_close(solref[:, f, 1], torch.full((N,), float(m.geom_solref[f, 1])))
    # physics: the same lying state and push in every world, floor friction 0.05 / 1.5 / 1.5
    friction[:, f, 0] = torch.tensor([0.05, 1.5, 1.5])
    solref[:, f, 0] = 0.02
    e.reset()
    q, v = e.qpos[:1].repeat(N, 1), torch.zeros(N, m.nv)
    v[:, 0] = 1.5
    e.sim.set_state(torch.arange(N), q, v, e.sim.ctrl[:1].repeat(N, 1))
    for _ in range(15):
        e.sim.step()
    slide = e.qpos[:, 0] - q[:, 0]
    assert float(slide[0]) > float(slide[1]) + 0.05, slide
    assert float(slide[1]) == pytest.approx(float(slide[2]), abs=1e-5)


def test_curriculum_changes_the_noise_applied_at_reset(env_events):
    """linear_param through the event manager: joint noise std 0 at progress 0 (the reset state is the reference
    frame exactly), 0.5 at progress 1 (the reset joints deviate from it by ~0.5 rad)."""
    e = env_events
    e.training_horizon = 100
    deviation = {}
    for counter in (0, 100):
        e.common_step_counter = counter
        e.reset()
        deviation[counter] = e.qpos[:, 7:] - e.motion_qpos[e.start_frame, 7:]
    assert e.event_manager.get_term_cfg("joint_noise").params["std"] == 0.5
    assert e.curriculum_manager.state["joint_noise"] == 0.5
    assert float(deviation[0].abs().max()) == 0.0
    assert 0.35 < float(deviation[100].std()) < 0.65
    e.common_step_counter = 0
    e.reset()


def test_interval_push_in_step_reaches_only_the_worlds_due(env_events):
    e = env_events
    e.reset()
    e.event_manager.time_left["push"] = torch.tensor([0.001, 50.0, 0.001])
    e.step(torch.zeros(N, e.num_actions))
    vx = e.qvel[:, 0]
    assert float(vx[0]) > 2.5 and float(vx[2]) > 2.5 and abs(float(vx[1])) < 0.5, vx
    assert float(e.event_manager.time_left["push"][0]) == pytest.approx(100.0)


def test_a_step_makes_no_tensor_from_python_data(env_events):
    """No term, reset or push builds a tensor from Python data during a step: on a GPU, indexing with a list
    or ``torch.tensor(...)`` copies to the device and waits for it (a host sync each step; the feet's list
    index in the foot-slip reward was one)."""
    from standup.profiling import OUTSIDE, Profiler

    e = env_events
    e.reset()
    zeros = torch.zeros(N, e.num_actions)
    e.step(zeros)  # first-use caches (index tensors) are made here, outside the counted steps
    e.event_manager.time_left["push"] = torch.tensor([0.001, 50.0, 0.001])  # world 0 and 2 are pushed
    e.episode_length_buf[1] = e.max_episode_length  # world 1 times out and is reset inside the step
    p = Profiler("cpu")
    p.count_ops()
    try:
        e.step(zeros)
        e.step(zeros)
    finally:
        p.restore()
    assert int(e.episode_length_buf[1]) <= 2 and float(e.event_manager.time_left["push"][0]) > 50.0  # both happened
    assert p.ops[OUTSIDE] > 100  # the counter saw the step's ops
    assert dict(p.host_data) == {}


def test_robot_cfg_names_are_checked():
    from standup.sim.robot import RobotCfg
    from standup.sim.scene import RobotIndex, build_robot_model
    from standup.sim import floor

    cfg = RobotCfg()
    m = build_robot_model(floor.hard(), cfg)
    idx = RobotIndex.from_model(m, cfg)
    assert len(idx.joint_names) == m.nu and idx.stand_qpos.shape == (m.nq,) and idx.ctrl_low.shape == (m.nu,)
    assert m.geom(idx.floor_geom).name == "floor" and m.body(idx.pelvis_body).name == "pelvis"
    for field, bad in (("pelvis_body", "hips"), ("stand_key", "standing"), ("floor_geom", "ground")):
        with pytest.raises(KeyError, match=f"no (body|keyframe|geom) named '{bad}'"):
            RobotIndex.from_model(m, RobotCfg(**{field: bad}))


def test_last_action_delay_1_is_the_observation_of_policies_trained_before_the_fix():
    """delay=1 observes the action before the one just applied (what every policy trained before the fix saw);
    the shipped pre-fix policies' configs say so, and delay=2 is refused by name."""
    task = tasks.make_task("g1_hard")
    task.env.motion = "default"
    task.env.observations["policy"].terms["last_action"].params = {"delay": 1}
    e = StandUpEnv(task.env, num_envs=2, device="cpu")
    last = slice(255 - 29, 255)
    a1, a2 = torch.full((2, e.num_actions), 0.3), torch.full((2, e.num_actions), -0.6)
    assert torch.equal(e.step(a1)[0]["policy"][:, last], torch.zeros(2, 29))
    torch.testing.assert_close(e.step(a2)[0]["policy"][:, last], a1)
    from standup.mdp import observations as obs

    with pytest.raises(ValueError, match="delay=2 must be 0"):
        obs.last_action(e, delay=2)


def test_log_interval_and_training_horizon_are_constructor_arguments():
    """The log flush (the trainer's: once an iteration) is separate from the overflow-check interval."""
    task = tasks.make_task("g1_hard")
    e = StandUpEnv(task.env, num_envs=1, device="cpu", log_interval=3, training_horizon=6)
    assert e.overflow_check_interval == task.env.sim.overflow_check_interval != e.log_interval
    logs = [("log" in e.step(torch.zeros(1, e.num_actions))[3]) for _ in range(6)]
    assert logs == [False, False, True, False, False, True]
    assert e.training_progress() == 1.0
    assert e.command_manager.get_term("motion").episode_steps == e.max_episode_length


def test_episode_log_holds_the_means_of_the_episodes_that_ended():
    """extras["log"] (every log_interval steps) gives, over the episodes that ended since the last one: each reward
    term's mean per step (Table I's weighted units), the share of episodes each termination ended, the mean length
    in seconds; worked out here from step_values and the worlds' own step counts."""
    task = tasks.make_task("g1_hard")
    task.env.motion = "default"
    task.env.episode_length_s = 0.04  # 3 steps of 0.016 s: the worlds time out at steps 3 and 6
    e = StandUpEnv(task.env, num_envs=2, device="cpu", log_interval=7)
    e.reset()
    names = e.reward_manager.names
    running = torch.zeros(len(names), 2)
    length = torch.zeros(2)
    per_step, lengths = [], []
    g = torch.Generator().manual_seed(5)
    for k in range(1, 8):
        _, _, done, extras = e.step(torch.rand(2, e.num_actions, generator=g) * 0.4 - 0.2)
        running += torch.stack([e.reward_manager.step_values[n] for n in names])
        length += 1
        for w in torch.nonzero(done).flatten().tolist():
            per_step.append(running[:, w] / length[w])
            lengths.append(float(length[w]))
            running[:, w] = 0.0
            length[w] = 0.0
        assert ("log" in extras) == (k == 7)
    log = extras["log"]
    assert len(lengths) == 4 and lengths == [3.0] * 4
    expect = torch.stack(per_step).mean(0)
    for i, n in enumerate(names):
        assert log[f"Episode_Reward/{n}"] == pytest.approx(float(expect[i]), rel=1e-5, abs=1e-7), n
    assert log["Episode_Termination/time_out"] == 1.0 and log["Episode_Termination/pelvis_height"] == 0.0
    assert log["Episode/length_s"] == pytest.approx(3 * e.dt)
    assert 0.0 < log["Episode/final_pelvis_height"] < 0.5  # lying, 3 steps after a reset
    assert abs(log["Episode_Reward/alive"] - 0.2) < 1e-6  # the constant 0.2 a step
