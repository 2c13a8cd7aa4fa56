"""The project's synthesised stand-ups (motions/default_standup.csv, motions/roll_standup.csv) and their generator.

Every check of a shipped file runs on each (config, file) pair in ``standup.motion.authoring.synth.SHIPPED``."""

from __future__ import annotations

import csv

import numpy as np
import pytest

from standup.motion import load_motion
from standup.motion.bones import ROOT_ROT_COLS, default_model, joint_column
from standup.motion.authoring.checks import kinematic_report, pd_tracking, self_penetration
from standup.motion.authoring.keyposes import Ctx, expand_joints, foot_poses, gauss_newton, leg_ik, smootherstep, solve_keyposes
from standup.motion.authoring.synth import SHIPPED, load_config, make_motion_file, synthesize
from standup.paths import MOTIONS
from standup.sim.scene import RobotIndex

CONFIG = MOTIONS / "keyposes_supine.yaml"  # the default motion's key poses (for the key-pose unit tests)
CASES = [(MOTIONS / c, MOTIONS / f) for c, f in SHIPPED]
IDS = [f.removesuffix(".csv") for _, f in SHIPPED]


@pytest.fixture(scope="module")
def idx(model):
    return RobotIndex.from_model(model)


@pytest.fixture(scope="module", params=CASES, ids=IDS)
def case(request):
    """(key-pose config, shipped CSV) of one shipped synthesised motion."""
    return request.param


@pytest.fixture(scope="module")
def shipped(case, model):
    return load_motion(case[1].stem, model)


@pytest.fixture(scope="module")
def generated(case, model):
    return synthesize(load_config(case[0]), model)


@pytest.fixture(scope="module")
def report(shipped, generated, model):
    return kinematic_report(shipped, model, weight_bearing_from=generated[1]["planted_from"])


def read_table(path):
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    return rows[0], np.array(rows[1:], dtype=np.float64)


# ---------------------------------------------------------------- the shipped file


def test_both_motions_are_shipped():
    assert [f.name for _, f in CASES] == ["default_standup.csv", "roll_standup.csv"]
    assert all(c.exists() and f.exists() for c, f in CASES)


def test_shipped_file_layout(case, idx):
    header, table = read_table(case[1])
    assert header[:7] == ["Frame", "root_translateX", "root_translateY", "root_translateZ",
                          "root_rotateX", "root_rotateY", "root_rotateZ"]
    assert header[7:] == [joint_column(j) for j in idx.joint_names]
    assert np.array_equal(table[:, 0], np.arange(len(table)))


def test_shipped_timing(shipped):
    assert shipped.fps == 120.0
    assert 6.0 <= shipped.duration <= 10.0


def test_starts_on_fallen_and_ends_on_stand(case, shipped, idx, report):
    """Ends on the stand keyframe's joints and orientation, turned about z by the motion's heading change
    (the roll rises facing the other way: 180 deg)."""
    from standup.motion.kinematics import quat_mul

    assert report["first_joint_err_fallen"] < 1e-3
    assert report["first_root_err_fallen"] < 0.01
    assert report["last_joint_err_stand"] < 1e-3
    cfg = load_config(case[0])
    turn = np.radians([k["heading_deg"] for k in cfg["key_poses"] if "heading_deg" in k][-1:] or [cfg["heading_deg"]])[0]
    turn -= np.radians(cfg["heading_deg"])
    assert turn == pytest.approx(np.pi if case[1].name == "roll_standup.csv" else 0.0)
    want = quat_mul(np.array([np.cos(turn / 2), 0.0, 0.0, np.sin(turn / 2)]), idx.stand_qpos[3:7])
    q = shipped.qpos[-1, 3:7]
    assert min(np.abs(q - want).max(), np.abs(q + want).max()) < 1e-4
    hold = shipped.qpos[-shipped.frame_index(0.9):]
    assert np.ptp(hold, axis=0).max() < 1e-9  # the stand is held (about 1 s)


def test_kinematic_sanity(report, shipped):
    assert report["max_limit_excess"] <= 1e-9
    assert report["min_clearance"] >= -0.003
    assert report["self_penetration"] < 0.01
    assert np.abs(shipped.joint_vel).max() < 10.0  # no jumps [rad/s]


