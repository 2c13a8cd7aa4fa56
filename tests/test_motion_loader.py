"""BONES-SEED CSV loader, Motion npz format, Euler and finite-difference helpers.

The real clip is read from ../shared/reference (its licence forbids copying it into the project);
corrupted variants are written under pytest's tmp_path only.
"""

from __future__ import annotations

import csv
import subprocess
import sys

import mujoco
import numpy as np
import pytest

from standup.motion import Motion, MotionFormatError, load_motion, read_bones_csv, shipped_motions
from standup.motion.bones import default_model, euler_xyz_to_quat
from standup.motion.kinematics import finite_difference_qvel, floor_clearance, quat_mul, quat_to_euler_xyz
from standup.paths import ROOT, SHARED_REFERENCE
from standup.sim.scene import RobotIndex

REAL = SHARED_REFERENCE / "stand_up_lying_R_002__A475_new.csv"
needs_real = pytest.mark.skipif(not REAL.is_file(), reason=f"{REAL} not present")


@pytest.fixture(scope="module")
def model():
    return default_model()


@pytest.fixture(scope="module")
def real(model):
    if not REAL.is_file():
        pytest.skip(f"{REAL} not present")
    return read_bones_csv(REAL, model)


def read_rows(path=REAL):
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    return rows[0], rows[1:]


def write_rows(path, header, rows):
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(header)
        w.writerows(rows)
    return path


def edited_copy(tmp_path, edit, name="bad.csv"):
    """A corrupted copy of the real clip: edit(header, rows) changes the lists in place."""
    header, rows = read_rows()
    edit(header, rows)
    return write_rows(tmp_path / name, header, rows)


def scale_columns(header, rows, names, factor):
    for c in [header.index(n) for n in names]:
        for r in rows:
            r[c] = repr(float(r[c]) * factor)


# ---------------------------------------------------------------- the real clip


@needs_real
def test_real_clip_loads(real):
    motion, info = real
    assert motion.num_frames == 1047 and info["frames"] == 1047
    assert motion.fps == 120.0
    assert motion.duration == pytest.approx(1046 / 120) and round(motion.duration, 3) == 8.717
    assert motion.qpos.shape == (1047, 36) and motion.qvel.shape == (1047, 35)
    assert np.all(np.isfinite(motion.qvel))
    assert len(motion.joint_names) == 29
    assert info["joint_values_clipped"] == 0  # values sit exactly at the limits, none beyond


@needs_real
def test_first_frame_is_fallen_keyframe(real, model):
    motion, _ = real
    fallen = RobotIndex.from_model(model).fallen_qpos
    np.testing.assert_allclose(motion.qpos[0, :3], fallen[:3], atol=1e-6)
    q = motion.qpos[0, 3:7]
    assert min(np.abs(q - fallen[3:7]).max(), np.abs(q + fallen[3:7]).max()) < 1e-6


@needs_real
def test_height_correction_keeps_body_above_floor(real, model):
    motion, info = real
    low = floor_clearance(model, motion.qpos).min(axis=1)
    assert info["min_clearance_before"] < -0.01  # the aligned clip does dip into the floor
    assert low.min() >= -0.003 and info["min_clearance_after"] == pytest.approx(low.min())
    assert 0.0 <= info["final_foot_clearance_after"] <= 0.01  # standing on the floor, not hovering
    assert info["dz_first"] == 0.0  # frame 0 stays on the keyframe


@needs_real
def test_joint_columns_mapped_by_name(real, tmp_path, model):
    header, rows = read_rows()
    order = list(range(7)) + list(np.random.default_rng(0).permutation(np.arange(7, len(header))))
    shuffled = write_rows(tmp_path / "shuffled.csv", [header[i] for i in order], [[r[i] for i in order] for r in rows])
    motion, _ = read_bones_csv(shuffled, model)
    np.testing.assert_array_equal(motion.qpos, real[0].qpos)


@needs_real
def test_velocities_consistent_with_positions(real):
    motion, _ = real
    mid = (motion.qpos[2:, 7:] - motion.qpos[:-2, 7:]) * motion.fps / 2
    np.testing.assert_allclose(motion.qvel[1:-1, 6:], mid, atol=1e-9)


