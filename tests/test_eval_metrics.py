"""Evaluation: Recorder/Rollout, the paper's metrics on hand-built rollouts, plots, compare table."""

import json
import math

import mujoco
import numpy as np
import pytest
import torch

from standup.eval import compare as C
from standup.eval import metrics as M
from standup.eval import plots
from standup.eval.record import (Recorder, Rollout, contact_stats_from_mjdata, contact_stats_from_warp,
                                 frame_from_mjdata, frame_from_warp, uprightness_from_quat)
from standup.sim import floor, scene

DT = 0.02
NAMES = np.array([f"j{i}_joint" for i in range(29)])
LIMIT = np.full(29, 100.0)


def make_rollout(T=101, N=1, **over) -> Rollout:
    """A rollout whose every array is zero / identity unless overridden."""
    qpos = np.zeros((T, N, 36))
    qpos[..., 3] = 1.0  # upright identity quaternion
    base = dict(
        t=np.arange(T) * DT, qpos=qpos, qvel=np.zeros((T, N, 35)), ref_qpos=qpos.copy(), ctrl=np.zeros((T, N, 29)),
        torque=np.zeros((T, N, 29)), pelvis_height=np.zeros((T, N)), uprightness=np.ones((T, N)),
        foot_pos=np.full((T, N, 2, 3), 0.5), foot_vel=np.zeros((T, N, 2, 3)), max_penetration=np.zeros((T, N)),
        contact_count=np.zeros((T, N), int), terminated=np.zeros((T, N), bool), phase=np.ones((T, N)),
        dt=DT, stand_height=0.794, motion_duration=float("nan"), joint_names=NAMES, torque_limit=LIMIT,
    )
    base.update(over)
    return Rollout(**base)


def ramp_height(T=101, top=0.8):
    return np.linspace(0.1, top, T)[:, None]


# -- task metrics ----------------------------------------------------------------------------------
def test_height_and_uprightness_final_and_max():
    h = np.concatenate([np.linspace(0.1, 0.8, 80), np.full(21, 0.75)])[:, None]
    up = np.concatenate([np.linspace(0.2, 1.0, 80), np.full(21, 0.9)])[:, None]
    pw = M.per_world_metrics(make_rollout(pelvis_height=h, uprightness=up))
    assert pw["final_pelvis_height_m"][0] == pytest.approx(0.75)
    assert pw["max_pelvis_height_m"][0] == pytest.approx(0.8)
    assert pw["final_uprightness"][0] == pytest.approx(0.9)
    assert pw["max_uprightness"][0] == pytest.approx(1.0)


def test_steps_after_termination_are_ignored():
    h = ramp_height()
    h[60:] = 5.0  # an auto-reset episode after the failure at step 50 would write garbage here
    term = np.zeros((101, 1), bool)
    term[50] = True
    pw = M.per_world_metrics(make_rollout(pelvis_height=h, terminated=term))
    assert pw["final_pelvis_height_m"][0] == pytest.approx(h[50, 0])
    assert pw["max_pelvis_height_m"][0] == pytest.approx(h[50, 0])
    assert not pw["completed"][0] and not pw["success"][0]
    assert M.valid_mask(term)[:51].all() and not M.valid_mask(term)[51:].any()


def test_rms_joint_error_known_value():
    ref = make_rollout().qpos.copy()
    q = ref.copy()
    q[..., 7:7 + 10] += 0.3  # 10 of 29 joints off by 0.3 rad at every step
    r = make_rollout(qpos=q, ref_qpos=ref)
    pooled, per_world = M.rms_joint_error(r)
    assert pooled == pytest.approx(math.sqrt(10 / 29 * 0.09))
    assert per_world[0] == pytest.approx(pooled)
    assert M.rms_error_per_joint(r, 0)[:10] == pytest.approx(np.full(10, 0.3))
    assert M.rms_error_per_step(r)[:, 0] == pytest.approx(np.full(101, pooled))


def test_rms_pooled_over_worlds():
    ref = make_rollout(N=2).qpos.copy()
    q = ref.copy()
    q[:, 0, 7:] += 0.1
    q[:, 1, 7:] += 0.3
    pooled, per_world = M.rms_joint_error(make_rollout(N=2, qpos=q, ref_qpos=ref))
    assert per_world == pytest.approx([0.1, 0.3])
    assert pooled == pytest.approx(math.sqrt((0.01 + 0.09) / 2))


def test_reaching_the_end_needs_phase_end_and_full_duration():
    assert M.reached_end(make_rollout(motion_duration=0.0, stand_interval=2.0))[0]  # t[-1] = 2.0 s
    assert not M.reached_end(make_rollout(motion_duration=0.5, stand_interval=2.0))[0]
    assert not M.reached_end(make_rollout(phase=np.full((101, 1), 0.9)))[0]
    assert M.reached_end(make_rollout(phase=np.full((101, 1), np.nan)))[0]  # phase not recorded


