"""Which reference a policy was trained on: the motion's preprocessing kept in its .npz, the record a
checkpoint keeps (standup.motion.provenance) and the comparison play/export/fine-tune make with it."""

import numpy as np
import pytest

from standup.motion import Motion, MotionFormatError, load_motion, provenance
from standup.motion.bones import file_sha256, read_bones_csv
from standup.paths import MOTIONS

DEFAULT_CSV = MOTIONS / "default_standup.csv"


@pytest.fixture(scope="module")
def default(model):
    return read_bones_csv(DEFAULT_CSV, model)[0]


def test_a_csv_motion_records_how_it_was_read(default):
    p = default.preprocessing
    assert p["reader"] == "bones_csv" and p["from"] == "default_standup.csv"
    assert p["height"] == "ground" and p["hand_carry_s"] == 0.0 and p["fps"] == default.fps
    assert p["sha256"] == file_sha256(DEFAULT_CSV) and len(p["sha256"]) == 16


def test_the_npz_keeps_the_preprocessing(default, tmp_path):
    loaded = Motion.load(default.save(tmp_path / "m.npz"))
    assert loaded.preprocessing == default.preprocessing
    np.testing.assert_array_equal(loaded.qpos, default.qpos)


def test_an_npz_with_bad_preprocessing_is_refused_by_name(default, tmp_path):
    ok = default.save(tmp_path / "m.npz")
    with np.load(ok) as z:
        data = {k: z[k] for k in z.files}
    for bad, why in (("{not json", "not JSON"), ("[1, 2]", "JSON object")):
        with open(tmp_path / "bad.npz", "wb") as f:
            np.savez(f, **{**data, "preprocessing": np.str_(bad)})
        with pytest.raises(MotionFormatError, match=f"'preprocessing'.*{why}"):
            Motion.load(tmp_path / "bad.npz")
    del data["preprocessing"]  # a file from before it was kept still loads
    with open(tmp_path / "old.npz", "wb") as f:
        np.savez(f, **data)
    assert Motion.load(tmp_path / "old.npz").preprocessing == {}


def test_an_npz_refuses_a_hand_carry_it_cannot_apply(default, tmp_path):
    path = default.save(tmp_path / "m.npz")
    with pytest.raises(MotionFormatError, match="hand_carry_s=0.1"):
        load_motion(str(path), hand_carry_s=0.1)


def test_the_same_reference_passes_and_each_change_is_named(default):
    record = provenance.signature(default)
    assert len(record["window_mean_qpos"]) == provenance.WINDOWS
    assert provenance.differences(record, default) == []
    same = Motion(default.qpos + 1e-5, default.qvel, default.fps, default.source, default.joint_names,
                  default.preprocessing)  # the last bits of another CPU's conversion
    assert provenance.differences(record, same) == []

    arm = default.qpos.copy()  # a right-arm joint moved by 0.3 rad over 0.25 s at 4.5 s
    i = int(4.5 * default.fps)
    arm[i:i + int(0.25 * default.fps), 7 + 22] += 0.3
    moved = Motion(arm, default.qvel, default.fps, default.source, default.joint_names, default.preprocessing)
    (d,) = provenance.differences(record, moved)
    assert d.startswith("qpos column 29 differs by") and "tolerance" in d
    t = float(d.split(" around ")[1].split(" s")[0])
    assert abs(t - 4.6) < default.duration / provenance.WINDOWS  # the window holding the change

    carried = Motion(default.qpos, default.qvel, default.fps, default.source, default.joint_names,
                     {**default.preprocessing, "hand_carry_s": 0.1})
    assert provenance.differences(record, carried) == ["hand_carry_s: 0.0 there, 0.1 here"]
    renamed = Motion(default.qpos, default.qvel, default.fps, default.source, default.joint_names,
                     {**default.preprocessing, "from": "copy.csv"})
    assert provenance.differences(record, renamed) == []  # the file's name is not the reference
    short = Motion(default.qpos[:-30], default.qvel[:-30], default.fps, default.source, default.joint_names,
                   default.preprocessing)
    assert provenance.differences(record, short)[0] == f"{default.num_frames} frames there, {short.num_frames} here"
    bare = Motion(default.qpos, default.qvel, default.fps, default.source, default.joint_names)  # an old .npz
    assert provenance.differences(record, bare) == []  # no preprocessing to compare: the qpos alone
    assert provenance.differences(record, Motion(moved.qpos, default.qvel, default.fps))[0].startswith("qpos column 29")


def test_a_checkpoint_without_a_record_says_so(default):
    assert provenance.check({"actor_state_dict": {}}, default) is None
    assert provenance.verdict({"infos": {"env_state": {"common_step_counter": 3}}}, default) == "not recorded"
    assert provenance.verdict(None, default) == "no policy"
    saved = {"infos": {"env_state": {"motion": provenance.signature(default)}}}
    assert provenance.verdict(saved, default) == "same"
    other = Motion(default.qpos, default.qvel, default.fps, default.source, default.joint_names,
                   {**default.preprocessing, "height": "balanced"})
    assert provenance.verdict(saved, other) == "differs: height: 'ground' there, 'balanced' here"