# ---------------------------------------------------------------- conversions


def test_euler_matches_mujoco_extrinsic():
    rng = np.random.default_rng(1)
    for e in rng.uniform(-np.pi, np.pi, size=(50, 3)) * np.array([1, 0.5, 1]):
        ref, other = np.zeros(4), np.zeros(4)
        mujoco.mju_euler2Quat(ref, e, "XYZ")  # MuJoCo: upper case = extrinsic
        mujoco.mju_euler2Quat(other, e, "xyz")
        q = euler_xyz_to_quat(e)
        assert min(np.abs(q - ref).max(), np.abs(q + ref).max()) < 1e-12
        assert min(np.abs(q - other).max(), np.abs(q + other).max()) > 1e-6  # intrinsic is a different rotation
        back = euler_xyz_to_quat(quat_to_euler_xyz(q))
        assert min(np.abs(back - q).max(), np.abs(back + q).max()) < 1e-9


def test_finite_difference_against_sinusoid(model):
    fps, amp, w = 120.0, 0.4, 2 * np.pi * 0.7
    t = np.arange(240) / fps
    qpos = np.zeros((len(t), model.nq))
    qpos[:, 0] = 0.3 * t  # constant linear velocity
    axis = np.array([1.0, 2.0, -0.5]) / np.linalg.norm([1.0, 2.0, -0.5])
    angle = 0.8 * np.sin(w * t)
    qpos[:, 3] = np.cos(angle / 2)
    qpos[:, 4:7] = np.sin(angle / 2)[:, None] * axis
    qpos[:, 3:7] = quat_mul(np.array([0.9, 0.1, -0.3, 0.2]) / np.linalg.norm([0.9, 0.1, -0.3, 0.2]), qpos[:, 3:7])
    qpos[:, 7 + 3] = amp * np.sin(w * t)
    qvel = finite_difference_qvel(model, qpos, fps)
    inner = slice(1, -1)
    np.testing.assert_allclose(qvel[inner, 9], amp * w * np.cos(w * t[inner]), atol=amp * w**3 / fps**2)
    np.testing.assert_allclose(qvel[:, 0], 0.3, atol=1e-9)
    # body-frame angular velocity of a rotation about a fixed (body) axis: axis * d(angle)/dt
    np.testing.assert_allclose(qvel[inner, 3:6], np.outer(0.8 * w * np.cos(w * t[inner]), axis), atol=2e-3)
    assert abs(qvel[0, 9] - amp * w) < amp * w * w / fps  # one-sided at the ends: first-order accurate


# ---------------------------------------------------------------- bad input


@needs_real
@pytest.mark.parametrize("case, edit, expect", [
    ("missing", lambda h, r: [x.pop(h.index("left_knee_joint_dof")) for x in [*r, h]],
     ["missing column", "left_knee_joint_dof"]),
    ("misspelled", lambda h, r: h.__setitem__(h.index("left_knee_joint_dof"), "left_knee_joitn_dof"),
     ["left_knee_joitn_dof", "did you mean 'left_knee_joint_dof'"]),
    ("nan", lambda h, r: r[5].__setitem__(h.index("root_translateZ"), "nan"),
     ["root_translateZ", "data row 5", "NaN"]),
    ("inf", lambda h, r: r[7].__setitem__(h.index("waist_yaw_joint_dof"), "inf"), ["waist_yaw_joint_dof", "row 7"]),
    ("text", lambda h, r: r[3].__setitem__(h.index("right_elbow_joint_dof"), "abc"),
     ["non-numeric", "'abc'", "right_elbow_joint_dof", "row 3"]),
    ("short", lambda h, r: r.__delitem__(slice(5, None)), ["only 5 frames"]),
    ("frames", lambda h, r: r.__delitem__(100), ["not consecutive", "Frame"]),
    ("radians", lambda h, r: scale_columns(h, r, [x for x in h if x.endswith("_dof")], np.pi / 180), ["radians"]),
    ("metres", lambda h, r: scale_columns(h, r, ["root_translateX", "root_translateY", "root_translateZ"], 0.01),
     ["metres"]),
    ("limits", lambda h, r: r[50].__setitem__(h.index("left_knee_joint_dof"), "200"), ["left_knee_joint", "limits"]),
])
def test_bad_input_is_reported(tmp_path, model, case, edit, expect):
    path = edited_copy(tmp_path, edit, f"{case}.csv")
    with pytest.raises(MotionFormatError) as err:
        read_bones_csv(path, model)
    msg = str(err.value)
    assert path.name in msg
    for part in expect:
        assert part in msg, f"{part!r} not in {msg!r}"


