"""Export (ONNX + TorchScript + policy.json) and sim-to-sim on plain float64 CPU MuJoCo."""

import json
import subprocess
import sys
from pathlib import Path

import mujoco
import numpy as np
import pytest
import torch

ROOT = Path(__file__).resolve().parent.parent
SHIPPED = ROOT / "policies" / "g1_soft_default.pt"
STEPS_02S = 13  # policy steps covering the first 0.2 s (13 x 16 ms = 0.208 s)

onnx = pytest.importorskip("onnx")  # the [test] extra installs onnx and onnxruntime, so CI runs these


@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    from standup.deploy.export import export

    out = tmp_path_factory.mktemp("export")
    spec = export(SHIPPED, out)
    return out, spec


@pytest.fixture(scope="module")
def actor():
    from standup.deploy.export import load_actor
    from standup.jobs.play import build_task, checkpoint_and_config

    ckpt, cfg = checkpoint_and_config(str(SHIPPED))
    return load_actor(ckpt, build_task(cfg, {}).agent)


def recorded_observations(export_dir, floor="soft", steps=150):
    """Observations of a plain-MuJoCo rollout of the policy (lying, rising, the last actions)."""
    from standup.deploy import sim2sim as S
    from standup.sim import floor as F

    sim = S.load(export_dir, F.preset(floor))
    obs = [sim.reset()]
    for _ in range(steps):
        obs.append(sim.step(sim.policy(obs[-1])))
    return np.stack(obs).astype(np.float32)


def test_onnx_and_torchscript_equal_the_torch_actor_on_recorded_observations(exported, actor):
    from standup.deploy.export import actor_actions
    from standup.deploy.onnx_policy import OnnxPolicy

    out, _ = exported
    obs = recorded_observations(out)
    assert obs.shape == (151, 255) and np.ptp(obs[:, 2]) > 0.05  # the pelvis moved: varied observations
    ref = actor_actions(actor, torch.as_tensor(obs)).numpy()
    pol = OnnxPolicy(out / "policy.onnx")
    d_onnx = np.abs(np.stack([pol(o) for o in obs]) - ref).max()
    with torch.inference_mode():
        d_ts = (torch.jit.load(str(out / "policy.pt"))(torch.as_tensor(obs)) - torch.as_tensor(ref)).abs().max().item()
    assert d_onnx <= 1e-5 and d_ts <= 1e-5, (d_onnx, d_ts)  # measured: 1.2e-6 and 0
    assert np.abs(ref).max() > 0.1  # not a trivial comparison

    m = onnx.load(str(out / "policy.onnx"))  # one self-contained file, fixed input, the normaliser inside
    assert max(o.version for o in m.opset_import if o.domain in ("", "ai.onnx")) >= 17
    (inp,), (outp,) = m.graph.input, m.graph.output
    assert inp.name == "obs" and [d.dim_value for d in inp.type.tensor_type.shape.dim] == [1, 255]
    assert outp.name == "actions" and [d.dim_value for d in outp.type.tensor_type.shape.dim] == [1, 29]
    mean = actor.obs_normalizer.mean.numpy()
    assert any(np.allclose(onnx.numpy_helper.to_array(t).ravel(), mean) for t in m.graph.initializer)


