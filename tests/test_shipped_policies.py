"""The policies in policies/ stand the robot up on Warp's CPU device, as they did on the GPU they
were trained on (policies/README.md): a fresh clone can play them without training."""

import json
import subprocess
import sys
from pathlib import Path

import pytest
from omegaconf import OmegaConf

ROOT = Path(__file__).resolve().parent.parent
POLICIES = ROOT / "policies"
STAND_HEIGHT = 0.7823  # the `stand` keyframe's pelvis height (assets/g1/g1.xml)


def play(tmp_path, *args):
    out = tmp_path / "play"
    cmd = [sys.executable, "tools/play.py", "device=cpu", f"out={out}", "video=false", "snapshots=0", "plots=false", *args]
    p = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=900, check=False)
    assert p.returncode == 0, p.stdout[-3000:] + p.stderr[-3000:]
    return json.loads((out / "metrics.json").read_text())


def shipped_config(name):
    """policies/<name>.pt is small weights only (tools/ship_policy.py, no optimiser state); its config."""
    import torch

    pt = POLICIES / f"{name}.pt"
    assert pt.stat().st_size < 4e6
    saved = torch.load(pt, map_location="cpu", weights_only=False)
    assert "optimizer_state_dict" not in saved and {"actor_state_dict", "critic_state_dict"} <= set(saved)
    return OmegaConf.load(POLICIES / f"{name}.yaml")


@pytest.mark.parametrize("name", ["g1_hard_default", "g1_soft_default", "ablation_track_only_soft"])
def test_shipped_files_are_small_weights_with_their_config(name):
    task = shipped_config(name)
    assert task.task_name == name.removesuffix("_default") and task.env.motion == "default"


def test_default_play_is_the_shipped_soft_policy_and_it_stands(tmp_path):
    m = play(tmp_path, "floor=soft")  # no checkpoint= : policies/g1_soft_default.pt
    assert m["label"] == "g1_soft@soft"
    k = m["metrics"]
    assert abs(k["final_pelvis_height_m"] - STAND_HEIGHT) < 0.03, k["final_pelvis_height_m"]
    assert k["final_uprightness"] > 0.98 and k["completion_rate"] == 1.0 and k["success_rate"] == 1.0
    assert k["max_penetration_mm"] > 10  # the soft floor really yields under the robot
    assert m["reference_vs_training"] == "same"  # the checkpoint's record of its reference (motion.provenance)


def test_shipped_default_pair_observes_the_last_action_without_delay():
    """Retrained after the last-action fix (2026-12-21): both observe a_{t-1} (the term's default, delay 0)."""
    for name in ("g1_hard_default", "g1_soft_default"):
        task = shipped_config(name)
        assert "delay" not in task.env.observations.policy.terms.last_action.params, name
        assert task.agent.num_envs == 4096, name
    assert shipped_config("g1_hard_default").agent.max_iterations == 720
    assert shipped_config("g1_soft_default").agent.max_iterations == 100


def test_shipped_robust_pair_is_the_staged_recipe_with_a_proprioceptive_actor():
    """g1_hard_proprio_default: g1_hard with obs=proprio, 720 iterations; g1_robust_default: g1_robust fine-tuned from
    it for the task's 800 (policies/README.md); neither actor observes root height, world position or velocity."""
    from standup.jobs.train import to_task

    hard, robust = shipped_config("g1_hard_proprio_default"), shipped_config("g1_robust_default")
    assert (hard.task_name, hard.obs, hard.agent.max_iterations) == ("g1_hard", "proprio", 720)
    assert (robust.task_name, robust.agent.max_iterations) == ("g1_robust", 800)
    assert robust.init_checkpoint.endswith("proprio_hard") and robust.seed == hard.seed == 1
    for cfg in (hard, robust):
        actor = to_task(cfg).env.observations["policy"].terms
        assert {"gravity", "joint_pos", "last_action"} <= set(actor) and not {"qpos", "qvel"} & set(actor), list(actor)


def test_shipped_robust_policy_stands_on_a_randomised_soft_world(tmp_path):
    """play.py keeps g1_robust's randomisation at its full ranges (floor, friction, masses, gains, latency, heading,
    pushes): the one world of seed 0 stands (0.757 m, uprightness 0.994 here; policies/README.md)."""
    m = play(tmp_path, f"checkpoint={POLICIES / 'g1_robust_default.pt'}", "floor=soft")
    k = m["metrics"]
    assert m["label"] == "g1_robust@soft" and m["reference_vs_training"] == "same"
    assert abs(k["final_pelvis_height_m"] - STAND_HEIGHT) < 0.04, k["final_pelvis_height_m"]
    assert k["final_uprightness"] > 0.98 and k["success_rate"] == 1.0, k


def test_shipped_hard_policy_stands_leaning_on_hard_floor(tmp_path):
    """g1_hard_default (4096 worlds, 720 iterations, seed 1) stands on the hard floor with the pelvis
    pitched ~20 degrees (final uprightness 0.970 here, policies/README.md): a success (>= 0.95), short of
    the 0.98 its soft stage reaches; the soft fine-tune straightens it."""
    m = play(tmp_path, f"checkpoint={POLICIES / 'g1_hard_default.pt'}", "floor=hard")
    k = m["metrics"]
    assert m["label"] == "g1_hard@hard"
    assert abs(k["final_pelvis_height_m"] - STAND_HEIGHT) < 0.03, k["final_pelvis_height_m"]
    assert 0.95 <= k["final_uprightness"] < 0.99 and k["success_rate"] == 1.0, k["final_uprightness"]