@needs_real
def test_fps_checks(tmp_path, model):
    with pytest.raises(MotionFormatError, match="fps must be positive"):
        read_bones_csv(REAL, model, fps=0)

    def add_time(h, r):
        h.append("Time")
        for i, row in enumerate(r):
            row.append(repr(i / 120))
    timed = edited_copy(tmp_path, add_time, "timed.csv")
    with pytest.raises(MotionFormatError, match="disagrees with the file's time column"):
        read_bones_csv(timed, model, fps=60)
    assert read_bones_csv(timed, model)[0].fps == pytest.approx(120.0)


@needs_real
def test_small_limit_excess_is_clipped_with_warning(tmp_path, model):
    idx = RobotIndex.from_model(model)
    low = float(np.degrees(idx.ctrl_low[idx.joint_names.index("left_knee_joint")]))
    path = edited_copy(tmp_path, lambda h, r: r[40].__setitem__(h.index("left_knee_joint_dof"), repr(low - 3.0)))
    with pytest.warns(UserWarning, match="clipped 1 joint values"):
        motion, info = read_bones_csv(path, model)
    assert info["joint_values_clipped"] == 1
    assert motion.qpos[40, 7 + 3] == pytest.approx(np.radians(low))


# ---------------------------------------------------------------- npz and load_motion


def test_npz_round_trip_exact(real, tmp_path):
    motion = real[0]
    path = motion.save(tmp_path / "m.npz")
    back = Motion.load(path)
    assert np.array_equal(back.qpos, motion.qpos) and np.array_equal(back.qvel, motion.qvel)
    assert back.fps == motion.fps and back.source == motion.source and back.joint_names == motion.joint_names
    assert np.array_equal(load_motion(str(path)).qpos, motion.qpos)


def test_npz_validation(tmp_path):
    bad = tmp_path / "bad.npz"
    np.savez(bad, qpos=np.zeros((5, 30)), qvel=np.zeros((5, 35)), fps=120.0)
    with pytest.raises(MotionFormatError, match=r"qpos must have shape \(T, 36\)"):
        Motion.load(bad)
    q = np.zeros((5, 36))
    q[:, 3] = 1
    q[2, 9] = np.nan
    np.savez(bad, qpos=q, qvel=np.zeros((5, 35)), fps=120.0)
    with pytest.raises(MotionFormatError, match="non-finite"):
        Motion.load(bad)
    np.savez(bad, qvel=np.zeros((5, 35)), fps=120.0)
    with pytest.raises(MotionFormatError, match="missing arrays"):
        Motion.load(bad)


def test_load_motion_specs(model):
    assert "default_standup" in shipped_motions()
    m = load_motion("default", model)
    assert m.num_frames > 10 and m.fps == 120.0
    with pytest.raises(ValueError, match="default_standup"):
        load_motion("no_such_motion")
    with pytest.raises(FileNotFoundError):
        load_motion("/nonexistent/clip.csv")


def test_frame_index_by_time(real):
    motion = real[0]
    assert motion.frame_index(0.0) == 0 and motion.frame_index(1.0) == 120
    assert motion.frame_index(100.0) == motion.num_frames - 1
    assert list(motion.frame_index(np.array([0.004, 0.005]))) == [0, 1]