def test_completion_means_standing_at_the_end_of_the_reference():
    """A world that lies on the floor to the end reached the end but did not complete the motion."""
    h = np.stack([ramp_height(top=0.8)[:, 0], np.full(101, 0.07), ramp_height(top=0.8)[:, 0]], axis=1)
    term = np.zeros((101, 3), bool)
    term[90, 2] = True  # stood, then a failure termination before the end
    m = M.compute_metrics(make_rollout(N=3, pelvis_height=h, terminated=term))
    pw = m["per_world"]
    assert pw["reached_end"] == [True, True, False]
    assert pw["completed"] == [True, False, False]
    assert m["metrics"]["reached_end_rate"] == pytest.approx(2 / 3)
    assert m["metrics"]["completion_rate"] == pytest.approx(1 / 3)
    assert "stood" in m["summary"]["definitions"]["completion_rate"]


def test_time_to_stand_waits_for_the_last_rise():
    h = np.full((101, 1), 0.2)
    h[20:30] = 0.75  # stands briefly ...
    h[30:40] = 0.4  # ... drops below 0.5 ...
    h[40:] = 0.72  # ... stands for good at step 40
    assert M.time_to_stand(np.arange(101) * DT, h, np.ones_like(h, bool))[0] == pytest.approx(40 * DT)
    never = M.time_to_stand(np.arange(101) * DT, np.full((101, 1), 0.6), np.ones((101, 1), bool))
    assert np.isnan(never[0])


def test_foot_slip_after_standing_only_low_feet():
    T = 101
    h = np.where(np.arange(T) >= 50, 0.78, 0.3)[:, None]
    pos = np.zeros((T, 1, 2, 3))
    pos[..., 2] = 0.04
    pos[:, :, 1, 2] = 0.2  # right foot in the air: ignored
    vel = np.zeros((T, 1, 2, 3))
    vel[:, :, :, 0], vel[:, :, :, 1] = 0.3, 0.4  # 0.5 m/s horizontal
    vel[:50, :, 0, 0] = 9.0  # slipping before standing: ignored
    vel[:, :, :, 2] = 7.0  # vertical speed: ignored
    pw = M.per_world_metrics(make_rollout(pelvis_height=h, foot_pos=pos, foot_vel=vel))
    assert pw["time_to_stand_s"][0] == pytest.approx(50 * DT)
    assert pw["foot_slip_mps"][0] == pytest.approx(0.5)


def test_energy_and_peak_torque():
    T = 101
    tau = np.full((T, 1, 29), 2.0)
    qvel = np.zeros((T, 1, 35))
    qvel[..., 6:] = -3.0
    tau[40, 0, 5] = -90.0  # 0.9 of the 100 N m limit on joint 5
    r = make_rollout(torque=tau, qvel=qvel)
    expected = (2.0 * 3.0 * 29 * T + (90.0 - 2.0) * 3.0) * DT
    pw = M.per_world_metrics(r)
    assert pw["energy_J"][0] == pytest.approx(expected)
    assert pw["peak_torque_ratio"][0] == pytest.approx(0.9)
    assert pw["peak_torque_joint"][0] == 5
    assert M.compute_metrics(r)["metrics"]["peak_torque_joint"] == "j5_joint"


def test_max_penetration_and_contact_counts():
    pen = np.zeros((101, 1))
    pen[33] = 0.0394
    cnt = np.zeros((101, 1), int)
    cnt[:50], cnt[50:] = 12, 4
    pw = M.per_world_metrics(make_rollout(max_penetration=pen, contact_count=cnt))
    assert pw["max_penetration_mm"][0] == pytest.approx(39.4)
    assert pw["max_penetration_time_s"][0] == pytest.approx(33 * DT)
    assert pw["contact_count_max"][0] == 12
    assert pw["contact_count_mean"][0] == pytest.approx((12 * 50 + 4 * 51) / 101)


def test_success_criterion_thresholds():
    c = M.SuccessCriteria(height_frac=0.9, min_uprightness=0.95)
    ok = M.success([True, True, True, False], [0.80, 0.70, 0.80, 0.80], [0.99, 0.99, 0.90, 0.99], 0.794, c)
    assert ok.tolist() == [True, False, False, False]
    assert M.success([True], [0.7146], [0.95], 0.794, c)[0]  # exactly at both thresholds (0.9 * 0.794)