def test_shipped_ablation_falls_with_its_mean_action_and_stands_with_sampled_actions(tmp_path):
    """Table II's tracking-only column: the mean action follows the reference up, then falls once it
    ends; the same policy with its training-time action noise stays up (policies/README.md)."""
    ckpt = f"checkpoint={POLICIES / 'ablation_track_only_soft.pt'}"
    k = play(tmp_path / "mean", ckpt, "floor=soft")["metrics"]
    assert k["max_pelvis_height_m"] > 0.7 and k["final_pelvis_height_m"] < 0.3 and k["success_rate"] == 0.0
    m = play(tmp_path / "sampled", ckpt, "floor=soft", "stochastic=true", "num_envs=4")
    assert m["actions"] == "stochastic" and m["summary"]["successes"] >= 3, m["summary"]


# ------------------------------------------------- the authors' clip (its checkpoints ship, the CSV may not)

CLIP = {"bones_bal_rsi_g1_hard": ("g1_hard", 1047), "bones_bal_rsi_g1_soft": ("g1_soft", 6)}


@pytest.mark.parametrize("name", sorted(CLIP))
def test_clip_policies_are_small_and_keep_their_training_setup(name):
    """Reference-state initialisation in the hard stage only (the whole balanced clip, 1047 frames);
    the soft stage fine-tunes it from the paper's first 6 frames (policies/README.md)."""
    task_name, start_frames = CLIP[name]
    task = shipped_config(name)
    assert task.task_name == task_name and task.env.motion.endswith("bones_balanced.npz")
    assert task.env.events.start_frame.params.start_frames == start_frames


def test_play_names_a_training_motion_that_is_not_here(tmp_path):
    from standup.jobs.play import build_task

    cfg = OmegaConf.load(POLICIES / "bones_bal_rsi_g1_soft.yaml")
    cfg.env.motion = str(tmp_path / "clip_bal.npz")  # absent, as on a fresh clone
    OmegaConf.save(cfg, tmp_path / "policy.yaml")
    with pytest.raises(FileNotFoundError, match=r"trained on motion .*clip_bal\.npz.*give motion="):
        build_task(tmp_path / "policy.yaml", {})
    assert build_task(tmp_path / "policy.yaml", {"motion": "default"}).env.motion == "default"


def test_clip_policy_stands_on_the_authors_clip(tmp_path):
    """The shipped soft policy on the clip it was trained on, read from ../shared/reference."""
    from standup.paths import SHARED_REFERENCE

    clip = SHARED_REFERENCE / "stand_up_lying_R_002__A475_new.csv"
    if not clip.is_file():
        pytest.skip(f"{clip} not present (the BONES-SEED licence keeps it out of the project)")
    m = play(tmp_path, f"checkpoint={POLICIES / 'bones_bal_rsi_g1_soft.pt'}", f"motion={clip}",
             "env.motion_height=balanced", "floor=soft")
    k = m["metrics"]
    assert abs(k["final_pelvis_height_m"] - STAND_HEIGHT) < 0.03, k["final_pelvis_height_m"]
    assert k["final_uprightness"] > 0.98 and k["completion_rate"] == 1.0 and k["success_rate"] == 1.0
    assert m["reference_vs_training"] == "same"


@pytest.mark.parametrize("name", ["g1_hard_default", "g1_soft_default", "ablation_track_only_soft",
                                  "bones_bal_rsi_g1_hard", "bones_bal_rsi_g1_soft", "g1_hard_proprio_default",
                                  "g1_robust_default"])
def test_shipped_policies_record_the_reference_they_track(name, model):
    """Each shipped checkpoint keeps its reference's record: the default motion, or the authors' clip read with
    height=balanced and the arm fix solved frame by frame (hand_carry_s 0), which the carried fix is not."""
    import torch

    from standup.motion import load_motion, provenance
    from standup.paths import SHARED_REFERENCE

    saved = torch.load(POLICIES / f"{name}.pt", map_location="cpu", weights_only=True)
    record = provenance.recorded(saved)
    if not name.startswith("bones"):
        assert record["preprocessing"]["height"] == "ground"
        assert provenance.check(saved, load_motion("default", model)) == []
        assert provenance.check(saved, load_motion("roll_standup", model))  # another motion is named
        return
    clip = SHARED_REFERENCE / "stand_up_lying_R_002__A475_new.csv"
    if not clip.is_file():
        pytest.skip(f"{clip} not present (the BONES-SEED licence keeps it out of the project)")
    assert record["preprocessing"]["height"] == "balanced" and record["preprocessing"]["hand_carry_s"] == 0.0
    carried = load_motion(str(clip), model, height="balanced", hand_carry_s=0.1)
    assert provenance.check(saved, carried) == ["hand_carry_s: 0.0 there, 0.1 here"]
    carried.preprocessing["hand_carry_s"] = 0.0  # the same settings claimed: the arm's swing still shows
    (d,) = provenance.check(saved, carried)
    assert d.startswith("qpos column") and int(d.split()[2]) >= 7 + 22, d  # a right-arm joint
