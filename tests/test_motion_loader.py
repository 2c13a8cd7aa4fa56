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
from standup.motion.bones import euler_xyz_to_quat, write_bones_csv
from standup.motion.kinematics import finite_difference_qvel, floor_clearance, quat_mul, quat_to_euler_xyz
from standup.paths import ROOT, SHARED_REFERENCE
from standup.sim.scene import RobotIndex

REAL = SHARED_REFERENCE / "stand_up_lying_R_002__A475_new.csv"
needs_real = pytest.mark.skipif(not REAL.is_file(), reason=f"{REAL} not present")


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


def add_to_cell(header, rows, row, name, delta):
    rows[row][header.index(name)] = repr(float(rows[row][header.index(name)]) + delta)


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


def test_writer_puts_a_half_turn_at_plus_180(tmp_path, model):
    # (+-0, +-1, +-0, +-0) are all the same half turn about x; the signs of the zeros pick +180 or -180 in
    # atan2 (here (-0, 1, -0, 0) gives -180), so the writer folds the root angles into (-180, 180]
    half_turns = np.array([[w, x, y, z] for w in (0.0, -0.0) for x in (1.0, -1.0) for y in (0.0, -0.0)
                           for z in (0.0, -0.0)])
    assert set(np.abs(np.degrees(quat_to_euler_xyz(half_turns))[:, 0])) == {180.0}
    q = np.tile(model.qpos0, (len(half_turns), 1))
    q[:, 2] = 0.1
    q[:, 3:7] = half_turns
    path = write_bones_csv(tmp_path / "half_turn.csv", q, RobotIndex.from_model(model).joint_names)
    header, rows = read_rows(path)
    rx = np.array([float(r[header.index("root_rotateX")]) for r in rows])
    np.testing.assert_array_equal(rx, 180.0)
    back = read_bones_csv(path, model, align=False, height="none", check_unit_heuristics=False)[0]
    np.testing.assert_allclose(np.abs(np.sum(back.qpos[:, 3:7] * q[:, 3:7], axis=1)), 1.0, atol=1e-12)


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
    ("root_radians", lambda h, r: scale_columns(h, r, ["root_rotateX", "root_rotateY", "root_rotateZ"], np.pi / 180),
     ["root rotation looks like radians", "column 'root_rotate", "data row"]),
    ("root_mm", lambda h, r: scale_columns(h, r, ["root_translateX", "root_translateY", "root_translateZ"], 10.0),
     ["root translation looks like mm", "column 'root_translate", "data row"]),
    ("pos_spike", lambda h, r: add_to_cell(h, r, 300, "root_translateX", 30.0),
     ["root translation jumps", "'root_translateX'", "data rows 299 and 300"]),
    ("rot_spike", lambda h, r: add_to_cell(h, r, 400, "root_rotateZ", 45.0),
     ["root rotation jumps", "'root_rotateZ'", "data rows 399 and 400"]),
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
    with pytest.raises(MotionFormatError, match=r"qvel must have shape \(T, 29\) \(qpos has 30 columns\)"):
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


def test_shipped_motions_pass_the_root_checks(model):
    for name, path in shipped_motions().items():
        if path.suffix == ".csv":
            assert read_bones_csv(path, model)[0].num_frames > 100, name


def test_non_motion_csv_is_not_quoted(tmp_path, model):
    secret = tmp_path / "notes.csv"
    secret.write_text("user,password\nroot,hunter2\nalice,s3cret\n")
    with pytest.raises(MotionFormatError) as err:
        load_motion(str(secret), model)
    msg = str(err.value)
    assert "not a BONES-SEED motion CSV" in msg and str(secret) in msg
    for content in ("user", "password", "hunter2", "alice", "s3cret"):
        assert content not in msg.replace(str(secret), ""), msg


def test_binary_file_is_not_a_text_csv(tmp_path, model):
    blob = tmp_path / "blob.csv"
    blob.write_bytes(bytes(range(256)) * 4)
    with pytest.raises(MotionFormatError, match="not a text CSV: " + str(blob)):
        load_motion(str(blob), model)
    blob.write_bytes(b"Frame,root_translateX\n0,\x001\n")  # NUL bytes in otherwise valid UTF-8
    with pytest.raises(MotionFormatError, match="not a text CSV"):
        load_motion(str(blob), model)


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