def test_expected_export_outputs_the_expected_clipped_action_and_stands_in_plain_mujoco(exported, actor, tmp_path):
    """--expected: the networks output E[clip(mu + sigma eps)] with the checkpoint's std (play.py expected=true)."""
    from standup.deploy import sim2sim as S
    from standup.deploy.export import actor_actions, export
    from standup.deploy.onnx_policy import OnnxPolicy
    from standup.eval import metrics as M
    from standup.sim import floor as F
    from standup.torch_math import expected_clipped_gaussian

    spec = export(SHIPPED, tmp_path, expected=True)
    sigma = actor.distribution.std_param.detach()
    assert spec["network"]["expected_action"] == {"sigma": pytest.approx(sigma.tolist()), "clip": 1.0}
    assert spec["network"]["output_meaning"].startswith("the expected clipped action")
    obs = torch.as_tensor(recorded_observations(exported[0]))
    mean = actor_actions(actor, obs)
    ref = expected_clipped_gaussian(mean, sigma).numpy()
    pol = OnnxPolicy(tmp_path / "policy.onnx")
    with torch.inference_mode():
        d_ts = (torch.jit.load(str(tmp_path / "policy.pt"))(obs).numpy() - ref).__abs__().max()
    d_onnx = np.abs(np.stack([pol(o) for o in obs.numpy()]) - ref).max()
    assert d_onnx <= 1e-5 and d_ts <= 1e-5, (d_onnx, d_ts)
    assert np.abs(ref - mean.clamp(-1, 1).numpy()).max() > 0.1 and np.abs(ref).max() <= 1.0  # pulled inside the clip
    k = M.compute_metrics(S.rollout(S.load(tmp_path, F.preset("soft"))))["metrics"]
    assert k["final_pelvis_height_m"] >= 0.75 and k["final_uprightness"] >= 0.95, k


def test_policy_json_has_what_a_runtime_needs(exported):
    from standup.deploy.spec import load_spec, sha256
    from standup.motion import resolve_motion_path
    from standup.sim import floor as F, scene

    out, _ = exported
    spec = load_spec(out)  # checks that the blocks tile the observation
    m = scene.build_model(F.soft())
    idx = scene.RobotIndex.from_model(m)
    blocks = spec["observation"]["blocks"]
    assert sum(b["size"] for b in blocks) == spec["observation"]["size"] == 255 == spec["network"]["input_shape"][1]
    assert [b["name"] for b in blocks] == ["qpos", "qvel", "ref_qpos", "ref_qvel", "joint_pos_error", "joint_vel_error",
                                           "stand_pose_error", "phase", "last_action"]
    assert [(b["start"], b["stop"]) for b in blocks][-2:] == [(225, 226), (226, 255)]
    assert all(b["units"] and b["sensors"] for b in blocks)
    assert spec["robot"]["joint_names"] == list(idx.joint_names) and len(idx.joint_names) == 29
    assert spec["robot"]["joint_names"][0] == "left_hip_pitch_joint"
    act, pd, tim = spec["action"], spec["pd"], spec["timing"]
    assert act["scale"] == 0.25 and act["clip"] == [-1.0, 1.0] and "q_ref + scale" in act["rule"]
    np.testing.assert_allclose(act["q_low"], m.actuator_ctrlrange[:, 0])
    np.testing.assert_allclose(act["q_high"], m.actuator_ctrlrange[:, 1])
    kp = dict(zip(spec["robot"]["joint_names"], pd["kp"]))
    kd = dict(zip(spec["robot"]["joint_names"], pd["kd"]))
    assert (kp["left_hip_pitch_joint"], kd["left_hip_pitch_joint"]) == (150.0, 4.0)  # README: hips 150/4
    assert (kp["left_knee_joint"], kd["left_knee_joint"]) == (200.0, 6.0)
    assert (kp["left_ankle_pitch_joint"], kd["left_ankle_pitch_joint"]) == (200.0, 2.0)
    assert all(t > 0 for t in pd["torque_limit"])
    assert (tim["physics_dt_s"], tim["frame_skip"]) == (0.002, 8) and tim["control_dt_s"] == pytest.approx(0.016)
    ref = spec["reference"]
    assert ref["file"] == "default_standup.csv" and ref["sha256"] == sha256(resolve_motion_path("default"))
    assert (ref["frames"], ref["fps"]) == (937, 120.0)
    assert spec["task"]["name"] == "g1_soft" and spec["task"]["floor"]["name"] == "soft"
    assert spec["task"]["floor"]["solref"] == [0.1, 1.0]
    assert spec["source"]["iteration"] == 99 and spec["checked"]["onnx_max_abs_diff"] <= 1e-5


