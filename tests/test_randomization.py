"""Domain-randomisation terms (standup.mdp.randomization) on Warp's CPU device: per-world model fields in range
and seen by the physics, action latency, pushes limited to the worlds due and a phase window, the turned start
pose (with its reference), and the range-widening curriculum."""

import math
from types import SimpleNamespace

import mujoco
import numpy as np
import pytest
import torch
import warp as wp

from standup import tasks
from standup.envs.standup_env import StandUpEnv
from standup.managers.terms import CurriculumTermCfg, EventTermCfg
from standup.mdp import randomization as R
from standup.mdp.events import push_by_velocity
from standup.mdp.rewards import root_orientation_tracking, root_xy_tracking, uprightness

N = 3
E = EventTermCfg


@pytest.fixture(scope="module")
def env():
    task = tasks.make_task("g1_hard")
    task.env.motion = "default"
    ev = task.env.events
    ev["start_frame"].params["start_frames"] = 1  # every world starts from frame 0: same phase
    ev["joint_noise"].params["std"] = 0.0
    ev["velocity_noise"].params["std"] = 0.0
    ev.update({
        "softness": E("floor_softness", {"timeconst_range": [0.02, 0.2]}),  # reset: redrawn, curriculum below
        "friction": E("floor_friction", {"friction_range": [0.4, 1.2]}, mode="startup"),
        "mass": E("body_mass_scale", {"scale_range": [0.8, 1.2]}, mode="startup"),
        "com": E("body_com_offset", {"offset_range": [-0.03, 0.03]}, mode="startup"),
        "gains": E("pd_gain_scale", {"kp_scale_range": [0.5, 1.5], "kd_scale_range": [0.5, 1.5]}, mode="startup"),
        "latency": E("action_latency", {"delay_range": [0, 2]}),
        "heading": E("random_root_yaw", {"offset_range": [-1.0, 1.0]}),
        "push": E("push_horizontal", {"speed_range": [2.0, 2.0], "phase_range": [0.0, 1.0]}, mode="interval",
                  interval_range_s=[100.0, 100.0]),  # fires only where a test runs the timer out
    })
    task.env.curriculum = {"softness": CurriculumTermCfg(
        "widen_range", {"term": "softness", "param": "timeconst_range", "start": [0.02, 0.05], "end": [0.1, 0.2]})}
    return StandUpEnv(task.env, num_envs=N, device="cpu")


def _distinct(x: torch.Tensor) -> bool:
    return len({tuple(np.atleast_1d(v).tolist()) for v in x.cpu().numpy()}) == x.shape[0]


def test_floor_params_follow_the_presets_and_go_beyond():
    dmin, width = R.floor_params_for_timeconst(torch.tensor([0.02, 0.1, 0.2]))
    torch.testing.assert_close(dmin, torch.tensor([0.9, 0.0, 0.0]))
    torch.testing.assert_close(width, torch.tensor([0.001, 0.02, 0.04375]))