@needs_real
def test_convert_tool(tmp_path, real):
    out = tmp_path / "clip.npz"
    res = subprocess.run([sys.executable, str(ROOT / "tools" / "convert_motion.py"), str(REAL), str(out)],
                         capture_output=True, text=True, timeout=60)
    assert res.returncode == 0, res.stderr
    assert "frames 1047" in res.stdout and "clipped to the limits: 0" in res.stdout
    assert "floor support" in res.stdout and "the hands alone in" in res.stdout
    assert "warning: the reference rests on the hands alone for 2.22 s" in res.stdout
    assert np.array_equal(Motion.load(out).qpos, real[0].qpos)
    bad = subprocess.run([sys.executable, str(ROOT / "tools" / "convert_motion.py"), str(REAL), str(out), "--fps", "-1"],
                         capture_output=True, text=True, timeout=60)
    assert bad.returncode == 2 and "fps must be positive" in bad.stderr


# ---------------------------------------------------------------- floor support of a reference


def test_default_motion_is_always_held_up_by_more_than_the_hands(model):
    from standup.motion.checks import floor_support

    rep = floor_support(load_motion("default", model), model)
    assert rep["frames"] == 937 and rep["floating_frames"] == 0 and rep["hands_only_frames"] == 0
    assert "pelvis" in rep["bodies"][0]  # lying on its back


def test_floor_support_counts_floating_frames(model):
    from standup.motion.checks import floor_support

    m = load_motion("default", model)
    qpos = m.qpos.copy()
    qpos[100:160, 2] += 0.5  # 60 frames half a metre up
    rep = floor_support(Motion.from_qpos(model, qpos, m.fps), model)
    assert rep["floating_frames"] == 60 and rep["floating_s"] == pytest.approx(60 / m.fps)
    assert all(not b for b in rep["bodies"][100:160]) and rep["bodies"][99]


@needs_real
def test_real_clip_rests_on_one_hand_after_the_height_correction(real, model):
    """The authors' clip in this model: a hand goes through the floor before the rise, so the default
    height correction lifts the body until that hand alone touches (policies/README.md)."""
    from standup.motion.checks import floor_support

    rep = floor_support(real[0], model)
    assert rep["floating_frames"] == 0 and rep["longest_hands_only_s"] > 1.0
    assert 2.0 < rep["longest_hands_only_from_s"] < 3.5
    frame = real[0].frame_index(3.6)
    assert rep["bodies"][frame] and all("wrist" in b or "hand" in b for b in rep["bodies"][frame])


# ---------------------------------------------------------------- hands put back on the floor (height="body")


def test_lift_hands_bends_only_the_arm_of_a_hand_below_the_floor(model):
    from standup.motion.kinematics import hand_geoms, robot_collision_geoms
    from standup.motion.retarget import lift_hands

    geoms = robot_collision_geoms(model)
    right = geoms[hand_geoms(model, geoms, "right")]
    idx = RobotIndex.from_model(model)
    q = np.tile(idx.fallen_qpos, (3, 1))
    q[1:, 2] -= 0.04  # frames 1, 2: the whole body 4 cm lower, both hands in the floor
    q[2, 7 + idx.joint_names.index("right_elbow_joint")] += 0.3
    out, info = lift_hands(model, q)
    assert np.array_equal(out[0], q[0])  # frame 0 lies on the floor: nothing to fix
    assert info["right"]["frames"] == 2 and info["right"]["deepest_before"] < -0.03
    assert info["right"]["left_after"] < 1e-4 and info["left"]["left_after"] < 1e-4
    low = floor_clearance(model, out, right).min(axis=1)
    assert np.all(low > -1e-4) and np.all(floor_clearance(model, q, right).min(axis=1)[1:] < -0.03)
    arm = {idx.joint_names.index(f"{s}_{j}_joint") for s in ("left", "right")
           for j in ("shoulder_pitch", "shoulder_roll", "shoulder_yaw", "elbow")}
    others = [7 + j for j in range(len(idx.joint_names)) if j not in arm]
    assert np.array_equal(out[:, :7], q[:, :7]) and np.array_equal(out[:, others], q[:, others])
    arm = sorted(arm)
    assert np.all(out[:, 7:][:, arm] >= idx.ctrl_low[arm]) and np.all(out[:, 7:][:, arm] <= idx.ctrl_high[arm])
    with pytest.raises(ValueError, match="no joint"):
        lift_hands(model, q, joints=("shoulder_pitch", "wrist_bend"))