def test_shipped_exports_are_those_of_the_shipped_checkpoints():
    from standup.deploy.spec import load_spec, sha256

    for name in ("g1_hard_default", "g1_soft_default"):
        spec = load_spec(ROOT / "policies" / "exported" / name)
        assert spec["source"]["checkpoint_sha256"] == sha256(ROOT / "policies" / f"{name}.pt"), name
        assert spec["task"]["name"] == name.removesuffix("_default")


@pytest.mark.parametrize("floor", ["soft", "hard"])
def test_shipped_policy_stands_in_plain_mujoco(floor):
    from standup.deploy import sim2sim as S
    from standup.eval import metrics as M
    from standup.sim import floor as F

    sim = S.load(ROOT / "policies" / "exported" / "g1_soft_default", F.preset(floor))
    assert isinstance(sim.data, mujoco.MjData) and sim.data.qpos.dtype == np.float64
    r = S.rollout(sim)
    k = M.compute_metrics(r)["metrics"]
    assert r.num_steps == sim.max_steps + 1 == 614
    assert k["final_pelvis_height_m"] >= 0.75 and k["final_uprightness"] >= 0.95, k  # measured 0.770/0.998 soft, 0.783/1.000 hard


@pytest.mark.parametrize("floor", ["soft", "hard"])
def test_plain_mujoco_agrees_with_the_warp_env_over_the_first_0_2_s(floor, actor):
    """Same policy, reset (frame 0, no noise) and control rule: the float32 Warp env and float64 MuJoCo."""
    from standup.deploy import sim2sim as S
    from standup.deploy.export import actor_actions
    from standup.envs.standup_env import StandUpEnv
    from standup.jobs.play import build_task, checkpoint_and_config, set_reset_noise
    from standup.sim import floor as F

    _, cfg = checkpoint_and_config(str(SHIPPED))
    task = build_task(cfg, {"floor": floor})
    set_reset_noise(task, 0.0, 0.0, 1)
    env = StandUpEnv(task.env, num_envs=1, device="cpu")
    env.auto_reset = False
    sim = S.load(ROOT / "policies" / "exported" / "g1_soft_default", F.preset(floor))
    obs_w, obs_m = env.reset()["policy"], sim.reset()
    assert np.abs(obs_w[0].numpy() - obs_m).max() < 1e-6
    dq, dv = [], []
    for _ in range(STEPS_02S):
        a_w = actor_actions(actor, obs_w)
        obs_w = env.step(a_w)[0]["policy"]
        obs_m = sim.step(sim.policy(obs_m))
        dq.append(np.abs(env.qpos[0].numpy() - sim.data.qpos).max())
        dv.append(np.abs(env.qvel[0].numpy() - sim.data.qvel).max())
    assert env.ref_index[0].item() == sim.ref_index == 25  # the same reference frame
    assert np.abs(sim.data.qpos - sim.motion.qpos[0]).max() > 0.2  # it moved
    # measured (CPU): hard max |dqpos| 1.1e-6, |dqvel| 5.7e-5; soft 3.2e-4, 1.4e-2 (a contact between the
    # float32 and float64 steps comes and goes at ~0.16 s on the compliant floor)
    assert max(dq) < 2e-3 and max(dv) < 0.1, (max(dq), max(dv))
    assert abs(env.qpos[0, 2].item() - sim.data.qpos[2]) < 1e-3


