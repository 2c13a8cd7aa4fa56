"""Each MDP term against a hand computation on known states (paper, Table I and Sec. II)."""

import math
from types import SimpleNamespace

import numpy as np
import pytest
import torch

from standup.managers import CurriculumManager, EventManager, RewardManager
from standup.managers.terms import CurriculumTermCfg, EventTermCfg, RewardTermCfg, registered, resolve
from standup.mdp.gates import phase_gates
from standup.mdp import curriculum, events, observations as obs, rewards as rw, terminations as term

N = 3


def quat_about(axis, angle):
    axis = np.asarray(axis, float) / np.linalg.norm(axis)
    return np.concatenate([[math.cos(angle / 2)], math.sin(angle / 2) * axis])


def fake_env(seed=0):
    g = torch.Generator().manual_seed(seed)
    qpos = torch.randn(N, 36, generator=g) * 0.3
    ref = torch.randn(N, 36, generator=g) * 0.3
    for q in (qpos, ref):
        q[:, 3:7] = torch.tensor([1.0, 0, 0, 0])
    env = SimpleNamespace(
        num_envs=N, device=torch.device("cpu"),
        qpos=qpos, qvel=torch.randn(N, 35, generator=g), ref_qpos=ref, ref_qvel=torch.randn(N, 35, generator=g),
        stand_qpos=torch.randn(36, generator=g) * 0.2, phase=torch.tensor([0.0, 0.5, 1.0]),
        actions=torch.rand(N, 29, generator=g) * 2 - 1, prev_actions=torch.rand(N, 29, generator=g) * 2 - 1,
    )
    env.stand_qpos[2] = 0.78
    return env


def test_tracking_rewards_match_paper_formulas():
    env = fake_env()
    e = env.qpos[:, 7:] - env.ref_qpos[:, 7:]
    torch.testing.assert_close(rw.joint_pos_tracking(env, 4.0), torch.exp(-4 * (e**2).sum(1) / 29))
    ev = env.qvel[:, 6:] - env.ref_qvel[:, 6:]
    torch.testing.assert_close(rw.joint_vel_tracking(env, 0.03), torch.exp(-0.03 * (ev**2).sum(1) / 29))
    exy = env.qpos[:, :2] - env.ref_qpos[:, :2]
    torch.testing.assert_close(rw.root_xy_tracking(env, 2.0), torch.exp(-2 * (exy**2).sum(1) / 2))
    dh = env.qpos[:, 2] - env.ref_qpos[:, 2]
    torch.testing.assert_close(rw.pelvis_height_tracking(env, 10.0), torch.exp(-10 * dh**2))


def test_root_orientation_uses_rotation_angle():
    env = fake_env()
    for i, angle in enumerate([0.0, 0.3, 1.2]):
        env.qpos[i, 3:7] = torch.tensor(quat_about([0, 1, 1], angle), dtype=torch.float32)
        env.ref_qpos[i, 3:7] = torch.tensor([1.0, 0, 0, 0])
    env.qpos[2, 3:7] *= -1  # q and -q are the same orientation
    expect = torch.exp(-torch.tensor([0.0, 0.3, 1.2]) ** 2)
    torch.testing.assert_close(rw.root_orientation_tracking(env, 1.0), expect, atol=1e-5, rtol=1e-5)


def test_standing_rewards():
    env = fake_env()
    # pelvis upright, upside down, lying on its back (z axis horizontal)
    env.qpos[0, 3:7] = torch.tensor([1.0, 0, 0, 0])
    env.qpos[1, 3:7] = torch.tensor(quat_about([1, 0, 0], math.pi), dtype=torch.float32)
    env.qpos[2, 3:7] = torch.tensor(quat_about([0, 1, 0], math.pi / 2), dtype=torch.float32)
    torch.testing.assert_close(rw.uprightness(env), torch.tensor([1.0, 0.0, 0.5]), atol=1e-6, rtol=0)
    e = env.qpos[:, 7:] - env.stand_qpos[7:]
    torch.testing.assert_close(rw.stand_pose(env, 5.0), torch.exp(-5 * (e**2).mean(1)))
    torch.testing.assert_close(rw.stand_height(env, 20.0), torch.exp(-20 * (env.qpos[:, 2] - 0.78) ** 2))