@pytest.fixture(scope="module")
def real_body(model):
    if not REAL.is_file():
        pytest.skip(f"{REAL} not present")
    return read_bones_csv(REAL, model, height="body")


def test_real_clip_with_body_height_keeps_the_body_on_the_floor(real, real_body, model):
    """height="body": the body (not a penetrating hand) sets the height and the arm bends onto the
    floor, so nothing floats, no frame rests on the hands alone, and the standing end is on its feet."""
    from standup.motion.checks import floor_support

    motion, info = real_body
    rep = floor_support(motion, model)
    assert rep["floating_frames"] == 0 and rep["hands_only_frames"] == 0
    assert info["min_clearance_before"] < -0.15 and info["min_clearance_after"] > -1e-4
    assert info["final_foot_clearance_before"] > 0.05 and abs(info["final_foot_clearance_after"]) < 0.01
    assert info["hands"]["right"]["deepest_before"] < -0.15 and info["hands"]["right"]["left_after"] < 1e-4
    hand_phase = slice(motion.frame_index(2.5), motion.frame_index(4.6))
    lift = real[0].root_pos[hand_phase, 2] - motion.root_pos[hand_phase, 2]
    assert lift.max() > 0.15  # "ground" raised the body on the hand by this much more
    assert np.array_equal(motion.joint_pos[:, :15], real[0].joint_pos[:, :15])  # legs and waist untouched
    assert np.abs(motion.joint_vel).max() < 2 * np.abs(real[0].joint_vel).max()  # the fix adds no jump


@needs_real
def test_convert_tool_reports_the_lifted_hands(tmp_path, real_body):
    out = tmp_path / "body.npz"
    res = subprocess.run([sys.executable, str(ROOT / "tools" / "convert_motion.py"), str(REAL), str(out),
                          "--height", "body"], capture_output=True, text=True, timeout=120)
    assert res.returncode == 0, res.stderr
    assert "height=body" in res.stdout and "right hand below the floor in" in res.stdout
    assert "the hands alone in 0 frames" in res.stdout and "warning" not in res.stdout
    assert "balance while only the feet touch" in res.stdout
    assert np.array_equal(Motion.load(out).qpos, real_body[0].qpos)


def test_height_correction_is_for_csv_motions_only(tmp_path, model):
    m = load_motion("default", model)
    path = m.save(tmp_path / "stored.npz")
    assert np.array_equal(load_motion(str(path), model, height="ground").qpos, m.qpos)
    with pytest.raises(MotionFormatError, match="height='body' corrects a .csv clip"):
        load_motion(str(path), model, height="body")
    with pytest.raises(ValueError, match="unknown height correction 'feet'"):
        load_motion("default", model, height="feet")


# ---------------------------------------------------------------- static balance while on the feet alone


def test_hull_margin_of_a_square():
    from standup.motion.checks import convex_hull, hull_margin

    pts = np.array([[0, 0], [1, 0], [1, 1], [0, 1], [0.5, 0.5], [0.2, 0.7]], dtype=float)
    hull = convex_hull(pts)
    assert len(hull) == 4 and {tuple(p) for p in hull} == {(0, 0), (1, 0), (1, 1), (0, 1)}
    assert hull_margin(hull, np.array([0.5, 0.5])) == pytest.approx(0.5)
    assert hull_margin(hull, np.array([0.9, 0.5])) == pytest.approx(0.1)
    assert hull_margin(hull, np.array([1.3, 0.5])) == pytest.approx(-0.3)


def test_feet_balance_default_motion_vs_the_authors_clip(model, real_body):
    """The default motion keeps its centre of mass over the feet once it stands on them (outside
    for at most a few frames at lift-off); the authors' clip leaves the hand with the centre of mass
    outside the feet's support and steps while rising (policies/README.md)."""
    from standup.motion.checks import feet_balance

    default = feet_balance(load_motion("default", model), model)
    assert default["frames"] > 300 and default["outside_s"] < 0.1
    clip = feet_balance(real_body[0], model)
    assert clip["frames"] > 300 and clip["outside_s"] > 0.3 and clip["min_margin"] < -0.03
    assert 4.7 < clip["min_margin_at_s"] < 5.8


