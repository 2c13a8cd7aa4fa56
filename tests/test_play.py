"""tools/play.py and tools/compare.py on a tiny CPU rollout (an untrained policy)."""

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parent.parent


def run(*args, timeout=900):
    p = subprocess.run([sys.executable, *args], cwd=ROOT, capture_output=True, text=True, timeout=timeout)
    assert p.returncode == 0, p.stdout[-3000:] + p.stderr[-3000:]
    return p.stdout


def finite(x):
    return x is not None and math.isfinite(x)


def test_play_and_compare(tmp_path):
    ckpt = tmp_path / "train"
    run("tools/train.py", "device=cpu", "logger=jsonl", "agent.num_envs=2", "agent.num_steps_per_env=4",
        "agent.max_iterations=1", f"checkpoint_dir={ckpt}")
    a, b = tmp_path / "policy", tmp_path / "baseline"
    run("tools/play.py", f"checkpoint={ckpt}", "device=cpu", "floor=soft", "num_envs=2", f"out={a}", "snapshots=3",
        "label=untrained")
    run("tools/play.py", "checkpoint=none", "device=cpu", "floor=soft", f"out={b}", "video=false", "snapshots=0")
    for name in ("metrics.json", "rollout.npz", "height_uprightness.png", "contacts.png", "tracking_error.png",
                 "snapshots.png", "standup.mp4"):
        assert (a / name).stat().st_size > 0, name
    m = json.loads((a / "metrics.json").read_text())
    assert m["actions"] == "deterministic"
    assert m["label"] == "untrained" and m["floor"]["name"] == "soft" and m["num_worlds"] == 2
    k = m["metrics"]
    for key in ("rms_joint_error_rad", "final_pelvis_height_m", "max_pelvis_height_m", "final_uprightness",
                "max_uprightness", "max_penetration_mm", "energy_J", "peak_torque_ratio"):
        assert finite(k[key]), key
    assert k["max_pelvis_height_m"] >= k["final_pelvis_height_m"] and k["max_uprightness"] >= k["final_uprightness"]
    assert 0 <= k["final_uprightness"] <= 1 and 0 <= k["peak_torque_ratio"] <= 1 + 1e-6
    assert 0 < k["max_penetration_mm"] < 100 and k["contact_count_max"] >= 1
    lo, hi = m["summary"]["success_ci95"]
    assert 0 <= lo <= m["summary"]["success_rate"] <= hi <= 1
    table = run("tools/compare.py", str(a), str(b), "--paper")
    assert "untrained" in table and "reference_pd@soft" in table and "Final pelvis height" in table
    assert "0.792" in table  # the paper's complete-reward column

    # stochastic=true samples the action distribution: two worlds from the same start act differently;
    # start_frame=500 starts them from reference frame 500 instead of 0
    c = tmp_path / "sampled"
    run("tools/play.py", f"checkpoint={ckpt}", "device=cpu", "floor=soft", "num_envs=2", f"out={c}", "video=false",
        "snapshots=0", "plots=false", "stochastic=true", "start_frame=500")
    first, r = np.load(a / "rollout.npz"), np.load(c / "rollout.npz")
    same, sampled = first["ctrl"], r["ctrl"]
    assert np.allclose(same[:, 0], same[:, 1], atol=1e-4)  # mean actions, no reset noise: the same worlds
    assert np.abs(sampled[:, 0] - sampled[:, 1]).max() > 0.1
    m = json.loads((c / "metrics.json").read_text())
    assert m["actions"] == "stochastic" and m["label"].endswith("+stochastic+from_frame_500")
    assert np.allclose(r["phase"][0], 500 / (int(r["num_ref_frames"]) - 1))
    assert np.allclose(r["qpos"][0], r["ref_qpos"][0], atol=1e-5)  # the state of frame 500, no reset noise
    assert not np.allclose(r["qpos"][0], first["qpos"][0], atol=1e-2)  # not frame 0

    # expected=true: E[clip(mu + sigma eps)] per joint, which lies between 0 and clip(mu) on its side, so the first
    # step's PD targets sit between the reference and the mean action's (the joint-limit clamp keeps the order)
    e = tmp_path / "expected"
    run("tools/play.py", f"checkpoint={ckpt}", "device=cpu", "floor=soft", "num_envs=2", f"out={e}", "video=false",
        "snapshots=0", "plots=false", "expected=true")
    x = np.load(e / "rollout.npz")
    assert json.loads((e / "metrics.json").read_text())["actions"] == "expected"
    ref1 = first["ref_qpos"][1, 0, first["qpos_adr"]]  # index 1: the first action's targets (0: the reset state)
    mean_step, expected_step = first["ctrl"][1, 0] - ref1, x["ctrl"][1, 0] - ref1
    assert np.all(expected_step * mean_step >= -1e-7) and np.all(np.abs(expected_step) <= np.abs(mean_step) + 1e-4)
    assert np.abs(mean_step).max() - np.abs(expected_step).max() > 1e-3  # an untrained policy's std ~1: it shrinks


def test_stochastic_needs_a_policy():
    sys.path.insert(0, str(ROOT))
    from standup.jobs.play import run as play

    with pytest.raises(ValueError, match="stochastic=true uses the policy's action distribution"):
        play(checkpoint="none", stochastic=True, device="cpu")
    with pytest.raises(ValueError, match="expected=true uses the policy's action distribution"):
        play(checkpoint="none", expected=True, device="cpu")
    with pytest.raises(ValueError, match="give one of them"):
        play(checkpoint=str(ROOT / "policies" / "g1_soft_default.pt"), stochastic=True, expected=True, device="cpu")


def test_a_mistyped_play_key_names_the_nearest_one():
    from standup.cli.play import check_keys

    with pytest.raises(SystemExit, match=r"unknown key 'num_env'\. Did you mean 'num_envs'\?"):
        check_keys({"num_env": 4})
    with pytest.raises(SystemExit, match=r"unknown key 'zzz'\. \(standup-play --help"):  # nothing close: no guess
        check_keys({"zzz": 1})
    check_keys({"num_envs": 4, "env.floor.name": "hard"})  # known keys and env.* overrides pass


def test_the_expected_clipped_action_matches_sampling_and_tends_to_the_clipped_mean():
    import torch

    from standup.torch_math import expected_clipped_gaussian

    torch.manual_seed(0)
    mu = torch.tensor([-2.0, -1.0, -0.3, 0.0, 0.5, 1.0, 3.0])
    sigma = torch.tensor([0.8, 0.8, 0.3, 1.0, 0.8, 0.8, 0.5])
    sampled = (mu + sigma * torch.randn(400_000, mu.numel())).clamp(-1.0, 1.0).mean(0)
    assert torch.allclose(expected_clipped_gaussian(mu, sigma), sampled, atol=4e-3)
    assert expected_clipped_gaussian(torch.tensor(1.0), torch.tensor(0.8)) == pytest.approx(0.6824, abs=1e-4)
    assert torch.allclose(expected_clipped_gaussian(mu, torch.full_like(mu, 1e-5)), mu.clamp(-1, 1), atol=1e-5)
    assert torch.allclose(expected_clipped_gaussian(mu, sigma, clip=0.5),
                          (mu + sigma * torch.randn(400_000, mu.numel())).clamp(-0.5, 0.5).mean(0), atol=4e-3)
