"""Hands kept on the floor by the motion synthesiser (standup/motion/authoring/hands.py, key-pose option ``hands``)
and what it changed in motions/roll_standup.csv."""

from __future__ import annotations

import copy

import numpy as np
import pytest

from standup.motion import load_motion
from standup.motion.authoring import hands
from standup.motion.authoring.checks import limb_support
from standup.motion.authoring.keyposes import Ctx, solve_keyposes
from standup.motion.authoring.synth import load_config
from standup.paths import MOTIONS

ROLL = MOTIONS / "keyposes_roll.yaml"


@pytest.fixture(scope="module")
def roll_keys(model):
    """The roll's key poses by name (solved) and the context they were solved in."""
    cfg = load_config(ROLL)
    ctx = Ctx.make(model, cfg["heading_deg"])
    keys, _ = solve_keyposes(ctx, cfg)
    return ctx, {spec["name"]: q for spec, q, _ in keys}


def test_segment_spots_slide_hold_and_release():
    a, b = np.zeros((2, 2)), np.array([[1.0, 2.0], [3.0, 4.0]])
    assert hands.segment_spots({"name": "p"}, a, b, 0.3) is None  # no option: the arms are interpolated
    slide = {"name": "p", "hands": "slide"}
    assert np.array_equal(hands.segment_spots(slide, a, b, 0.0), a)
    assert np.allclose(hands.segment_spots(slide, a, b, 0.5), b / 2)  # smootherstep(0.5) = 0.5
    assert np.allclose(hands.segment_spots(slide, a, b, 1.0), b)
    assert np.allclose(hands.segment_spots(dict(slide, hands_by=0.5), a, b, 0.5), b)  # arrived by half way
    release = {"name": "p", "hands": "release", "hands_by": 0.4}
    assert np.array_equal(hands.segment_spots(release, a, b, 0.4), a)  # held on the first pose's spots ...
    assert hands.segment_spots(release, a, b, 0.41) is None  # ... then let go
    with pytest.raises(ValueError, match=r"'p': hands_by: 1.5, expected a fraction in \(0, 1\]"):
        hands.segment_spots(dict(slide, hands_by=1.5), a, b, 0.5)


def test_place_hands_puts_each_hand_on_its_spot_moving_only_the_arms(roll_keys):
    """From the prone pose's arms (overhead) the solve brings the hands back onto the spots of the
    hands-and-knees pose: centre over the spot, lowest point on the floor; no other coordinate moves."""
    ctx, key = roll_keys
    target = key["hands_knees"]
    spots = hands.spots(ctx, target)
    q = target.copy()
    arms = np.concatenate([hands._arm_qadr(ctx, side) for side in hands.SIDES])
    q[arms] = key["prone"][arms]
    assert np.abs(hands.hand_error(ctx, q, spots)).max() > 0.3  # far off to begin with
    out, err = hands.place_hands(ctx, q, spots, damping=1e-4)
    assert err < 1e-3
    assert np.abs(hands.hand_error(ctx, out, spots)).max() < 1e-3
    others = np.setdiff1d(np.arange(len(q)), arms)
    assert np.array_equal(out[others], q[others])


def test_release_blends_the_arms_from_the_held_frame(roll_keys):
    ctx, key = roll_keys
    held, free = key["bear"], key["fold"]
    spec = {"name": "fold", "hands": "release", "hands_by": 0.5}
    arms = np.concatenate([hands._arm_qadr(ctx, side) for side in hands.SIDES])
    at_release, at_end = hands.release(ctx, held, free, spec, 0.5), hands.release(ctx, held, free, spec, 1.0)
    assert np.allclose(at_release[arms], held[arms]) and np.allclose(at_end[arms], free[arms])
    others = np.setdiff1d(np.arange(len(free)), arms)
    assert np.array_equal(at_release[others], free[others])  # only the arms are blended


def test_hold_out_of_reach_and_unknown_mode_are_errors(model):
    cfg = load_config(ROLL)
    far = copy.deepcopy(cfg)  # hands-and-knees keeping the prone pose's hands, stretched overhead: out of reach
    next(k for k in far["key_poses"] if k["name"] == "hands_knees")["hands"] = "hold"
    with pytest.raises(ValueError, match=r"key pose 'hands_knees': hands: hold leaves a hand \d+ mm off"):
        solve_keyposes(Ctx.make(model, far["heading_deg"]), far)
    bad = copy.deepcopy(cfg)
    next(k for k in bad["key_poses"] if k["name"] == "bear")["hands"] = "grab"
    with pytest.raises(ValueError, match="key pose 'bear': hands: 'grab', expected one of hold, slide, release"):
        solve_keyposes(Ctx.make(model, bad["heading_deg"]), bad)


def test_roll_keeps_its_centre_of_mass_over_its_limbs_from_the_front_on(model):
    """motions/roll_standup.csv from `prone` (2.0 s) on: the hands stay on the floor from `prone` to `fold`'s
    release, and while the limbs alone hold the body up its centre of mass is never more than 1 cm outside
    their support. Before the hands option the arms swung through the air from 2.58 to 2.9 s with the centre
    of mass 33 cm ahead of the knees, and the hands slid back under the pelvis at 3.95-4.8 s (9.6 cm outside)."""
    motion = load_motion("roll_standup", model)
    sup = limb_support(model, motion.qpos)
    late = np.arange(motion.num_frames) >= motion.frame_index(2.0)
    margin = sup["margin"][late & sup["limbs_only"]]
    assert len(margin) > 500 and np.nanmin(margin) > -0.01
    down = slice(motion.frame_index(2.0), motion.frame_index(4.9))
    assert sup["hand_down"][down].all()