def test_root_orientation_continuous_across_euler_wraps(case, shipped):
    """The CSV's extrinsic-XYZ angles wrap (the roll's root_rotate columns jump by 180 and 360 deg where an
    angle crosses +-180 deg or the pitch passes 90 deg); the loaded quaternions must not: consecutive frames
    differ by less than 0.05 rad (the roll turns its root at most ~3 rad/s, 0.025 rad a frame at 120 fps)."""
    header, table = read_table(case[1])
    euler_step = np.abs(np.diff(table[:, np.isin(header, ROOT_ROT_COLS)], axis=0)).max()
    if case[1].name == "roll_standup.csv":
        assert euler_step > 90.0  # the file does wrap, so this test covers the loader's handling of it
    q = shipped.root_quat
    step = 2.0 * np.arccos(np.clip(np.abs(np.sum(q[1:] * q[:-1], axis=1)), 0.0, 1.0))
    assert step.max() < 0.05
    assert np.linalg.norm(shipped.qvel[:, 3:6], axis=1).max() < 6.0  # root angular speed, rad/s


def test_feet_planted_and_flat_while_bearing_weight(report):
    assert report["feet_min_lowest"] >= -0.003
    assert report["feet_max_lowest"] <= 0.01  # both feet on the floor
    assert report["feet_max_tilt_deg"] < 5.0


def test_final_root_height_puts_feet_on_floor(shipped, model, idx):
    assert report_last_foot(shipped, model, idx) == pytest.approx(0.0, abs=0.002)


def report_last_foot(motion, model, idx):
    from standup.motion.kinematics import floor_clearance
    geoms = list(RobotIndex.from_model(model).robot_geoms)
    clear = floor_clearance(model, motion.qpos[-1:], geoms)[0]
    return float(clear[[geoms.index(g) for g in idx.foot_geoms]].min())


def test_generator_is_deterministic(case, tmp_path, model):
    out = tmp_path / "regen.csv"
    make_motion_file(case[0], out, model)
    h1, t1 = read_table(case[1])
    h2, t2 = read_table(out)
    assert h1 == h2 and t1.shape == t2.shape
    # the root's Euler angles are equal modulo 360 deg: write_bones_csv folds an exact half turn to +180, but
    # within a rounding step of +-180 another CPU's libm may still land on the other side, so compare wrapped
    rot = np.isin(h1, ROOT_ROT_COLS)
    assert rot.sum() == 3
    diff = t2 - t1
    diff[:, rot] = (diff[:, rot] + 180.0) % 360.0 - 180.0
    np.testing.assert_allclose(diff, 0.0, atol=1e-4)  # cm / deg


def test_loader_reads_synth_without_correction(generated, shipped):
    qpos, _ = generated
    np.testing.assert_allclose(shipped.qpos[:, 7:], qpos[:, 7:], atol=1e-6)
    # the loader's grounding moves the root by at most the synthesiser's residual foot tilt (~0.02 mm)
    np.testing.assert_allclose(shipped.qpos[:, :3], qpos[:, :3], atol=1e-4)


# ---------------------------------------------------------------- key poses


def test_key_poses_touch_the_floor(case, model):
    cfg = load_config(case[0])
    ctx = Ctx.make(model, cfg["heading_deg"])
    keys, plan = solve_keyposes(ctx, cfg)
    for spec, q, planted in keys:
        assert ctx.lowest(q).min() == pytest.approx(0.0, abs=0.002), spec["name"]
        for group in spec.get("contacts", []):
            assert ctx.lowest(q, group) == pytest.approx(0.0, abs=0.002), (spec["name"], group)
        if planted:
            got = foot_poses(ctx, q)
            want = plan.stand_targets if spec.get("keyframe") == "stand" else plan.targets
            for side in got:
                np.testing.assert_allclose(got[side][0], want[side][0], atol=1e-4)
        if spec.get("balance"):
            mid = ctx.to_h((plan.targets["left"][0][:2] + plan.targets["right"][0][:2]) / 2)[0]
            assert ctx.com_h(q)[0] - mid == pytest.approx(plan.com_ahead, abs=1e-3)


def test_unreachable_key_pose_is_an_error(model):
    cfg = load_config(CONFIG)
    squat = next(k for k in cfg["key_poses"] if k["name"] == "squat")
    squat["root_z"] = 0.95  # higher than the legs reach
    with pytest.raises(ValueError, match="squat"):
        solve_keyposes(Ctx.make(model, cfg["heading_deg"]), cfg)