def test_sim2sim_latency_is_the_env_latency_term(actor):
    """--latency 2: plain MuJoCo delays the whole PD target as the Warp env's action_latency term does (the reset
    pose for the first 2 steps, then q_cmd(t - 2)); without it the two runs part."""
    from standup.deploy import sim2sim as S
    from standup.deploy.export import actor_actions
    from standup.envs.standup_env import StandUpEnv
    from standup.jobs.play import build_task, checkpoint_and_config, set_reset_noise
    from standup.managers.terms import EventTermCfg
    from standup.sim import floor as F

    _, cfg = checkpoint_and_config(str(SHIPPED))
    task = build_task(cfg, {"floor": "hard"})
    set_reset_noise(task, 0.0, 0.0, 1)
    task.env.events["latency"] = EventTermCfg("action_latency", {"delay_range": [2, 2], "max_delay": 2})
    env = StandUpEnv(task.env, num_envs=1, device="cpu")
    env.auto_reset = False
    export_dir = ROOT / "policies" / "exported" / "g1_soft_default"
    sims = {k: S.load(export_dir, F.preset("hard"), latency=k) for k in (0, 2)}
    obs_w = env.reset()["policy"]
    obs = {k: sim.reset() for k, sim in sims.items()}
    hold = sims[2].data.ctrl.copy()
    ctrl_w, ctrl_m = [], []
    for _ in range(STEPS_02S):
        obs_w = env.step(actor_actions(actor, obs_w))[0]["policy"]
        for k, sim in sims.items():
            obs[k] = sim.step(sim.policy(obs[k]))
        ctrl_w.append(env.sim.ctrl[0].numpy().copy())
        ctrl_m.append(sims[2].data.ctrl.copy())
    np.testing.assert_allclose(ctrl_m[0], hold)
    np.testing.assert_allclose(ctrl_m[1], hold)
    assert np.abs(ctrl_m[2] - hold).max() > 1e-3  # the first policy target arrives at step 3
    assert np.abs(np.array(ctrl_w) - np.array(ctrl_m)).max() < 1e-3, np.abs(np.array(ctrl_w) - np.array(ctrl_m)).max()
    assert np.abs(env.qpos[0].numpy() - sims[2].data.qpos).max() < 2e-3, np.abs(env.qpos[0].numpy() - sims[2].data.qpos).max()
    assert np.abs(sims[0].data.qpos - sims[2].data.qpos).max() > 1e-2  # the delay matters
    with pytest.raises(ValueError, match="latency must be >= 0"):
        S.load(export_dir, F.preset("hard"), latency=-1)


def test_g1_robust_exports_its_actor_and_runs_in_plain_mujoco(tmp_path):
    """A 1-iteration g1_robust checkpoint (proprioceptive actor, 155 inputs; privileged critic, 259): the export
    is the actor's (its normaliser, its MLP), the layout tiles 155 with the IMU/encoder blocks and their training
    noise, and sim2sim's first observation is the Warp env's (no noise, no randomisation, frame 0)."""
    from standup.deploy import sim2sim as S
    from standup.deploy.export import actor_actions, export, load_actor
    from standup.envs.standup_env import StandUpEnv
    from standup.jobs.play import build_task, checkpoint_and_config, set_reset_noise
    from standup.tasks.mdp_tables import PROPRIO_NOISE

    run = tmp_path / "run"
    run_tool(str(ROOT / "tools" / "train.py"), "task=g1_robust", "device=cpu", "agent.num_envs=2",
             "agent.max_iterations=1", "agent.num_steps_per_env=4", "logger=jsonl", f"checkpoint_dir={run}")
    saved = torch.load(run / "model_0.pt", weights_only=True)
    assert saved["critic_state_dict"]["obs_normalizer._mean"].shape[-1] == 259
    spec = export(run, tmp_path / "exp")
    obs = spec["observation"]
    assert obs["size"] == sum(b["size"] for b in obs["blocks"]) == 155 == spec["network"]["input_shape"][1]
    assert [b["term"] for b in obs["blocks"]][:4] == ["projected_gravity", "base_ang_vel", "joint_pos", "joint_vel"]
    assert {b["name"]: b["noise_std"] for b in obs["blocks"] if b["noise_std"]} == PROPRIO_NOISE
    assert "IMU" in obs["blocks"][0]["sensors"] and "gyro" in obs["blocks"][1]["sensors"]
    assert spec["task"]["name"] == "g1_robust" and spec["checked"]["onnx_max_abs_diff"] <= 1e-5

    ckpt, cfg = checkpoint_and_config(str(run))
    task = build_task(cfg, {})
    actor = load_actor(ckpt, task.agent)
    torch.testing.assert_close(actor.obs_normalizer.mean, saved["actor_state_dict"]["obs_normalizer._mean"][0])
    sim = S.load(tmp_path / "exp")
    recorded = [sim.reset()]
    for _ in range(5):
        recorded.append(sim.step(sim.policy(recorded[-1])))
    recorded = np.stack(recorded).astype(np.float32)
    ref = actor_actions(actor, torch.as_tensor(recorded)).numpy()
    d_onnx = np.abs(np.stack([sim.policy(o) for o in recorded]) - ref).max()
    assert d_onnx <= 1e-5 and np.abs(ref).max() > 0.01, d_onnx  # measured 1.2e-7

    set_reset_noise(task, 0.0, 0.0, 1)  # the evaluation reset; no randomisation, no sensor noise
    task.env.events = {k: v for k, v in task.env.events.items() if k in ("start_frame", "joint_noise", "velocity_noise")}
    task.env.observations["policy"].noise = {}
    env = StandUpEnv(task.env, num_envs=1, device="cpu")
    d_first = np.abs(env.reset()["policy"][0].numpy() - recorded[0]).max()
    assert d_first <= 1e-5, d_first  # measured 4.6e-8


