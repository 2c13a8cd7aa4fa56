"""Reference checks and re-targeting fixes: floor support, hands put back on the floor (height="body"),
static balance on the feet, the centre of mass moved over both feet (height="balanced"), a segment
played slower (--slow).

The real clip is read from ../shared/reference (its licence forbids copying it into the project).
"""

from __future__ import annotations

import subprocess
import sys

import mujoco
import numpy as np
import pytest

from standup.motion import Motion, MotionFormatError, load_motion, read_bones_csv
from standup.motion.kinematics import floor_clearance
from standup.paths import ROOT, SHARED_REFERENCE
from standup.sim.scene import RobotIndex

REAL = SHARED_REFERENCE / "stand_up_lying_R_002__A475_new.csv"
needs_real = pytest.mark.skipif(not REAL.is_file(), reason=f"{REAL} not present")


# ---------------------------------------------------------------- floor support of a reference


def test_default_motion_is_always_held_up_by_more_than_the_hands(model):
    from standup.motion.authoring.checks import floor_support

    rep = floor_support(load_motion("default", model), model)
    assert rep["frames"] == 937 and rep["floating_frames"] == 0 and rep["hands_only_frames"] == 0
    assert "pelvis" in rep["bodies"][0]  # lying on its back


def test_floor_support_counts_floating_frames(model):
    from standup.motion.authoring.checks import floor_support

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
    from standup.motion.authoring.checks import floor_support

    rep = floor_support(real[0], model)
    assert rep["floating_frames"] == 0 and rep["longest_hands_only_s"] > 1.0
    assert 2.0 < rep["longest_hands_only_from_s"] < 3.5
    frame = real[0].frame_index(3.6)
    assert rep["bodies"][frame] and all("wrist" in b or "hand" in b for b in rep["bodies"][frame])


# ---------------------------------------------------------------- hands put back on the floor (height="body")


def test_lift_hands_bends_only_the_arm_of_a_hand_below_the_floor(model):
    from standup.motion.kinematics import hand_geoms, robot_collision_geoms
    from standup.motion.authoring.retarget import lift_hands

    geoms = robot_collision_geoms(model)
    right = geoms[hand_geoms(model, geoms, "right")]
    idx = RobotIndex.from_model(model)
    q = np.tile(idx.fallen_qpos, (3, 1))
    q[1:, 2] -= 0.04  # frames 1, 2: the whole body 4 cm lower, both hands in the floor
    q[2, 7 + idx.joint_names.index("right_elbow_joint")] += 0.3
    out, info = lift_hands(model, q, fps=120.0)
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
        lift_hands(model, q, 120.0, joints=("shoulder_pitch", "wrist_bend"))
    with pytest.raises(ValueError, match="carry_s"):
        lift_hands(model, q, 120.0, carry_s=-0.1)


def test_lift_hands_carries_the_change_over_and_fades_it_out(model):
    """A hand that sinks into the floor over 10 frames and comes out again: the arm's change grows
    with the depth, is kept (decayed) into the frames after the hand is out, never jumps, and is gone
    within a few carry_s; carry_s=0 changes only the frames in the floor."""
    from standup.motion.kinematics import hand_geoms, robot_collision_geoms
    from standup.motion.authoring.retarget import lift_hands

    geoms = robot_collision_geoms(model)
    right = geoms[hand_geoms(model, geoms, "right")]
    idx = RobotIndex.from_model(model)
    fps, n = 100.0, 80
    q = np.tile(idx.fallen_qpos, (n, 1))
    sink = np.zeros(n)
    sink[10:20] = 0.04 * np.sin(np.linspace(0, np.pi, 12)[1:-1])  # the whole body up to 4 cm lower
    q[:, 2] -= sink
    depth = floor_clearance(model, q, right).min(axis=1)
    inside = np.flatnonzero(depth < -1e-5)
    out, info = lift_hands(model, q, fps, carry_s=0.05)
    arm = [7 + idx.joint_names.index(f"right_{j}_joint") for j in ("shoulder_pitch", "shoulder_roll",
                                                                  "shoulder_yaw", "elbow")]
    change = np.abs(out[:, arm] - q[:, arm]).max(axis=1)
    assert floor_clearance(model, out, right).min() > -1e-4
    assert info["right"]["frames"] == len(inside) and info["right"]["frames_changed"] > len(inside)
    after = inside[-1] + 1
    assert change[after] > 0.3 * change[inside].max()  # carried over the frame the clip's hand is out
    assert change[after + 5] < change[after] * np.exp(-4 / (0.05 * fps))  # decays at exp(-1/(carry_s fps))
    assert np.all(change[inside[-1] + 60:] == 0) and np.all(change[:inside[0]] == 0)
    assert np.abs(np.diff(out[:, arm], axis=0)).max() < 0.1  # continuous: no frame-to-frame jump
    only, info0 = lift_hands(model, q, fps, carry_s=0.0)
    moved = np.flatnonzero(np.abs(only[:, arm] - q[:, arm]).max(axis=1) > 0)
    assert np.array_equal(moved, inside) and info0["right"]["frames_changed"] == len(inside)