def test_each_world_gets_its_own_model_in_range(env):
    e, m, f = env, env.mj_model, env.robot.floor_geom
    field = e.sim.model_field
    # floor: time constant in the curriculum's start range (progress 0), solimp tied to it
    tc, dmin, width = field("geom_solref")[:, f, 0], field("geom_solimp")[:, f, 0], field("geom_solimp")[:, f, 2]
    assert ((tc >= 0.02) & (tc <= 0.05)).all() and _distinct(tc)
    exp_dmin, exp_width = R.floor_params_for_timeconst(tc)
    torch.testing.assert_close(dmin, exp_dmin) and torch.testing.assert_close(width, exp_width)
    mu = field("geom_friction")[:, f, 0]
    assert ((mu >= 0.4) & (mu <= 1.2)).all() and _distinct(mu)
    others = [g for g in range(m.ngeom) if g != f]
    torch.testing.assert_close(field("geom_solimp")[:, others], torch.as_tensor(m.geom_solimp[others], dtype=torch.float32).expand(N, -1, -1))
    # masses and inertia: the same factor per body, in range, body 0 (world) untouched
    ratio = field("body_mass")[:, 1:] / torch.as_tensor(m.body_mass[1:], dtype=torch.float32)
    assert ((ratio >= 0.8 - 1e-6) & (ratio <= 1.2 + 1e-6)).all() and _distinct(ratio)
    torch.testing.assert_close(field("body_inertia")[:, 1:] / torch.as_tensor(m.body_inertia[1:], dtype=torch.float32),
                               ratio[..., None].expand(-1, -1, 3))
    # centres of mass: pelvis and torso shifted by <= 3 cm per axis, other bodies nominal
    ipos, nominal = field("body_ipos"), torch.as_tensor(m.body_ipos, dtype=torch.float32)
    moved = [e.robot.pelvis_body, mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "torso_link")]
    d = ipos[:, moved] - nominal[moved]
    assert (d.abs() <= 0.03 + 1e-6).all() and _distinct(d.reshape(N, -1))
    rest = [b for b in range(m.nbody) if b not in moved]
    torch.testing.assert_close(ipos[:, rest], nominal[rest].expand(N, -1, -1))
    # PD gains: kp written to gain and bias exactly opposite, kd scaled on its own
    gain, bias = field("actuator_gainprm"), field("actuator_biasprm")
    kp_s = gain[:, :, 0] / torch.as_tensor(m.actuator_gainprm[:, 0], dtype=torch.float32)
    kd_s = bias[:, :, 2] / torch.as_tensor(m.actuator_biasprm[:, 2], dtype=torch.float32)
    assert torch.equal(gain[:, :, 0], -bias[:, :, 1])
    assert ((kp_s >= 0.5 - 1e-6) & (kp_s <= 1.5 + 1e-6)).all() and ((kd_s >= 0.5 - 1e-6) & (kd_s <= 1.5 + 1e-6)).all()
    assert _distinct(kp_s) and not torch.allclose(kp_s, kd_s)


def test_the_physics_sees_the_per_world_gains_and_centres_of_mass(env):
    """Same state in every world: actuator force = kp_w (ctrl - q) - kd_w qdot, and the pelvis's centre of mass
    (xipos) sits at its world's body_ipos."""
    e, m = env, env.mj_model
    e.reset()
    ids = torch.arange(N)
    q, v = e.qpos[:1].repeat(N, 1), torch.zeros(N, m.nv)
    e.sim.set_state(ids, q, v, q[:, 7:] + 0.01)
    e.sim.forward()
    force = wp.to_torch(e.sim.data.actuator_force)
    kp, kd = e.sim.model_field("actuator_gainprm")[:, :, 0], -e.sim.model_field("actuator_biasprm")[:, :, 2]
    torch.testing.assert_close(force, kp * 0.01, rtol=1e-3, atol=1e-4)
    v[:, 6:] = 0.1
    e.sim.set_state(ids, q, v, q[:, 7:])
    e.sim.forward()
    torch.testing.assert_close(wp.to_torch(e.sim.data.actuator_force), -kd * 0.1, rtol=1e-3, atol=1e-4)
    p = e.robot.pelvis_body
    xipos = wp.to_torch(e.sim.data.xipos)[:, p]
    expected = e.sim.xpos[:, p] + torch.einsum("nij,nj->ni", e.sim.xmat[:, p], e.sim.model_field("body_ipos")[:, p])
    torch.testing.assert_close(xipos, expected, atol=1e-5, rtol=0)
    e.reset()


def test_latency_delays_the_whole_pd_target_by_k_steps(env):
    """A robot's command arrives late as a whole: world w's motors get q_cmd(t - k) = clip(q_ref(t - k) + scale *
    a_{t - k}), the reference of that step included (not q_ref(t) + scale * a_{t - k}); before k steps have
    passed they hold the reset pose."""
    e = env
    e.reset()
    e.action_delay.delay = torch.tensor([0, 1, 2])
    hold = e.sim.ctrl.clone()  # the reset pose the action term holds
    gen = torch.Generator().manual_seed(0)
    commands, refs = [], []
    for t in range(20):
        a = 0.5 * torch.rand(N, e.num_actions, generator=gen) - 0.25
        refs.append(e.ref_qpos[:, 7:].clone())
        commands.append((refs[-1] + e.cfg.action_scale * a).clamp(e.ctrl_low, e.ctrl_high))
        e.step(a)
        for w, k in enumerate((0, 1, 2)):
            expected = commands[t - k][w] if t >= k else hold[w]
            torch.testing.assert_close(e.sim.ctrl[w], expected, msg=f"world {w}, delay {k}, step {t}")
        assert torch.equal(e.actions, a)  # the observation's last action is the policy's own
    # (by then the reference moves by more than the tolerance per step, so a delayed residual on the
    # current reference would have failed above)
    assert float((refs[-1] - refs[-3]).abs().max()) > 1e-2
    e.reset()  # a reset refills the delay line with the reset pose: delay 2 holds it for two steps
    e.action_delay.delay = torch.tensor([0, 1, 2])  # (the reset drew new delays)
    hold = e.sim.ctrl.clone()
    e.step(torch.ones(N, e.num_actions) * 0.2)
    torch.testing.assert_close(e.sim.ctrl[1:], hold[1:])
    torch.testing.assert_close(e.sim.ctrl[0], (e.ref_qpos_at_action[0] + e.cfg.action_scale * 0.2).clamp(e.ctrl_low, e.ctrl_high))