def test_a_history_policy_stacks_the_same_steps_in_plain_mujoco_as_in_the_warp_env():
    """env.observations.policy.history=3 (g1_robust's actor): the Warp env and sim2sim (policy.json's "history")
    feed the same stacked input at the reset (the first step in every slot) and after each step (newest first);
    a layout whose size is not a whole number of stacked steps is refused."""
    from standup.deploy import observation as O
    from standup.deploy import sim2sim as S
    from standup.deploy.spec import load_spec
    from standup.envs.standup_env import StandUpEnv
    from standup.jobs.play import build_task, checkpoint_and_config, set_reset_noise
    from standup.sim import floor as F

    _, cfg = checkpoint_and_config(str(ROOT / "policies" / "g1_robust_default.pt"))
    task = build_task(cfg, {"floor": "hard"})
    set_reset_noise(task, 0.0, 0.0, 1)
    task.env.events = {k: v for k, v in task.env.events.items() if k in ("start_frame", "joint_noise", "velocity_noise")}
    group = task.env.observations["policy"]
    group.noise, group.history = {}, 3
    env = StandUpEnv(task.env, num_envs=1, device="cpu")
    env.auto_reset = False
    spec = load_spec(ROOT / "policies" / "exported" / "g1_robust_default")
    n = spec["observation"]["size"]
    spec["observation"].update(size=3 * n, history=3)
    O.check_layout(spec["observation"]["blocks"], 3 * n, 3)
    sim = S.Sim2Sim(spec, F.preset("hard"), policy=None)
    obs_w, obs_m = env.reset()["policy"][0].numpy(), sim.reset()
    assert obs_m.shape == (3 * n,) and np.array_equal(obs_m[:n], obs_m[2 * n:])
    assert np.abs(obs_w - obs_m).max() < 1e-5
    actions = np.random.default_rng(0).uniform(-0.5, 0.5, (3, 29))
    for a in actions:
        obs_w = env.step(torch.as_tensor(a, dtype=torch.float32)[None])[0]["policy"][0].numpy()
        prev_m, obs_m = obs_m, sim.step(a)
        np.testing.assert_array_equal(obs_m[n:], prev_m[:2 * n])  # the older steps move down one slot
        assert np.abs(obs_w - obs_m).max() < 1e-3, np.abs(obs_w - obs_m).max()
    assert np.abs(obs_m[:n] - obs_m[n:2 * n]).max() > 1e-3  # the steps differ
    with pytest.raises(ValueError, match="not a whole number of 2 stacked steps"):
        O.check_layout(spec["observation"]["blocks"], 3 * n, 2)
    with pytest.raises(ValueError, match="add up to"):
        O.check_layout(spec["observation"]["blocks"], 2 * n, 1)