@pytest.fixture(scope="module")
def real_body(model):
    if not REAL.is_file():
        pytest.skip(f"{REAL} not present")
    return read_bones_csv(REAL, model, height="body")


def test_real_clip_with_body_height_keeps_the_body_on_the_floor(real, real_body, model):
    """height="body": the body (not a penetrating hand) sets the height and the arm bends onto the
    floor, so nothing floats, no frame rests on the hands alone, and the standing end is on its feet."""
    from standup.motion.authoring.checks import floor_support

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
    arm = [idx for idx, name in enumerate(motion.joint_names) if any(
        name.endswith(f"_{j}_joint") for j in ("shoulder_pitch", "shoulder_roll", "shoulder_yaw", "elbow"))]
    clip_arm = np.abs(real[0].joint_vel[:, arm]).max()  # the clip's own arms: at most 7.1 rad/s
    # each frame from the clip's own angles (the default, hand_carry_s=0) the right arm swings at 10.8 rad/s
    # around 4.57 s; carried from frame to frame the fix adds no jump
    swing = np.abs(motion.joint_vel[:, arm]).max(axis=1)
    assert swing.max() > 1.4 * clip_arm and 4.5 < swing.argmax() / motion.fps < 4.65
    carried, info_c = read_bones_csv(REAL, model, height="body", hand_carry_s=0.1)
    assert np.abs(carried.joint_vel[:, arm]).max() < 1.1 * clip_arm
    assert np.abs(carried.joint_vel).max() < 1.1 * np.abs(real[0].joint_vel).max()
    assert info_c["hands"]["right"]["left_after"] < 1e-4 and floor_clearance(model, carried.qpos).min() > -1e-4
    assert np.array_equal(carried.joint_pos[:, :15], real[0].joint_pos[:, :15])


@needs_real
def test_convert_tool_reports_the_lifted_hands(tmp_path, real_body):
    out = tmp_path / "body.npz"
    res = subprocess.run([sys.executable, str(ROOT / "tools" / "convert_motion.py"), str(REAL), str(out),
                          "--height", "body"], capture_output=True, text=True, timeout=120)
    assert res.returncode == 0, res.stderr
    assert "height=body" in res.stdout and "right hand below the floor in" in res.stdout
    assert "the hands alone in 0 frames" in res.stdout and "warning" not in res.stdout
    assert "balance while only the feet touch" in res.stdout and "balance while the limbs alone" in res.stdout
    assert np.array_equal(Motion.load(out).qpos, real_body[0].qpos)