# ---------------------------------------------------------------- centre of mass over both feet (height="balanced")


def squat_frames(model, n: int = 61, aside: float = 0.08, shifted=slice(25, 36)):
    """``n`` frames of the stand keyframe lowered 12 cm into a squat (legs by IK, feet flat where
    they stood), the root of frames ``shifted`` moved ``aside`` [m] along -y, out over the right
    foot's edge (legs again by IK)."""
    from standup.motion.keyposes import Ctx, foot_poses, leg_ik

    ctx = Ctx.make(model, 0.0)
    stand = ctx.key("stand")
    feet = foot_poses(ctx, stand)
    squat = stand.copy()
    squat[2] -= 0.12
    squat = leg_ik(ctx, squat, feet)
    off = squat.copy()
    off[1] -= aside
    off = leg_ik(ctx, off, feet)
    q = np.tile(squat, (n, 1))
    q[shifted] = off
    return q, feet


def test_balance_com_moves_the_root_over_both_feet(model):
    from standup.motion.checks import feet_support
    from standup.motion.keyposes import Ctx, foot_poses
    from standup.motion.retarget import balance_com

    q, feet = squat_frames(model)
    before = feet_support(model, q)
    assert before["feet_only"].all() and before["foot_down"].all()
    assert np.all(before["margin"][25:36] < 0) and np.all(before["margin"][:25] > 0.02)  # the test's premise
    fps, blend_s = 120.0, 0.05
    out, info = balance_com(model, q, fps, margin=0.02, blend_s=blend_s)
    after = feet_support(model, out)
    assert after["margin"].min() >= 0.02 - 1e-3 and info["min_margin_after"] == pytest.approx(after["margin"].min())
    assert info["min_margin_before"] == pytest.approx(before["margin"].min()) and info["rounds"] >= 1
    ctx = Ctx.make(model, 0.0)
    assert max(np.abs(foot_poses(ctx, o)[s][0] - feet[s][0]).max() for o in out for s in feet) < 1e-3
    reach = int(2 * blend_s * fps) + 1  # dilation + Hann half-widths: frames farther away stay exactly
    assert np.array_equal(out[:25 - reach], q[:25 - reach]) and np.array_equal(out[36 + reach:], q[36 + reach:])
    assert np.array_equal(out[:, 2:7], q[:, 2:7])  # height and orientation of the root kept
    assert info["max_shift"] > 0.03 and info["frames_shifted"] <= 11 + 2 * reach


def test_balance_com_leaves_a_balanced_motion_alone(model):
    from standup.motion.retarget import balance_com, format_balance_fix

    q, _ = squat_frames(model, n=5, aside=0.0)
    out, info = balance_com(model, q, 120.0)
    assert np.array_equal(out, q) and info["rounds"] == 0 and info["frames_shifted"] == 0
    assert "shifted in 0 frames" in format_balance_fix(info)
    lying = np.tile(RobotIndex.from_model(model).fallen_qpos, (3, 1))
    out, info = balance_com(model, lying, 120.0)
    assert np.array_equal(out, lying) and info["min_margin_before"] is None
    assert "no frame touches the floor with both feet alone" in format_balance_fix(info)


