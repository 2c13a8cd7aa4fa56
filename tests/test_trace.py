"""standup.eval.trace / tools/trace.py: the policy beside its reference, by forward kinematics, on known states."""

import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from standup.eval.record import Rollout
from standup.eval.trace import format_table, step_indices, trace
from standup.sim.floor import FloorCfg
from standup.sim.robot import RobotCfg
from standup.sim.scene import RobotIndex, build_robot_model

ROOT = Path(__file__).resolve().parent.parent
DT = 0.016


@pytest.fixture(scope="module")
def g1():
    m = build_robot_model(FloorCfg(), RobotCfg())
    return m, RobotIndex.from_model(m, RobotCfg())


def rollout(qpos, ref_qpos) -> Rollout:
    T, N, nq = qpos.shape
    z = lambda *s: np.zeros((T, N) + s)  # noqa: E731
    return Rollout(t=np.arange(T) * DT, qpos=qpos, qvel=z(nq - 1), ref_qpos=ref_qpos, ctrl=z(29), torque=z(29),
                   pelvis_height=qpos[..., 2], uprightness=np.ones((T, N)), foot_pos=z(2, 3), foot_vel=z(2, 3),
                   max_penetration=z(), contact_count=np.zeros((T, N), int), terminated=np.zeros((T, N), bool),
                   phase=np.ones((T, N)), dt=DT, label="test")


def standing(g1, T=70, N=1):
    m, idx = g1
    return np.broadcast_to(idx.stand_qpos, (T, N, m.nq)).copy()


def test_a_policy_on_its_reference_is_zero_apart_and_reads_the_reference_pose(g1):
    m, idx = g1
    q = standing(g1)
    rows = trace(rollout(q, q.copy()), m, idx.pelvis_body, idx.foot_bodies, every=0.24)
    assert [round(w["t"], 3) for w in rows] == [0.0, 0.24, 0.48, 0.72, 0.96]  # steps of 16 ms: 15, 30, ... exactly
    for w in rows:
        assert w["pelvis_xy_dist"] == 0.0
        np.testing.assert_allclose(w["pol_pelvis"], idx.stand_qpos[:3], atol=1e-12)  # the root body is the pelvis
        assert w["pol_up"] == pytest.approx(w["ref_up"]) and w["pol_up"] > 0.99
        np.testing.assert_array_equal(w["pol_feet_z"], w["ref_feet_z"])
        assert (w["ref_feet_z"] > 0.0).all() and (w["ref_feet_z"] < 0.1).all()  # ankle origins a few cm up


def test_a_shifted_and_a_tipped_policy_read_as_such(g1):
    m, idx = g1
    ref = standing(g1, N=2)
    q = ref.copy()
    q[:, 0, :2] += [0.3, -0.4]  # world 0: the whole body 0.5 m away in the floor plane
    q[:, 1, 3:7] = [math.cos(math.pi / 4), math.sin(math.pi / 4), 0.0, 0.0]  # world 1: lying on its side (90 deg)
    r = rollout(q, ref)
    w0 = trace(r, m, idx.pelvis_body, idx.foot_bodies, world=0, every=0.5)[0]
    assert w0["pelvis_xy_dist"] == pytest.approx(0.5)
    np.testing.assert_allclose(w0["pol_com_xy"] - w0["ref_com_xy"], [0.3, -0.4], atol=1e-12)
    np.testing.assert_allclose(w0["pol_feet_z"], w0["ref_feet_z"], atol=1e-12)
    w1 = trace(r, m, idx.pelvis_body, idx.foot_bodies, world=1, every=0.5)[0]
    assert w1["pol_up"] == pytest.approx(0.5, abs=1e-9) and w1["pelvis_xy_dist"] == pytest.approx(0.0, abs=1e-12)
    x, y = idx.stand_qpos[:2]
    row = format_table([w0]).splitlines()[2]
    assert row.startswith(f"| 0.00 | {x + 0.3:+.2f} {y - 0.4:+.2f} ") and f"/ {x:+.2f} {y:+.2f} " in row and "| 0.50 |" in row


def test_steps_and_bad_input_named(g1):
    m, idx = g1
    t = np.arange(100) * DT
    assert step_indices(t, 0.5, start=0.2, end=1.2) == [12, 44, 75]  # nearest to 0.2, 0.7, 1.2 s
    assert step_indices(t, 10.0) == [0]
    with pytest.raises(ValueError, match="every=0 s must be > 0"):
        step_indices(t, 0.0)
    with pytest.raises(ValueError, match="start=2 s is after end=1 s"):
        step_indices(t, 0.1, start=2, end=1)
    q = standing(g1)
    with pytest.raises(IndexError, match="world 1 not in the rollout \\(it has 1\\)"):
        trace(rollout(q, q), m, idx.pelvis_body, idx.foot_bodies, world=1)
    with pytest.raises(ValueError, match="no reference"):
        trace(rollout(q, np.full_like(q, np.nan)), m, idx.pelvis_body, idx.foot_bodies)
    with pytest.raises(ValueError, match="qpos has 7 values, the model 36"):
        trace(rollout(q[..., :7], q[..., :7]), m, idx.pelvis_body, idx.foot_bodies)


def test_tool_prints_the_table_and_names_a_missing_file(g1, tmp_path):
    ref = standing(g1)
    q = ref.copy()
    q[:, 0, 0] += 0.25
    rollout(q, ref).save(tmp_path / "play")
    p = subprocess.run([sys.executable, "tools/trace.py", str(tmp_path / "play"), "--every", "0.5"], cwd=ROOT,
                       capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stderr
    lines = p.stdout.splitlines()
    assert "test, world 0 of 1, 70 steps of 0.016 s" in lines[0]
    assert len(lines) == 2 + 1 + 3 and lines[3].startswith("| 0.00 |") and "| 0.25 |" in lines[3]  # 0, 0.5, 1.0 s
    bad = subprocess.run([sys.executable, "tools/trace.py", str(tmp_path / "nope")], cwd=ROOT,
                         capture_output=True, text=True, timeout=120)
    assert bad.returncode == 2 and "no such file" in bad.stderr