def test_penalties():
    env = fake_env()
    torch.testing.assert_close(rw.action_l2(env), (env.actions**2).mean(1))
    torch.testing.assert_close(rw.action_rate_l2(env), ((env.actions - env.prev_actions) ** 2).mean(1))
    v = torch.zeros(N, 2, 3)
    v[0, 0] = torch.tensor([0.3, 0.4, 9.0])  # |v_xy|^2 = 0.25, vertical ignored
    v[0, 1] = torch.tensor([1.0, 0.0, 0.0])  # not in contact -> ignored
    v[1, 1] = torch.tensor([0.0, 2.0, 0.0])
    env.foot_lin_vel = lambda: v
    env.foot_contact = lambda: torch.tensor([[True, False], [True, True], [False, False]])
    torch.testing.assert_close(rw.foot_slip(env), torch.tensor([0.25, 4.0, 0.0]))
    torch.testing.assert_close(rw.constant(env), torch.ones(N))


def test_phase_gates():
    g = phase_gates(torch.tensor([0.0, 0.65, 0.825, 1.0]), 0.65, 0.35, 0.5)
    torch.testing.assert_close(g["stand"], torch.tensor([0.0, 0.0, 0.5, 1.0]))
    torch.testing.assert_close(g["track"], torch.tensor([1.0, 1.0, 0.75, 0.5]))


def test_reward_manager_composes_weights_gates_and_guards_nan():
    env = fake_env()
    cfg = {
        "pose": RewardTermCfg("joint_pos_tracking", {"scale": 4.0}, weight=2.0, gate="track"),
        "up": RewardTermCfg("uprightness", weight=2.0, gate="stand"),
        "alive": RewardTermCfg("constant", weight=0.2),
        "action": RewardTermCfg("action_l2", weight=-0.002),
    }
    gates = phase_gates(env.phase, 0.65, 0.35, 0.5)
    mgr = RewardManager(cfg, env, gate_names=gates)
    r = mgr.compute(gates)
    expect = (2.0 * rw.joint_pos_tracking(env) * gates["track"] + 2.0 * rw.uprightness(env) * gates["stand"]
              + 0.2 - 0.002 * rw.action_l2(env))
    torch.testing.assert_close(r, expect)
    mgr.compute(gates)
    torch.testing.assert_close(mgr.episode_sums["alive"], torch.full((N,), 0.4))
    done = mgr.reset(torch.tensor([True, False, False]))  # (terms, N), rows in names order
    alive = mgr.names.index("alive")
    assert done.shape == (4, N) and float(done[alive, 0]) == pytest.approx(0.4) and float(done[alive, 1]) == 0.0
    assert float(mgr.episode_sums["alive"][0]) == 0.0 and float(mgr.episode_sums["alive"][1]) == pytest.approx(0.4)
    env.actions[1, 0] = float("nan")  # a NaN term value contributes 0 and is counted
    r = mgr.compute(gates)
    assert torch.isfinite(r).all() and int(mgr.nan_count) == 1


def test_reward_manager_weights_and_gates_follow_the_live_term_configs():
    """The manager stacks the terms' values and applies weights and gates as tensors made from the term configs:
    a weight or gate changed by set_term_cfg, or edited in place on get_term_cfg (as a curriculum may), is the
    one the next step uses; step_values and episode_sums stay the per-term rows; a manager with no terms gives 0."""
    env = fake_env()
    gates = phase_gates(env.phase, 0.65, 0.35, 0.5)  # stand = [0, 0, 1], track = [1, 1, 0.5]
    mgr = RewardManager({"alive": RewardTermCfg("constant", weight=0.2),
                         "up": RewardTermCfg("uprightness", weight=2.0, gate="stand")}, env, gate_names=gates)
    up = rw.uprightness(env)
    torch.testing.assert_close(mgr.compute(gates), 0.2 + 2.0 * up * gates["stand"])
    mgr.get_term_cfg("alive").weight = 0.5  # in place
    mgr.set_term_cfg("up", RewardTermCfg("uprightness", weight=-1.0, gate="track"))
    r = mgr.compute(gates)
    torch.testing.assert_close(r, 0.5 - up * gates["track"])
    torch.testing.assert_close(mgr.step_values["up"], -up * gates["track"])
    torch.testing.assert_close(mgr.step_values["alive"], torch.full((N,), 0.5))
    torch.testing.assert_close(mgr.episode_sums["alive"], torch.full((N,), 0.7))
    torch.testing.assert_close(mgr.episode_sums["up"], 2.0 * up * gates["stand"] - up * gates["track"])
    mgr.set_term_cfg("up", RewardTermCfg("uprightness", weight=3.0))  # ungated
    torch.testing.assert_close(mgr.compute({}), 0.5 + 3.0 * up)  # no gate used: none is read
    empty = RewardManager({"alive": None}, env, gate_names=gates)
    assert empty.names == [] and torch.equal(empty.compute(gates), torch.zeros(N))
    assert empty.reset(torch.ones(N, dtype=torch.bool)).shape == (0, N)