def run_tool(*args, cwd=ROOT):
    p = subprocess.run([sys.executable, *args], cwd=cwd, capture_output=True, text=True, timeout=600, check=False)
    assert p.returncode == 0, p.stdout[-3000:] + p.stderr[-3000:]
    return p.stdout


def test_export_and_sim2sim_tools_headless_without_torch(tmp_path):
    out = tmp_path / "exp"
    run_tool(str(ROOT / "tools" / "export.py"), str(ROOT / "policies" / "g1_hard_default.pt"), "--out", str(out))
    assert {p.name for p in out.iterdir()} == {"policy.onnx", "policy.pt", "policy.json"}
    assert json.loads((out / "policy.json").read_text())["task"]["name"] == "g1_hard"
    res = tmp_path / "s2s"
    # sim2sim imports neither torch nor warp (a robot-side machine needs numpy, mujoco, onnxruntime)
    code = ("import sys; sys.modules['torch'] = sys.modules['warp'] = None; sys.path.insert(0, sys.argv[1]); "
            "from standup.cli.sim2sim import main; main(sys.argv[2:])")
    stdout = run_tool("-c", code, str(ROOT), str(out), "--floor", "soft", "--steps", "40", "--out", str(res),
                      "--no-video", "--snapshots", "0")
    assert "floor=soft" in stdout
    m = json.loads((res / "metrics.json").read_text())
    assert m["floor"]["name"] == "soft" and m["num_worlds"] == 1 and m["label"] == "g1_hard@soft+sim2sim"
    assert {"height_uprightness.png", "contacts.png", "tracking_error.png", "rollout.npz"} <= {p.name for p in res.iterdir()}
    assert np.load(res / "rollout.npz")["qpos"].shape == (41, 1, 36)
    custom = run_tool(str(ROOT / "tools" / "sim2sim.py"), str(out), "--solref", "0.05", "1", "--steps", "2",
                      "--out", str(tmp_path / "c"), "--no-video", "--snapshots", "0", "--no-plots")
    assert "floor=custom" in custom
    assert json.loads((tmp_path / "c" / "metrics.json").read_text())["floor"]["solref"] == [0.05, 1.0]


def test_sim2sim_names_a_wrong_motion_and_a_checkpoint(tmp_path, exported):
    out, spec = exported
    bad = dict(spec, reference=dict(spec["reference"], sha256="0" * 64))
    (tmp_path / "policy.json").write_text(json.dumps(bad))
    (tmp_path / "policy.onnx").write_bytes((out / "policy.onnx").read_bytes())
    p = subprocess.run([sys.executable, str(ROOT / "tools" / "sim2sim.py"), str(tmp_path)], capture_output=True,
                       text=True, timeout=120)
    assert p.returncode != 0 and "not the motion this policy was trained on" in p.stderr
    p = subprocess.run([sys.executable, str(ROOT / "tools" / "sim2sim.py"), str(SHIPPED)], capture_output=True,
                       text=True, timeout=120)
    assert p.returncode != 0 and "export it first" in p.stderr


def test_ship_policy_exports(tmp_path):
    run = tmp_path / "run"
    run.mkdir()
    (run / "model_99.pt").write_bytes(SHIPPED.read_bytes())
    (run / "config.yaml").write_bytes(SHIPPED.with_suffix(".yaml").read_bytes())
    run_tool(str(ROOT / "tools" / "ship_policy.py"), str(run), "mine", "--dest", str(tmp_path / "p"))
    assert {p.name for p in (tmp_path / "p" / "exported" / "mine").iterdir()} == {"policy.onnx", "policy.pt", "policy.json"}