# -- statistics -----------------------------------------------------------------------------------
def test_wilson_interval_known_values():
    lo, hi = M.wilson_interval(8, 10)
    assert (lo, hi) == pytest.approx((0.4902, 0.9433), abs=1e-4)
    assert lo <= 0.8 <= hi
    assert M.wilson_interval(0, 10)[0] == 0.0 and M.wilson_interval(10, 10)[1] == pytest.approx(1.0)
    assert M.wilson_interval(0, 10)[1] == pytest.approx(0.2775, abs=1e-4)
    for k in range(0, 21):
        lo, hi = M.wilson_interval(k, 20)
        assert 0 <= lo <= k / 20 <= hi <= 1
    for n in (1, 7, 1000, 4096, 10**6):  # exact ends: rounding left 2e-19 at 0 of 1000, a negative error bar
        assert M.wilson_interval(0, n)[0] == 0.0 and M.wilson_interval(n, n)[1] == 1.0


def test_distribution_percentiles():
    d = M.distribution(np.arange(101.0))
    assert (d["mean"], d["p5"], d["p50"], d["p95"]) == pytest.approx((50, 5, 50, 95))
    assert M.distribution([np.nan])["mean"] is None


def test_compute_metrics_statistical_summary_and_json(tmp_path):
    N, T = 10, 101
    h = np.repeat(ramp_height(T), N, axis=1)
    h[:, 8:] *= 0.5  # two worlds end at 0.4 m: failures
    r = make_rollout(T=T, N=N, pelvis_height=h, uprightness=np.full((T, N), 0.97))
    m = M.compute_metrics(r)
    s = m["summary"]
    assert s["successes"] == 8 and s["success_rate"] == pytest.approx(0.8)
    assert s["success_ci95"] == pytest.approx([0.4902, 0.9433], abs=1e-4)
    assert s["final_pelvis_height_m"]["mean"] == pytest.approx(0.8 * 0.8 + 0.2 * 0.4)
    agg = m["metrics"]
    assert agg["max_pelvis_height_m"] >= agg["final_pelvis_height_m"]
    assert 0 <= agg["final_uprightness"] <= agg["max_uprightness"] <= 1
    assert agg["rms_joint_error_rad"] >= 0
    assert math.isnan(agg["foot_slip_mps"])  # feet never low in this rollout
    path = M.write_metrics_json(m, tmp_path)
    text = path.read_text()
    assert "NaN" not in text
    loaded = json.loads(text)
    assert loaded["metrics"]["success_rate"] == pytest.approx(0.8)
    assert loaded["motion_duration_s"] is None and loaded["metrics"]["foot_slip_mps"] is None  # NaN -> null
    assert len(loaded["per_world"]["final_pelvis_height_m"]) == N


# -- recorder -------------------------------------------------------------------------------------
def test_recorder_derives_height_uprightness_and_roundtrips(tmp_path):
    m = scene.build_model(floor.soft())
    idx = scene.RobotIndex.from_model(m)
    rec = Recorder(2, DT, 0.794, idx, floor=floor.soft(), num_ref_frames=120, motion_duration=1.0, label="unit")
    for k in range(3):
        q = np.tile(idx.stand_qpos, (2, 1))
        q[1, 2] = 0.1 * k
        rec.add(qpos=torch.tensor(q), qvel=np.zeros((2, 35)), ctrl=np.zeros((2, 29)), torque=np.zeros((2, 29)),
                foot_pos=np.zeros((2, 2, 3)), foot_vel=np.zeros((2, 2, 3)), max_penetration=np.zeros(2),
                contact_count=np.zeros(2), phase=np.full(2, k / 2))
    r = rec.finish()
    assert r.qpos.shape == (3, 2, 36) and r.foot_vel.shape == (3, 2, 2, 3) and r.t.tolist() == [0, DT, 2 * DT]
    assert r.pelvis_height[:, 1] == pytest.approx([0.0, 0.1, 0.2])
    assert r.uprightness[0, 0] == pytest.approx(uprightness_from_quat(idx.stand_qpos[3:7]), abs=1e-6)
    assert np.isnan(r.ref_qpos).all() and not r.terminated.any()
    back = Rollout.load(r.save(tmp_path))
    assert back.label == "unit" and back.floor_name == "soft" and back.num_ref_frames == 120
    assert back.floor_solimp == pytest.approx(floor.soft().solimp)
    assert list(back.joint_names) == list(idx.joint_names)
    assert np.array_equal(back.qpos, r.qpos)
    with pytest.raises(KeyError):
        rec.add(qpos=np.zeros((2, 36)), bogus=1)