@needs_real
def test_convert_tool_carries_the_arm_fix_over_on_request(tmp_path, model):
    tool = [sys.executable, str(ROOT / "tools" / "convert_motion.py"), str(REAL)]
    res = subprocess.run([*tool, str(tmp_path / "c.npz"), "--height", "body", "--hand-carry", "0.1"],
                         capture_output=True, text=True, timeout=120)
    assert res.returncode == 0, res.stderr
    want = read_bones_csv(REAL, model, height="body", hand_carry_s=0.1)[0]
    assert np.array_equal(Motion.load(tmp_path / "c.npz").qpos, want.qpos)
    bad = subprocess.run([*tool, str(tmp_path / "d.npz"), "--height", "body", "--hand-carry", "-1"],
                         capture_output=True, text=True, timeout=120)
    assert bad.returncode == 2 and "carry_s must be >= 0" in bad.stderr and not (tmp_path / "d.npz").exists()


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
    from standup.motion.authoring.checks import convex_hull, hull_margin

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
    from standup.motion.authoring.checks import feet_balance

    default = feet_balance(load_motion("default", model), model)
    assert default["frames"] > 300 and default["outside_s"] < 0.1
    clip = feet_balance(real_body[0], model)
    assert clip["frames"] > 300 and clip["outside_s"] > 0.3 and clip["min_margin"] < -0.03
    assert 4.7 < clip["min_margin_at_s"] < 5.8


def test_limb_support_of_a_stance_equals_the_feet_and_skips_a_lying_body(model):
    """Standing on both feet, the limbs' support is the feet's (same hull, same margin); lying on the
    floor (pelvis down) is not held up by limbs."""
    from standup.motion.authoring.checks import feet_support, limb_support

    idx = RobotIndex.from_model(model)
    q = np.stack([idx.stand_qpos, idx.fallen_qpos])
    feet, limbs = feet_support(model, q), limb_support(model, q)
    assert limbs["limbs_only"].tolist() == [True, False] and np.isnan(limbs["margin"][1])
    assert feet["margin"][0] > 0.02 and limbs["margin"][0] == pytest.approx(feet["margin"][0], abs=1e-9)
    assert not limbs["hand_down"][0].any()  # standing: no hand down


def test_capsule_floor_points_keep_only_the_end_near_the_floor():
    """A capsule tilted 30 deg with its lower end's sphere on the floor: with ``touch`` only that end's
    floor projection supports; without, both ends (the feet's flat capsules)."""
    from standup.motion.authoring.checks import _capsule_floor_points

    r, h, tilt = 0.03, 0.2, np.radians(30)
    z = r + h * np.sin(tilt)  # centre height that puts the lower end's sphere on the floor
    m = mujoco.MjModel.from_xml_string(
        f"<mujoco><worldbody><geom type='capsule' size='{r} {h}' pos='0 0 {z}' "
        f"euler='0 {90 - np.degrees(tilt)} 0'/></worldbody></mujoco>")
    d = mujoco.MjData(m)
    mujoco.mj_kinematics(m, d)
    ends = [d.geom_xpos[0] + s * d.geom_xmat[0].reshape(3, 3)[:, 2] * h for s in (1, -1)]
    low = min(ends, key=lambda e: e[2])
    near = _capsule_floor_points(m, d, [0], touch=0.02)
    assert len(near) == 1 and np.allclose(near[0], low[:2])
    assert len(_capsule_floor_points(m, d, [0])) == 2


@needs_real
def test_limbs_balance_default_motion_vs_the_authors_clip(model):
    """The default motion keeps its centre of mass over whatever limbs hold it up (outside for a few
    frames at most); the authors' clip (balanced) leaves it up to 6.6 cm outside the right hand and foot
    for 0.43 s around the lift off the hip (3.8-4.6 s), where the policies trained on it fall."""
    from standup.motion.authoring.checks import limbs_balance

    default = limbs_balance(load_motion("default", model), model)
    assert default["frames"] > 300 and default["outside_s"] < 0.1 and default["min_margin"] > -0.01
    clip = limbs_balance(read_bones_csv(REAL, model, height="balanced")[0], model)
    assert clip["outside_s"] > 0.3 and clip["min_margin"] < -0.05 and 3.8 < clip["min_margin_at_s"] < 4.6


# ---------------------------------------------------------------- centre of mass over both feet (height="balanced")


