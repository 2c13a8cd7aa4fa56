"""Rolling without slipping (key-pose option no_slip, standup/motion/authoring/no_slip.py): the root's horizontal
path cancels the mean slide of the geoms on the floor, and the shipped roll travels as it rolls."""

from __future__ import annotations

import numpy as np
import pytest

from standup.motion import load_motion
from standup.motion.authoring.checks import slide_vectors
from standup.motion.authoring.no_slip import no_slip_steps, roll_without_slipping
from standup.motion.authoring.synth import load_config, synthesize
from standup.paths import MOTIONS


def lying(model, frames: int) -> np.ndarray:
    q = model.key_qpos[model.key("fallen").id].copy()
    return np.repeat(q[None], frames, axis=0)


def test_a_body_dragged_over_the_floor_is_held_where_it_lay(model):
    """Lying still while the root is pushed 1 cm a frame in x: everything on the floor slides 1 cm a step, and the
    pass moves the root back onto its first spot (an exact cancellation: a shift changes no contact)."""
    q = lying(model, 6)
    q[:, 0] += 0.01 * np.arange(6)
    _, vec, touching = slide_vectors(model, q)
    assert touching.any(axis=1).all()
    np.testing.assert_allclose(vec[touching], np.tile([0.01, 0.0], (int(touching.sum()), 1)), atol=1e-12)
    out, shift = roll_without_slipping(model, q, np.ones(5, bool))
    np.testing.assert_allclose(out[:, :2], np.repeat(q[:1, :2], 6, axis=0), atol=1e-12)
    np.testing.assert_allclose(shift[:, 0], -0.01 * np.arange(6), atol=1e-12)
    np.testing.assert_array_equal(out[:, 2:], q[:, 2:])  # height, orientation and joints untouched
    # only the marked steps: the first two corrected, the rest carried along by their shift
    out, shift = roll_without_slipping(model, q, np.array([1, 1, 0, 0, 0], bool))
    np.testing.assert_allclose(out[:, 0] - q[0, 0], [0, 0, 0, 0.01, 0.02, 0.03], atol=1e-12)
    with pytest.raises(ValueError, match="must mark the 5 frame steps"):
        roll_without_slipping(model, q, np.ones(6, bool))


def test_no_slip_steps_are_those_of_the_segments_ending_at_the_pose():
    specs = [{"name": "a"}, {"name": "b", "no_slip": True}, {"name": "c"}]
    t = np.arange(7) / 2.0  # 0, 0.5, ..., 3 s; key poses at 0, 1 and 3 s
    assert no_slip_steps(specs, np.array([0.0, 1.0, 3.0]), t).tolist() == [True, True, False, False, False, False]


def test_the_shipped_roll_travels_as_it_rolls(model):
    """motions/roll_standup.csv: over the roll (the segments ending at side and prone, 0-2 s) the geoms on the floor
    no longer slide on average; without the option the reference rolled in place and they slid 0.63 m together."""
    shipped = load_motion("roll_standup", model)
    cfg = load_config(MOTIONS / "keyposes_roll.yaml")
    assert [k["name"] for k in cfg["key_poses"] if k.get("no_slip")] == ["side", "prone"]
    _, vec, touching = slide_vectors(model, shipped.qpos[: int(2 * shipped.fps) + 1])
    mean = (vec * touching[..., None]).sum(axis=1) / np.maximum(touching.sum(axis=1), 1)[:, None]
    assert np.abs(mean).max() < 1e-6  # the CSV's rounding: 1e-4 cm
    for k in cfg["key_poses"]:
        k.pop("no_slip", None)
    in_place, _ = synthesize(cfg, model)
    _, vec0, touching0 = slide_vectors(model, in_place[: int(2 * shipped.fps) + 1])
    drift = ((vec0 * touching0[..., None]).sum(axis=1) / np.maximum(touching0.sum(axis=1), 1)[:, None]).sum(axis=0)
    assert np.linalg.norm(drift) == pytest.approx(0.631, abs=0.002)
    travel = shipped.qpos[int(2 * shipped.fps), :2] - in_place[int(2 * shipped.fps), :2]
    np.testing.assert_allclose(travel, -drift, atol=1e-4)  # the root went where the in-place roll dragged the body
    # nothing but the floor path changed: height, joints, and the orientation (a quaternion up to its sign)
    np.testing.assert_allclose(shipped.qpos[:, [2, *range(7, 36)]], in_place[:, [2, *range(7, 36)]], atol=1e-4)
    np.testing.assert_allclose(np.abs((shipped.qpos[:, 3:7] * in_place[:, 3:7]).sum(axis=1)), 1.0, atol=1e-6)