def test_config_validation(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("name: x\n")
    with pytest.raises(ValueError, match="key_poses"):
        load_config(bad)


# ---------------------------------------------------------------- helpers


def test_smootherstep_ends():
    u = np.linspace(0, 1, 101)
    s = smootherstep(u)
    assert s[0] == 0 and s[-1] == 1 and np.all(np.diff(s) >= 0)
    ds = np.gradient(s, u)
    assert abs(ds[0]) < 1e-3 and abs(ds[-1]) < 1e-3


def test_expand_joints_mirrors_roll_and_yaw(idx):
    q = expand_joints({"sym_deg": {"hip_roll": 10, "hip_pitch": -30}, "joints_deg": {"waist_yaw_joint": 5}},
                      np.zeros(29), idx.joint_names)
    j = {n: i for i, n in enumerate(idx.joint_names)}
    assert q[j["left_hip_roll_joint"]] == pytest.approx(np.radians(10))
    assert q[j["right_hip_roll_joint"]] == pytest.approx(np.radians(-10))
    assert q[j["left_hip_pitch_joint"]] == q[j["right_hip_pitch_joint"]] == pytest.approx(np.radians(-30))
    assert q[j["waist_yaw_joint"]] == pytest.approx(np.radians(5))
    with pytest.raises(KeyError):
        expand_joints({"sym_deg": {"hip_twist": 1}}, np.zeros(29), idx.joint_names)


def test_gauss_newton_solves_small_system():
    x = gauss_newton(lambda v: np.array([v[0] ** 2 - 2.0, v[0] + v[1] - 3.0]), [1.0, 0.0], [0.5, 0.5])
    np.testing.assert_allclose(x, [np.sqrt(2), 3 - np.sqrt(2)], atol=1e-8)


def test_leg_ik_recovers_stand_legs(model, idx):
    ctx = Ctx.make(model, -90.0)
    stand = idx.stand_qpos
    q = stand.copy()
    q[7:19] += 0.15
    np.testing.assert_allclose(leg_ik(ctx, q, foot_poses(ctx, stand))[7:19], stand[7:19], atol=1e-7)


# ---------------------------------------------------------------- physical plausibility (open-loop PD)


def test_pd_tracking_lifts_the_pelvis(case, shipped):
    res = pd_tracking(shipped)
    heights = np.array([z for _, z in res["log"]])
    assert np.all(np.isfinite(heights))
    # default: it sits up; roll: the pelvis comes off the floor (open loop it does not roll over, see README;
    # it peaks 2.6 cm up, 4.1 cm before the hands were kept on the floor, 2026-12-22)
    rise = 0.05 if case[1].name == "default_standup.csv" else 0.02
    assert res["max_pelvis_height"] > shipped.qpos[0, 2] + rise
    assert 0.0 <= res["final_uprightness"] <= 1.0
    assert self_penetration(default_model(), shipped.qpos[::60])[0] < 0.01


def test_root_rot_turns_about_heading_axes(model):
    from standup.motion.authoring.keyposes import root_pose
    ctx = Ctx.make(model, -90.0)
    flipped = root_pose(ctx, [0, -90, 0], 0.1, [("x", 180), ("z", 180)])  # on the back, rolled over, turned round
    want = root_pose(ctx, [0, 90, 0], 0.1)  # = lying on the front, head the other way
    assert min(np.abs(flipped - want).max(), np.abs(flipped[3:] + want[3:]).max()) < 1e-9
    np.testing.assert_allclose(root_pose(ctx, [5, -20, 3], 0.3, []), root_pose(ctx, [5, -20, 3], 0.3), atol=0)


def test_shipped_motions_drag_little_over_the_floor(shipped, model):
    """The slide check (standup.motion.authoring.checks.floor_slide): no touching limb is dragged more than
    1.5 m in total or faster than 1.2 m/s. The roll's earlier 180-deg pivot on its front dragged each hand
    ~4 m at up to 3.9 m/s; it now rises facing the other way (motions/README.md)."""
    from standup.motion.authoring.checks import floor_slide

    rep = floor_slide(shipped, model)
    assert rep["max_slide_m"] < 1.5 and rep["max_speed"] < 1.2, (rep["max_body"], rep["max_slide_m"], rep["max_speed"])


def test_heading_cannot_turn_once_the_feet_are_planted(model):
    cfg = load_config(MOTIONS / "keyposes_roll.yaml")
    fold = next(k for k in cfg["key_poses"] if k["name"] == "fold")
    fold["heading_deg"] = 0.0
    with pytest.raises(ValueError, match="'fold': heading_deg cannot change once the feet are planted"):
        solve_keyposes(Ctx.make(model, cfg["heading_deg"]), cfg)