def test_contact_stats_and_frame_warp_match_cpu():
    """Lying robot, 2 worlds (the second 8 mm lower, random velocities): WarpSim (CPU) == MuJoCo."""
    from standup.sim.warp_sim import WarpSim

    m = scene.build_model(floor.soft())
    idx = scene.RobotIndex.from_model(m)
    q = np.tile(idx.fallen_qpos, (2, 1))
    q[1, 2] -= 0.008
    v = np.random.default_rng(0).normal(0.0, 0.5, (2, m.nv))
    sim = WarpSim(m, 2, device="cpu")
    sim.set_state(torch.arange(2), torch.tensor(q), torch.tensor(v), torch.tensor(q[:, 7:]))
    sim.forward()
    pen_w, cnt_w = contact_stats_from_warp(sim, idx.floor_geom)
    frame_w = frame_from_warp(sim, idx)
    for w in range(2):
        d = mujoco.MjData(m)
        d.qpos[:], d.qvel[:], d.ctrl[:] = q[w], v[w], q[w, 7:]
        mujoco.mj_forward(m, d)
        pen_c, cnt_c = contact_stats_from_mjdata(m, d, idx.floor_geom)
        assert int(cnt_w[w]) == int(cnt_c[0]) > 0
        assert float(pen_w[w]) == pytest.approx(float(pen_c[0]), abs=1e-6)
        frame_c = frame_from_mjdata(m, d, idx)
        for key in ("pelvis_height", "uprightness", "foot_pos", "foot_vel", "torque"):
            np.testing.assert_allclose(frame_w[key][w].numpy(), frame_c[key][0], atol=1e-4, err_msg=key)
    assert float(pen_w[1]) > float(pen_w[0]) + 0.005


# -- plots and comparison ----------------------------------------------------------------------------
def test_plots_are_written(tmp_path):
    N, T = 4, 101
    rng = np.random.default_rng(1)
    h = np.repeat(ramp_height(T), N, axis=1) + rng.normal(0, 0.01, (T, N))
    r = make_rollout(T=T, N=N, pelvis_height=h, max_penetration=rng.uniform(0, 0.04, (T, N)),
                     contact_count=rng.integers(0, 20, (T, N)), motion_duration=1.0, floor_name="soft", label="test")
    paths = plots.plot_all(r, tmp_path)
    assert [p.name for p in paths] == ["height_uprightness.png", "contacts.png", "tracking_error.png", "distribution.png"]
    for p in paths:
        assert p.stat().st_size > 10_000


def _write(dir_, label=None, summary=None, **metrics):
    dir_.mkdir()
    M.write_metrics_json({"label": label, "metrics": metrics, "summary": summary or {"success_ci95": [0.49, 0.94]}}, dir_)
    return dir_


def test_compare_table(tmp_path):
    a = _write(tmp_path / "run_tracking", rms_joint_error_rad=0.1571, final_pelvis_height_m=0.059,
               max_pelvis_height_m=0.13, final_uprightness=0.543, max_uprightness=0.917, success_rate=0.0)
    b = _write(tmp_path / "run_b", label="Complete reward", rms_joint_error_rad=0.156, final_pelvis_height_m=0.792,
               max_pelvis_height_m=0.794, final_uprightness=0.991, max_uprightness=1.0, max_penetration_mm=39.4,
               time_to_stand_s=None, success_rate=0.8)
    table = C.compare([a, b], paper=True)
    lines = table.splitlines()
    assert lines[0] == "| Metric | run_tracking | Complete reward | Paper: tracking only | Paper: complete reward |"
    rows = {line.split(" | ")[0].strip("| "): line for line in lines[2:]}
    assert rows["Aggregate RMS error [rad]"] == "| Aggregate RMS error [rad] | 0.1571 | 0.1560 | 0.1571 | 0.1560 |"
    assert rows["Final pelvis height [m]"] == "| Final pelvis height [m] | 0.059 | 0.792 | 0.059 | 0.792 |"
    assert "| 39.4 |" in rows["Max penetration [mm]"] and rows["Max penetration [mm]"].count("–") == 3
    assert "80.0% [49.0%, 94.0%]" in rows["Success rate"]
    assert "Time to stand [s]" not in rows  # no column has it
    assert "Paper" not in C.compare([a, b]).splitlines()[0]


def test_compare_table_gives_counts_and_a_readable_interval_for_many_worlds(tmp_path):
    ci = list(M.wilson_interval(0, 1000))
    a = _write(tmp_path / "noisy", success_rate=0.0, summary={"num_worlds": 1000, "successes": 0, "success_ci95": ci})
    row = next(line for line in C.compare([a]).splitlines() if line.startswith("| Success rate"))
    assert row == "| Success rate | 0/1000 = 0.0% [0.0%, 0.4%] |"  # the upper bound is 0.38 %, not "0%"