def test_reward_manager_rejects_bad_shapes_and_gates():
    env = fake_env()
    with pytest.raises(ValueError, match=r"gate must be null or one of the env's gates \['track'\], got 'sometimes'"):
        RewardManager({"x": RewardTermCfg("constant", gate="sometimes")}, env, gate_names=("track",))
    with pytest.raises(ValueError, match="got 'track'"):  # the manager knows no gate the env did not supply
        RewardManager({"x": RewardTermCfg("constant", gate="track")}, env)
    mgr = RewardManager({"x": RewardTermCfg("tests.test_mdp_terms:_bad_shape")}, env)
    with pytest.raises(ValueError, match="shape"):
        mgr.compute({})


def _bad_shape(env):
    return torch.zeros(env.num_envs, 2)


def test_observation_terms_are_the_paper_vector():
    env = fake_env()
    assert obs.base_qpos(env).shape == (N, 34) and obs.ref_qpos(env).shape == (N, 34)
    torch.testing.assert_close(obs.joint_pos_error(env), env.qpos[:, 7:] - env.ref_qpos[:, 7:])
    torch.testing.assert_close(obs.stand_pose_error(env), env.qpos[:, 7:] - env.stand_qpos[7:])
    torch.testing.assert_close(obs.joint_vel_error(env), env.qvel[:, 6:] - env.ref_qvel[:, 6:])
    total = sum(f(env).reshape(N, -1).shape[1] for f in (
        obs.base_qpos, obs.base_qvel, obs.ref_qpos, obs.ref_qvel, obs.joint_pos_error, obs.joint_vel_error,
        obs.stand_pose_error, obs.phase, obs.last_action))
    assert total == 34 + 35 + 34 + 35 + 29 + 29 + 29 + 1 + 29 == 255


def test_terminations():
    env = fake_env()
    env.qpos[:, 2] = torch.tensor([0.5, -0.2, 1.9])
    assert term.pelvis_height_out_of_range(env, -0.1, 1.8).tolist() == [False, True, True]
    env.qvel[0, 3] = float("inf")
    env.qpos[1, 10] = float("nan")
    assert term.nonfinite_state(env).tolist() == [True, True, False]
    env.episode_length_buf, env.episode_horizon = torch.tensor([0, 669, 670]), torch.tensor([670, 670, 670])
    assert term.time_out(env).tolist() == [False, False, True]