def squat_frames(model, n: int = 61, aside: float = 0.08, shifted=slice(25, 36)):
    """``n`` frames of the stand keyframe lowered 12 cm into a squat (legs by IK, feet flat where
    they stood), the root of frames ``shifted`` moved ``aside`` [m] along -y, out over the right
    foot's edge (legs again by IK)."""
    from standup.motion.authoring.keyposes import Ctx, foot_poses, leg_ik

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
    from standup.motion.authoring.checks import feet_support
    from standup.motion.authoring.keyposes import Ctx, foot_poses
    from standup.motion.authoring.retarget import balance_com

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
    from standup.motion.authoring.retarget import balance_com, format_balance_fix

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
    from standup.motion.authoring.checks import feet_balance, feet_support, floor_support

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
    from standup.motion.authoring.timing import slow_segment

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


# ---------------------------------------------------------------- how far a reference drags the body over the floor


def _lying(model, frames: int):
    qpos = np.tile(RobotIndex.from_model(model).fallen_qpos, (frames, 1))
    return qpos


def test_floor_slide_is_the_horizontal_drag_of_touching_points(model):
    """The lying robot dragged 0.3 m along x in 60 frames: every touching body slides 0.3 m at 0.6 m/s (120 fps);
    lying still: no slide; dragged while 0.5 m up: nothing touches, no slide."""
    from standup.motion.authoring.checks import floor_slide, format_slide

    fps, n = 120.0, 61
    still = floor_slide(Motion.from_qpos(model, _lying(model, n), fps), model)
    assert still["bodies"] == {} or max(v["slide_m"] for v in still["bodies"].values()) < 1e-9
    qpos = _lying(model, n)
    qpos[:, 0] += np.linspace(0.0, 0.3, n)
    drag = floor_slide(Motion.from_qpos(model, qpos, fps), model)
    assert "pelvis" in drag["bodies"] and drag["max_body"] is not None
    for body, v in drag["bodies"].items():
        assert v["slide_m"] == pytest.approx(0.3, abs=1e-6), body
        assert v["max_speed"] == pytest.approx(0.3 / (n - 1) * fps, rel=1e-6), body
    assert "pelvis 0.30 m (up to 0.60 m/s" in format_slide(drag, top=30)
    qpos[:, 2] += 0.5
    assert floor_slide(Motion.from_qpos(model, qpos, fps), model)["bodies"] == {}


def test_floor_slide_of_a_turn_is_the_arc_of_each_touching_point(model):
    """A quarter yaw turn about a vertical axis through the pelvis origin drags each touching point along an
    arc: its slide is r * pi/2, r its horizontal distance from the axis (60 chords: within 0.01 %)."""
    from standup.motion.authoring.checks import _lowest_local_point, floor_slide
    from standup.motion.kinematics import geom_lowest_z, robot_collision_geoms

    fps, n = 120.0, 61
    qpos = _lying(model, n)
    q0 = qpos[0, 3:7].copy()
    for t, a in enumerate(np.linspace(0.0, np.pi / 2, n)):  # the root turns about world z through its origin
        mujoco.mju_mulQuat(qpos[t, 3:7], np.array([np.cos(a / 2), 0.0, 0.0, np.sin(a / 2)]), q0)
    rep = floor_slide(Motion.from_qpos(model, qpos, fps), model)["bodies"]
    data = mujoco.MjData(model)
    data.qpos[:] = qpos[0]
    mujoco.mj_kinematics(model, data)
    geoms = robot_collision_geoms(model)
    touching = geoms[geom_lowest_z(model, data, geoms) < 0.01]
    radius = {}
    for g in touching:
        p = data.geom_xpos[g] + data.geom_xmat[g].reshape(3, 3) @ _lowest_local_point(model, data, g)
        body = model.body(model.geom_bodyid[g]).name
        radius[body] = max(radius.get(body, 0.0), float(np.linalg.norm(p[:2] - qpos[0, :2])))
    assert set(rep) == set(radius) and len(rep) >= 3
    for body, r in radius.items():
        assert rep[body]["slide_m"] == pytest.approx(r * np.pi / 2, rel=1e-4), body