def test_sim2sim_viewer_plays_the_policy_at_real_time_and_restarts_each_episode(monkeypatch):
    """``standup-sim2sim --viewer`` without a display: a stand-in for ``mujoco.viewer.launch_passive``
    records what the loop does with the real plain-MuJoCo sim. It must show the sim's own model and data,
    sync once per policy step, advance the physics by one control period (frame_skip x timestep) a step,
    start again from the reference's frame 0 after ``--steps`` steps, sleep what is left of each period
    (real time), and return as soon as the window is closed."""
    import mujoco.viewer

    from standup.cli import sim2sim as cli
    from standup.deploy import sim2sim as S

    sim = S.load(ROOT / "policies" / "exported" / "g1_soft_default")
    q0 = sim.reset().copy()
    log = {"times": [], "resets": 0, "sleeps": []}
    real_reset = sim.reset

    def counting_reset():
        log["resets"] += 1
        return real_reset()

    monkeypatch.setattr(sim, "reset", counting_reset)

    class FakeViewer:
        def __init__(self, model, data):
            assert model is sim.model and data is sim.data  # the viewer shows the sim being stepped
            self.syncs, self.closed_after = 0, 7  # closed after two episodes of 3 steps and 1 step of a third

        def __enter__(self):
            return self

        def __exit__(self, *exc):
            return False

        def is_running(self):
            return self.syncs < self.closed_after

        def lock(self):
            import contextlib
            return contextlib.nullcontext()

        def sync(self):
            self.syncs += 1
            log["times"].append(float(sim.data.time))

    monkeypatch.setattr(mujoco.viewer, "launch_passive", FakeViewer)
    monkeypatch.setattr(cli.time, "sleep", lambda s: log["sleeps"].append(s))
    clock = iter(np.arange(1000) * 0.003)  # each perf_counter() call 3 ms later: a step (t0 -> after sync) took 3 ms
    monkeypatch.setattr(cli.time, "perf_counter", lambda: next(clock))
    cli.view(sim, steps=3)

    assert log["resets"] == 3  # each episode starts again (third one closed during its first step)
    assert len(log["times"]) == 7 and len(log["sleeps"]) == 6  # no sleep after the step where it closed
    dt = sim.frame_skip * sim.model.opt.timestep
    assert np.allclose(log["times"], [dt, 2 * dt, 3 * dt, dt, 2 * dt, 3 * dt, dt])  # time restarts with the reset
    assert sim.dt == pytest.approx(dt) and np.allclose(log["sleeps"], dt - 0.003)  # the rest of each period
    assert np.allclose(real_reset(), q0)  # each restart is the same state (frame 0, no noise)


def test_visual_only_geoms_travel_to_policy_json_and_sim2sim(tmp_path):
    """A policy trained with env.robot.visual_only: the export records the geoms and plain MuJoCo builds the
    same scene (those geoms touch nothing); a policy without them writes no such key (shipped exports unchanged)."""
    from standup.deploy import sim2sim as S
    from standup.deploy.export import export

    hands = ["left_hand_collision", "right_hand_collision"]
    spec = export(SHIPPED, tmp_path / "nohand", overrides={"env.robot.visual_only": hands})
    assert spec["robot"]["visual_only"] == hands
    m = S.load(tmp_path / "nohand").model
    assert [int(m.geom_contype[m.geom(n).id]) for n in hands] == [0, 0]
    assert int(m.geom_contype[m.geom("left_wrist_collision").id]) == 1
    shipped = json.loads((ROOT / "policies" / "exported" / "g1_soft_default" / "policy.json").read_text())
    assert "visual_only" not in shipped["robot"]
    assert int(S.load(ROOT / "policies" / "exported" / "g1_soft_default").model.geom_contype[m.geom(hands[0]).id]) == 1