def test_reset_events_sample_start_frames_and_noise():
    n = 4000
    env = SimpleNamespace(num_envs=n, device=torch.device("cpu"), start_frame=torch.full((n,), 9),
                          motion_qpos=torch.arange(10).float()[:, None].repeat(1, 36),
                          motion_qvel=torch.zeros(10, 35), reset_qpos=torch.zeros(n, 36), reset_qvel=torch.zeros(n, 35))
    mask = torch.arange(n) % 2 == 0
    events.reset_to_reference(env, mask, start_frames=6)
    assert set(env.start_frame[mask].tolist()) == set(range(6))
    assert (env.start_frame[~mask] == 9).all()  # untouched worlds keep their frame
    events.joint_position_noise(env, mask, std=0.03)
    events.velocity_noise(env, mask, std=0.1)
    noise_q = env.reset_qpos[:, 7:] - env.motion_qpos[env.start_frame.clamp(max=9)][:, 7:]
    assert float(noise_q.std()) == pytest.approx(0.03, rel=0.05)
    assert float(env.reset_qvel.std()) == pytest.approx(0.1, rel=0.05)
    assert (env.reset_qpos[:, :7] == env.motion_qpos[env.start_frame.clamp(max=9)][:, :7]).all()  # root untouched
    for every in (10, -1):  # every frame of the 10-frame reference
        events.reset_to_reference(env, mask, start_frames=every)
        assert set(env.start_frame[mask].tolist()) == set(range(10))
    for bad in (0, 11):
        with pytest.raises(ValueError, match=f"start_frames={bad} must be in \\[1, 10\\].*10 frames"):
            events.reset_to_reference(env, mask, start_frames=bad)
    events.reset_to_reference(env, mask, start_frames=3, first_frame=7)  # the last three frames
    assert set(env.start_frame[mask].tolist()) == {7, 8, 9}
    assert (env.reset_qpos[mask, 0] == env.start_frame[mask].float()).all()  # the state of the drawn frame
    events.reset_to_reference(env, mask, start_frames=1, first_frame=9)
    assert (env.start_frame[mask] == 9).all()
    with pytest.raises(ValueError, match="start_frames=4 must be in \\[1, 3\\].*first_frame=7"):
        events.reset_to_reference(env, mask, start_frames=4, first_frame=7)
    for bad in (-1, 10):
        with pytest.raises(ValueError, match=f"first_frame={bad} must be in \\[0, 9\\]"):
            events.reset_to_reference(env, mask, start_frames=1, first_frame=bad)


def event_env(events: dict, n=N, **fields):
    """A fake env with an event manager over ``events``."""
    env = SimpleNamespace(num_envs=n, device=torch.device("cpu"), **fields)
    env.event_manager = EventManager(events, env)
    return env


def test_curriculum_is_linear_in_progress():
    env = event_env({"joint_noise": EventTermCfg("joint_position_noise", {"std": 0.0})})
    for p, expect in [(0.0, 0.005), (0.5, 0.0175), (1.0, 0.030)]:
        env.training_progress = lambda p=p: p
        v = curriculum.linear_param(env, "joint_noise", "std", 0.005, 0.030)
        assert v == pytest.approx(expect)
        assert env.event_manager.get_term_cfg("joint_noise").params == {"std": pytest.approx(expect)}
    with pytest.raises(ValueError, match="unknown parameter 'sdt'. Did you mean 'std'"):
        curriculum.linear_param(env, "joint_noise", "sdt", 0.0, 1.0)  # the event's parameters are checked
    with pytest.raises(KeyError, match="no event term 'joint_nosie'. Did you mean 'joint_noise'"):
        curriculum.linear_param(env, "joint_nosie", "std", 0.0, 1.0)


def test_start_state_curriculum_anneals_from_the_whole_motion_to_the_first_frames():
    """1000 reference frames: every frame at progress 0, the first 6 from progress 0.7 on; and the reset
    event then draws frames only from the current range."""
    env = event_env({"start_frame": EventTermCfg("reset_to_reference", {"start_frames": 6})},
                    motion_qpos=torch.zeros(1000, 36))
    for p, expect in [(0.0, 1000), (0.35, 503), (0.7, 6), (1.0, 6)]:
        env.training_progress = lambda p=p: p
        assert curriculum.anneal_start_frames(env, end=6, until=0.7, term="start_frame") == expect
        assert env.event_manager.get_term_cfg("start_frame").params["start_frames"] == expect
    with pytest.raises(ValueError, match="end=0 must be in \\[1, 1000\\]"):
        curriculum.anneal_start_frames(env, end=0, until=0.7)
    with pytest.raises(ValueError, match="until=0"):
        curriculum.anneal_start_frames(env, end=6, until=0.0)


def test_start_state_curriculum_holds_the_whole_motion_before_it_anneals():
    """hold=0.4, until=0.8: every frame up to progress 0.4 (the policy first learns the upright frames), then
    linearly to the first 6 by 0.8: halfway (0.6) 1000 + 0.5 (6 - 1000) = 503."""
    env = event_env({"start_frame": EventTermCfg("reset_to_reference", {"start_frames": 6})},
                    motion_qpos=torch.zeros(1000, 36))
    for p, expect in [(0.0, 1000), (0.4, 1000), (0.6, 503), (0.8, 6), (1.0, 6)]:
        env.training_progress = lambda p=p: p
        assert curriculum.anneal_start_frames(env, end=6, until=0.8, hold=0.4) == expect
    with pytest.raises(ValueError, match="hold=0.8, until=0.8 must satisfy"):
        curriculum.anneal_start_frames(env, end=6, until=0.8, hold=0.8)