@needs_real
def test_real_clip_balanced_keeps_the_centre_of_mass_over_both_feet(real_body, model, tmp_path):
    """height="balanced": the clip's rise leaves the hand with the centre of mass 1.5 cm outside both
    feet; the root shift puts it 2 cm inside without moving the feet, lifting anything off the floor
    or speeding the joints up; the one-foot step while standing (5.44-5.72 s) is left as it is."""
    from standup.motion.checks import feet_balance, feet_support, floor_support

    body = real_body[0]
    res = subprocess.run([sys.executable, str(ROOT / "tools" / "convert_motion.py"), str(REAL),
                          str(tmp_path / "balanced.npz"), "--height", "balanced"], capture_output=True, text=True,
                         timeout=120)
    assert res.returncode == 0, res.stderr
    assert "height=balanced" in res.stdout and "centre of mass over both feet: root shifted" in res.stdout
    motion = Motion.load(tmp_path / "balanced.npz")
    sup = feet_support(model, motion.qpos)
    both = sup["feet_only"] & sup["foot_down"].all(axis=1)
    body_sup = feet_support(model, body.qpos)
    assert np.nanmin(body_sup["margin"][both]) < -0.01 and sup["margin"][both].min() > 0.02 - 1e-3
    assert floor_support(motion, model)["hands_only_frames"] == 0 and floor_clearance(model, motion.qpos).min() > -1e-4
    moved = np.flatnonzero(np.abs(motion.qpos - body.qpos).max(axis=1) > 0)
    assert 4.3 < moved[0] / motion.fps and moved[-1] / motion.fps < 5.6  # only around the rise
    assert np.abs(motion.root_pos[:, :2] - body.root_pos[:, :2]).max() < 0.06
    assert np.abs(motion.joint_vel).max() < 1.1 * np.abs(body.joint_vel).max()
    rest = feet_balance(motion, model)  # what is left outside: the step on one foot
    single = sup["feet_only"] & ~sup["foot_down"].all(axis=1)
    assert rest["outside_s"] == pytest.approx((sup["margin"][single] < 0).sum() / motion.fps)
    assert 5.4 < rest["min_margin_at_s"] < 5.8


# ---------------------------------------------------------------- a segment played slower


def test_slow_segment_stretches_only_the_segment(model):
    """A constant-speed ramp of every joint: inside the segment (beyond the ramps) the speed is
    1/factor, outside it is unchanged, the duration grows by (factor - 1) * (length - ramp), the
    frames before the segment and the last frame are the source's."""
    from standup.motion.timing import slow_segment

    fps, n = 100.0, 301  # 3 s
    idx = RobotIndex.from_model(model)
    q = np.tile(idx.fallen_qpos, (n, 1))
    q[:, 7:] += 0.1 * (np.arange(n) / fps)[:, None]  # 0.1 rad/s
    src = Motion.from_qpos(model, q, fps, "ramp", idx.joint_names)
    out = slow_segment(src, model, 1.0, 2.0, 3.0, ramp=0.2)
    assert out.duration == pytest.approx(3.0 + 2.0 * (1.0 - 0.2), abs=1.5 / fps)
    assert np.allclose(out.qpos[:101], q[:101], atol=1e-9)  # up to the segment's start
    assert np.allclose(out.qpos[-1], q[-1], atol=2e-3 * 0.1)  # the end pose (last frame within a frame)
    mid = out.frame_index(1.0 + 0.2 + 0.5)  # output time well inside the slowed part
    assert out.joint_vel[mid] == pytest.approx(np.full(29, 0.1 / 3.0), rel=1e-3)
    assert out.joint_vel[5] == pytest.approx(np.full(29, 0.1), rel=1e-6)
    assert out.joint_vel[-5] == pytest.approx(np.full(29, 0.1), rel=1e-3)
    assert np.abs(np.diff(out.joint_vel[:, 0])).max() < 0.01  # no velocity jump at the ramps
    with pytest.raises(ValueError, match="factor must be >= 1"):
        slow_segment(src, model, 1.0, 2.0, 0.5)
    with pytest.raises(ValueError, match="need 0 <= start < end"):
        slow_segment(src, model, 2.0, 3.5, 2.0)


@needs_real
def test_convert_tool_slows_a_segment(tmp_path):
    out = tmp_path / "slow.npz"
    tool = [sys.executable, str(ROOT / "tools" / "convert_motion.py"), str(REAL), str(out)]
    res = subprocess.run([*tool, "--slow", "4.3", "5.6", "2"], capture_output=True, text=True, timeout=120)
    assert res.returncode == 0, res.stderr
    slowed = Motion.load(out)
    assert "slowed x2 over 4.3-5.6 s: duration 8.717 -> " in res.stdout and "warning" in res.stdout
    assert slowed.duration == pytest.approx(8.717 + 1.1, abs=0.02) and "slowed x2" in slowed.source
    bad = subprocess.run([*tool, "--slow", "4.3", "9.6", "2"], capture_output=True, text=True, timeout=120)
    assert bad.returncode == 2 and "need 0 <= start < end <= 8.717 s" in bad.stderr