def test_latency_range_is_checked(env):
    with pytest.raises(ValueError, match="max_delay"):
        R.action_latency(env, torch.ones(N, dtype=torch.bool), delay_range=(0, 3), max_delay=2)


def test_interval_push_changes_only_the_worlds_due(env):
    e = env
    e.reset()
    e.event_manager.time_left["push"] = torch.tensor([0.001, 50.0, 0.001])
    before = e.qvel.clone()
    e.event_manager.apply_interval(e.dt)
    dv = e.qvel - before
    torch.testing.assert_close(dv[:, :2].norm(dim=-1), torch.tensor([2.0, 0.0, 2.0]))
    assert torch.equal(dv[:, 2:], torch.zeros(N, e.mj_model.nv - 2))
    assert float(e.event_manager.time_left["push"][0]) == pytest.approx(100.0)
    e.reset()


@pytest.mark.parametrize("push", ["horizontal", "by_velocity"])
def test_push_is_limited_to_its_phase_window(env, push):
    e = env
    e.reset()
    all_worlds = torch.ones(N, dtype=torch.bool)
    e.reference.phase = torch.tensor([0.1, 0.5, 0.9])  # the reference command term owns the phase
    before = e.qvel.clone()
    if push == "horizontal":
        R.push_horizontal(e, all_worlds, speed_range=(1.0, 1.0), phase_range=(0.2, 0.8))
    else:
        push_by_velocity(e, all_worlds, velocity_range={"x": (1.0, 1.0)}, phase_range=(0.2, 0.8))
    torch.testing.assert_close((e.qvel - before)[:, :2].norm(dim=-1), torch.tensor([0.0, 1.0, 0.0]))
    e.reset()


def _cpu_forward(m, qpos, qvel):
    d = mujoco.MjData(m)
    d.qpos[:], d.qvel[:] = qpos, qvel
    mujoco.mj_forward(m, d)
    return d


def test_root_frame_turns_the_whole_robot_rigidly(env):
    """CPU MuJoCo: after RootFrame.apply every body position is turned about the pivot and shifted, every body's
    world angular velocity turned, joint angles and uprightness unchanged."""
    m = env.mj_model
    rng = np.random.default_rng(1)
    q0 = env.motion_qpos[40].numpy().astype(np.float64)
    v0 = rng.normal(0, 0.5, m.nv)
    n = 3
    fake = SimpleNamespace(num_envs=n, device=torch.device("cpu"))
    frame = R.RootFrame(fake, torch.tensor([0.3, -0.2]))
    frame.yaw, frame.offset = torch.tensor([0.0, 0.7, -2.5]), torch.tensor([[0.0, 0.0], [0.4, -0.1], [-1.0, 0.5]])
    qpos, qvel = frame.apply(torch.tensor(q0, dtype=torch.float32).repeat(n, 1), torch.tensor(v0, dtype=torch.float32).repeat(n, 1))
    ref = _cpu_forward(m, q0, v0)
    for w in range(n):
        d = _cpu_forward(m, qpos[w].double().numpy(), qvel[w].double().numpy())
        c, s = math.cos(float(frame.yaw[w])), math.sin(float(frame.yaw[w]))
        rz = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])
        pivot = np.array([0.3, -0.2, 0.0])
        expected = (ref.xpos[1:] - pivot) @ rz.T + pivot + np.array([*frame.offset[w].tolist(), 0.0])
        np.testing.assert_allclose(d.xpos[1:], expected, atol=2e-5)
        np.testing.assert_allclose(d.cvel[1:, :3], ref.cvel[1:, :3] @ rz.T, atol=2e-5)  # world angular velocity
        np.testing.assert_allclose(d.qpos[7:], q0[7:], atol=1e-6)
        np.testing.assert_allclose(d.xmat[1, 8], ref.xmat[1, 8], atol=1e-6)  # pelvis z axis . world z