def test_reverse_start_curriculum_moves_the_first_start_frame_from_late_to_zero():
    """1001 reference frames, begin=0.75, hold=0.2, until=0.7: starts from frame 750 on up to progress 0.2,
    from 375 on at 0.45 (halfway), from frame 0 (the whole reference) at 0.7 and after; the reset event then
    draws every start frame in [first_frame, 1000], both ends included. 16384 draws miss frame 1000 of 1001 with
    probability (1000/1001)^16384 < 1e-7 (4096 draws missed it about one run in 30); conftest seeds torch besides."""
    n = 16384
    env = event_env({"start_frame": EventTermCfg("reset_to_reference", {"start_frames": -1, "first_frame": 0})}, n=n,
                    motion_qpos=torch.arange(1001.0)[:, None].repeat(1, 36), motion_qvel=torch.zeros(1001, 36),
                    start_frame=torch.zeros(n, dtype=torch.long), reset_qpos=torch.zeros(n, 36),
                    reset_qvel=torch.zeros(n, 36))
    for p, expect in [(0.0, 750), (0.2, 750), (0.45, 375), (0.7, 0), (1.0, 0)]:
        env.training_progress = lambda p=p: p
        assert curriculum.anneal_first_frame(env, begin=0.75, until=0.7, hold=0.2) == expect
        params = env.event_manager.get_term_cfg("start_frame").params
        assert params == {"start_frames": -1, "first_frame": expect}
        events.reset_to_reference(env, torch.ones(n, dtype=torch.bool), **params)
        assert int(env.start_frame.min()) == expect and int(env.start_frame.max()) == 1000
        assert torch.equal(env.reset_qpos[:, 0], env.start_frame.float())  # the drawn frame's pose
    with pytest.raises(ValueError, match="begin=1.0 must be a fraction"):
        curriculum.anneal_first_frame(env, begin=1.0, until=0.7)
    with pytest.raises(ValueError, match="hold=0.7, until=0.7 must satisfy"):
        curriculum.anneal_first_frame(env, begin=0.5, until=0.7, hold=0.7)


def test_unknown_terms_name_the_problem():
    with pytest.raises(KeyError, match="Did you mean.*joint_pos_tracking"):
        resolve("reward", "joint_pos_trackin")
    with pytest.raises(KeyError, match="could not be imported"):
        resolve("reward", "nowhere.module:func")
    assert "foot_slip" in registered("reward") and "phase" in registered("observation")


def _raises_type_error(env):
    raise TypeError("a bug inside the term")


def test_term_params_are_checked_when_the_manager_is_built():
    """Unknown or missing parameters fail at build time, naming term, parameter and the accepted ones."""
    env = fake_env()
    with pytest.raises(ValueError, match=r"reward term 'pose' \(joint_pos_tracking\): unknown parameter 'scal'\. "
                                         r"Did you mean 'scale'\? Accepted parameters: \['scale'\]"):
        RewardManager({"pose": RewardTermCfg("joint_pos_tracking", {"scal": 4.0})}, env)
    with pytest.raises(ValueError, match=r"curriculum term 'noise' \(linear_param\): missing parameter\(s\) \['end', 'start'\]"):
        CurriculumManager({"noise": CurriculumTermCfg("linear_param", {"term": "joint_noise", "param": "std"})}, env)
    with pytest.raises(ValueError, match=r"event term 'push' \(push_by_velocity\): unknown parameter 'velocity'\. "
                                         r"Did you mean 'velocity_range'"):
        EventManager({"push": EventTermCfg("push_by_velocity", {"velocity": {}}, mode="interval",
                                           interval_range_s=[1.0, 2.0])}, env)


def test_type_error_inside_a_term_propagates_as_itself():
    mgr = RewardManager({"x": RewardTermCfg("tests.test_mdp_terms:_raises_type_error")}, fake_env())
    with pytest.raises(TypeError, match="^a bug inside the term$"):
        mgr.compute({})