def test_yaw_reset_turns_robot_and_reference_together(env):
    e = env
    e.reset()
    yaw = e.root_frame.yaw
    assert ((yaw >= -math.pi) & (yaw <= math.pi)).all() and _distinct(yaw)
    frame0 = e.motion_qpos[0]
    torch.testing.assert_close(e.qpos[:, 7:], frame0[7:].expand(N, -1))  # same joint angles
    torch.testing.assert_close(e.qpos[:, 2], frame0[2].expand(N))  # same height
    flat = SimpleNamespace(qpos=frame0.expand(N, -1))
    torch.testing.assert_close(uprightness(e), uprightness(flat))  # upright unchanged
    assert not torch.allclose(e.qpos[:, 3:7], frame0[3:7].expand(N, -1))  # the root really turned
    # the reference turned with it: an exactly tracking robot scores 1 on root position and orientation
    torch.testing.assert_close(e.ref_qpos[:, :7], e.qpos[:, :7])
    torch.testing.assert_close(root_xy_tracking(e), torch.ones(N))
    torch.testing.assert_close(root_orientation_tracking(e), torch.ones(N), atol=2e-3, rtol=0)
    e.step(torch.zeros(N, e.num_actions))  # later reference frames stay in the world's frame
    torch.testing.assert_close(e.ref_qpos[:, :2], e.root_frame.apply(e.motion_qpos[e.ref_index], e.motion_qvel[e.ref_index])[0][:, :2])
    e.reset()


def test_widen_range_curriculum_widens_what_the_next_reset_draws(env):
    e = env
    e.training_horizon = 100
    try:
        e.common_step_counter = 50
        e.reset()
        assert e.event_manager.get_term_cfg("softness").params["timeconst_range"] == pytest.approx([0.06, 0.125])
        assert e.curriculum_manager.state["softness"] == pytest.approx(0.065)
        tc = e.sim.model_field("geom_solref")[:, e.robot.floor_geom, 0]
        assert ((tc >= 0.06 - 1e-6) & (tc <= 0.125 + 1e-6)).all()
        e.common_step_counter = 100
        e.reset()
        assert e.event_manager.get_term_cfg("softness").params["timeconst_range"] == pytest.approx([0.1, 0.2])
    finally:
        e.common_step_counter, e.training_horizon = 0, 0
        e.reset()


def test_widen_range_reaches_the_full_range_at_until_and_holds_it():
    """until=0.5: half-way widened at a quarter of training, the full range from half-way on; a bad until is refused."""
    import dataclasses
    from types import SimpleNamespace

    from standup.managers.terms import EventTermCfg
    from standup.mdp.curriculum import widen_range

    cfgs = {"push": EventTermCfg("push_horizontal", {"speed_range": [0.0, 0.1]}, mode="interval")}
    mgr = SimpleNamespace(get_term_cfg=cfgs.__getitem__, set_term_cfg=cfgs.__setitem__)
    progress = {"p": 0.25}
    env = SimpleNamespace(event_manager=mgr, training_progress=lambda: progress["p"])
    kw = dict(term="push", param="speed_range", start=[0.0, 0.1], end=[0.0, 0.5])
    assert widen_range(env, **kw, until=0.5) == pytest.approx(0.3)
    assert cfgs["push"].params["speed_range"] == pytest.approx([0.0, 0.3])
    for p in (0.5, 0.8, 1.0):
        progress["p"] = p
        assert widen_range(env, **kw, until=0.5) == pytest.approx(0.5)
    progress["p"] = 0.25
    assert widen_range(env, **kw) == pytest.approx(0.2)  # until 1 (the default): linear over the whole run
    assert dataclasses.asdict(cfgs["push"])["mode"] == "interval"  # the rest of the term untouched
    with pytest.raises(ValueError, match="until=0.0"):
        widen_range(env, **kw, until=0.0)