def test_get_and_set_term_cfg():
    env = fake_env()
    mgr = RewardManager({"pose": RewardTermCfg("joint_pos_tracking", {"scale": 4.0}, weight=2.0)}, env)
    cfg = mgr.get_term_cfg("pose")
    assert (cfg.func, cfg.params, cfg.weight) == ("joint_pos_tracking", {"scale": 4.0}, 2.0)
    mgr.set_term_cfg("pose", RewardTermCfg("joint_pos_tracking", {"scale": 1.0}, weight=3.0))
    torch.testing.assert_close(mgr.compute({}), 3.0 * rw.joint_pos_tracking(env, 1.0))
    with pytest.raises(ValueError, match="unknown parameter 'scal'"):
        mgr.set_term_cfg("pose", RewardTermCfg("joint_pos_tracking", {"scal": 1.0}))
    assert mgr.get_term_cfg("pose").params == {"scale": 1.0}  # a refused config leaves the term as it was
    with pytest.raises(KeyError, match="no reward term 'pos'. Did you mean 'pose'"):
        mgr.get_term_cfg("pos")


def test_event_modes_are_checked():
    env = fake_env()
    with pytest.raises(ValueError, match=r"mode must be one of \('startup', 'reset', 'interval'\), got 'sometimes'"):
        EventManager({"x": EventTermCfg("velocity_noise", {"std": 0.0}, mode="sometimes")}, env)
    for bad in (None, [1.0], [2.0, 1.0], [0.0, 1.0]):
        with pytest.raises(ValueError, match="needs interval_range_s"):
            EventManager({"x": EventTermCfg("push_by_velocity", mode="interval", interval_range_s=bad)}, env)
    with pytest.raises(ValueError, match="interval_range_s is for mode 'interval' only"):
        EventManager({"x": EventTermCfg("velocity_noise", {"std": 0.0}, interval_range_s=[1.0, 2.0])}, env)


def test_interval_event_fires_only_in_the_worlds_due():
    """Per-world timers: the worlds whose timer runs out get the push (and a new interval); the others keep
    their velocity and count down; a reset world draws a fresh interval."""
    n = 4
    env = event_env({"push": EventTermCfg("push_by_velocity", {"velocity_range": {"x": [1.0, 2.0], "z": [-3.0, -3.0]}},
                                          mode="interval", interval_range_s=[0.5, 1.0])},
                    n=n, qvel=torch.zeros(n, 35))
    mgr = env.event_manager
    timers = mgr.time_left["push"]
    assert ((timers >= 0.5) & (timers <= 1.0)).all()  # drawn when built
    mgr.time_left["push"] = torch.tensor([0.01, 0.5, 0.016, 1.0])
    mgr.apply_interval(0.016)
    due = torch.tensor([True, False, True, False])
    v = env.qvel
    assert ((v[due, 0] >= 1.0) & (v[due, 0] <= 2.0)).all() and (v[due, 2] == -3.0).all()
    assert (v[due, 1] == 0).all() and (v[due, 3:] == 0).all()  # y not in the range: no push
    assert (v[~due] == 0).all()  # worlds not due: untouched
    t = mgr.time_left["push"]
    assert ((t[due] >= 0.5) & (t[due] <= 1.0)).all()  # a new interval
    torch.testing.assert_close(t[~due], torch.tensor([0.5, 1.0]) - 0.016)
    mgr.time_left["push"] = torch.full((n,), 0.1)
    mgr.apply_reset(torch.tensor([False, True, False, False]))
    t = mgr.time_left["push"]
    assert 0.5 <= float(t[1]) <= 1.0 and (t[[0, 2, 3]] == 0.1).all()


def test_event_manager_collects_the_model_fields_its_terms_write():
    env = fake_env()
    mgr = EventManager({"friction": EventTermCfg("floor_friction", mode="startup"),
                        "soft": EventTermCfg("floor_solref_timeconst", mode="startup"),
                        "friction2": EventTermCfg("floor_friction", {"friction_range": [1.0, 1.0]}, mode="startup"),
                        "noise": EventTermCfg("velocity_noise", {"std": 0.005})}, env)
    assert mgr.model_fields == ("geom_friction", "geom_solref")
    assert mgr.mode_names("startup") == ["friction", "soft", "friction2"] and mgr.mode_names("reset") == ["noise"]
