"""tools/success_curve.py: the wall-clock of each iteration from the training log, the targets a point meets, and
its plays equal tools/play.py's."""

import json
import math
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from standup.eval.training_log import loop_seconds, process_seconds  # noqa: E402
from standup.jobs import success_curve as C  # noqa: E402


def row(it, age=None, n=None, collect=1.0, learn=0.5):
    r = {"iteration": it, "Perf/collection_time": collect, "Perf/learning_time": learn}
    if age is not None:
        r.update({"Perf/process_age": age, "Perf/process_iteration": n})
    return r


def write_stage(folder: Path, rows, num_envs=8, steps=3, checkpoints=()):
    folder.mkdir(parents=True)
    (folder / "metrics.jsonl").write_text("".join(json.dumps(r) + "\n" for r in rows))
    (folder / "config.yaml").write_text(f"agent:\n  num_envs: {num_envs}\n  num_steps_per_env: {steps}\n")
    for it in checkpoints:
        (folder / f"model_{it}.pt").write_bytes(b"x")
    return folder


def shipped_stage(folder: Path, rows) -> Path:
    """A stage folder holding the shipped g1_hard_default weights as model_<iteration>.pt for each row of its log."""
    folder.mkdir(parents=True)
    for r in rows:
        shutil.copyfile(ROOT / "policies" / "g1_hard_default.pt", folder / f"model_{r['iteration']}.pt")
    shutil.copyfile(ROOT / "policies" / "g1_hard_default.yaml", folder / "config.yaml")
    (folder / "metrics.jsonl").write_text("".join(json.dumps(r) + "\n" for r in rows))
    return folder


def test_process_seconds_add_each_earlier_process_up_to_its_last_iteration():
    # killed after iteration 3 (age 40 s), resumed from model_1.pt: iterations 2-3 again in a second process
    rows = [row(0, 20.0, 1), row(1, 25.0, 2), row(2, 30.0, 3), row(3, 40.0, 4), row(2, 15.0, 1), row(3, 18.0, 2)]
    assert process_seconds(rows) == {0: 20.0, 1: 25.0, 2: 40.0 + 15.0, 3: 40.0 + 18.0}
    assert loop_seconds(rows) == {0: 1.5, 1: 3.0, 2: 4.5, 3: 6.0}  # the loop counts the kept iterations once
    # a resume right after a checkpoint: the iterations go on, the process count restarts
    rows = [row(0, 20.0, 1), row(1, 25.0, 2), row(2, 9.0, 1)]
    assert process_seconds(rows) == {0: 20.0, 1: 25.0, 2: 34.0}
    assert process_seconds([row(0, 20.0, 1), row(1)]) is None  # a log of an older version: no process times


def test_a_pipeline_clock_chains_its_stages_in_the_order_given(tmp_path):
    run = tmp_path / "cell_seed1"
    hard = write_stage(run / "g1_hard", [row(0, 30.0, 1), row(1, 32.0, 2)], num_envs=8, steps=3)
    soft = write_stage(run / "g1_soft", [row(0, 10.0, 1), row(1, 11.0, 2)], num_envs=4, steps=5)
    other = write_stage(tmp_path / "old_seed1" / "g1_hard", [row(0), row(1)], num_envs=2, steps=2)
    t = C.pipeline_timelines([hard, soft, other])
    assert t[hard][1] == {"wall_s": 32.0, "loop_s": 3.0, "samples": 48}
    assert t[soft][0] == {"wall_s": 42.0, "loop_s": 4.5, "samples": 48 + 20}  # soft starts where hard ended
    assert t[soft][1] == {"wall_s": 43.0, "loop_s": 6.0, "samples": 48 + 40}
    assert t[other][1] == {"wall_s": None, "loop_s": 3.0, "samples": 8}  # another pipeline, from zero


def test_stage_checkpoints_take_last_and_name_the_missing(tmp_path):
    stage = write_stage(tmp_path / "r" / "g1_hard", [row(0)], checkpoints=(0, 25, 50))
    assert [i for i, _ in C.stage_checkpoints(stage)] == [0, 25, 50]
    assert [i for i, _ in C.stage_checkpoints(stage, ["25", "last"])] == [25, 50]
    assert [i for i, _ in C.stage_checkpoints(stage, ["g1_hard:0", "g1_soft:30", "g1_hard:last"])] == [0, 50]
    assert C.stage_checkpoints(stage, ["g1_soft:last"]) == []  # nothing named for this stage: its clock only
    with pytest.raises(FileNotFoundError, match=r"iteration\(s\) \[30\]; it has \[0, 25, 50\]"):
        C.stage_checkpoints(stage, [30])


def test_two_runs_of_one_name_are_refused(tmp_path):
    a = write_stage(tmp_path / "x" / "cell_seed1" / "g1_hard", [row(0)], checkpoints=(0,))
    b = write_stage(tmp_path / "y" / "cell_seed1" / "g1_hard", [row(0)], checkpoints=(0,))
    with pytest.raises(ValueError, match="two runs are both named 'cell_seed1'"):
        C.curve([a, b], device="cpu", log=None)


def point(h, up, rate, stand=0.78):
    return {"deterministic": {"final_pelvis_height_m": h, "stand_height_m": stand, "final_uprightness": up},
            "noisy": {"rate": rate}}


def test_a_point_stands_only_where_it_meets_every_target():
    t = C.StandingTargets()
    assert C.stands(point(0.77, 0.99, 0.99), t)
    assert not C.stands(point(0.75, 0.99, 1.0), t)  # 0.03 m below the standing height
    assert not C.stands(point(0.78, 0.97, 1.0), t)  # leaning
    assert not C.stands(point(0.78, 1.0, 0.985), t)  # too few noisy worlds
    assert not C.stands(point(None, None, 1.0), t)  # the noise-free world left no final value


def test_the_curve_plays_a_checkpoint_as_play_does_and_resumes(tmp_path, monkeypatch):
    from standup.jobs import play

    # the same weights twice: a second rollout in the same env sees what the first saw
    stage = shipped_stage(tmp_path / "shipped_seed1" / "g1_hard", [row(700, 290.0, 1), row(719, 300.0, 2)])
    out = tmp_path / "curve"
    res = C.curve([stage], num_envs=3, device="cpu", steps=40, out=out, log=None)
    first, p = res["points"]
    assert p["iteration"] == 719 and p["floor"] == "hard" and p["wall_s"] == 300.0 and p["samples"] == 2 * 4096 * 24
    assert first["wall_s"] == 290.0 and {k: first[k] for k in ("noisy", "deterministic")} == \
        {k: p[k] for k in ("noisy", "deterministic")}
    noisy = play.run(checkpoint=str(stage / "model_719.pt"), num_envs=3, device="cpu", noise="train", steps=40,
                     video=False, snapshots=0, plots=False, out=str(tmp_path / "p1"))
    clean = play.run(checkpoint=str(stage / "model_719.pt"), num_envs=1, device="cpu", steps=40, video=False,
                     snapshots=0, plots=False, out=str(tmp_path / "p2"))
    assert p["noisy"]["mean_final_pelvis_height_m"] == pytest.approx(noisy["metrics"]["final_pelvis_height_m"], abs=1e-6)
    assert p["noisy"]["successes"] == noisy["summary"]["successes"]
    assert p["deterministic"]["final_pelvis_height_m"] == pytest.approx(clean["metrics"]["final_pelvis_height_m"],
                                                                       abs=1e-6)
    assert p["deterministic"]["final_uprightness"] == pytest.approx(clean["metrics"]["final_uprightness"], abs=1e-6)
    # the noisy worlds start apart (reset noise): their mean is not the noise-free world's height
    assert not math.isclose(p["noisy"]["mean_final_pelvis_height_m"], p["deterministic"]["final_pelvis_height_m"],
                            abs_tol=1e-4)

    monkeypatch.setattr(C, "play_point", lambda *a, **k: pytest.fail("a point in the file was played again"))
    assert C.curve([stage], num_envs=3, device="cpu", steps=40, out=out, log=None)["points"] == [first, p]
    with pytest.raises(ValueError, match="other settings.*num_envs"):
        C.curve([stage], num_envs=4, device="cpu", steps=40, out=out, log=None)


def test_an_expected_action_curve_plays_as_play_does_and_keeps_its_points_apart(tmp_path):
    from standup.jobs import play

    stage = shipped_stage(tmp_path / "shipped_seed1" / "g1_hard", [row(719, 300.0, 1)])
    out = tmp_path / "curve"
    (p,) = C.curve([stage], num_envs=2, device="cpu", steps=30, out=out, log=None, expected=True)["points"]
    clean = play.run(checkpoint=str(stage / "model_719.pt"), num_envs=1, device="cpu", steps=30, video=False,
                     snapshots=0, plots=False, out=str(tmp_path / "p"), expected=True)
    mean = play.run(checkpoint=str(stage / "model_719.pt"), num_envs=1, device="cpu", steps=30, video=False,
                    snapshots=0, plots=False, out=str(tmp_path / "m"))
    h = p["deterministic"]["final_pelvis_height_m"]
    assert h == pytest.approx(clean["metrics"]["final_pelvis_height_m"], abs=1e-6)
    assert not math.isclose(h, mean["metrics"]["final_pelvis_height_m"], abs_tol=1e-4)  # another action
    with pytest.raises(ValueError, match="other settings.*actions"):  # a mean-action curve does not reuse them
        C.curve([stage], num_envs=2, device="cpu", steps=30, out=out, log=None)


def test_the_tool_writes_table_and_plot_and_names_bad_input(tmp_path):
    run = lambda *a: subprocess.run([sys.executable, "tools/success_curve.py", *a], cwd=ROOT, capture_output=True,
                                    text=True, timeout=300)
    p = run(str(tmp_path / "nowhere"))
    assert p.returncode != 0 and "not a folder" in p.stderr
    stage = write_stage(tmp_path / "r" / "g1_hard", [row(0)])
    p = run(str(stage))
    assert p.returncode != 0 and "no model_<iteration>.pt checkpoints" in p.stderr
    p = run(str(stage), "--iterations", "ten")
    assert p.returncode != 0 and "iteration numbers or 'last'" in p.stderr
    p = run(str(stage), "--iterations", "g1_hard:x")
    assert p.returncode != 0 and "'g1_hard:x'" in p.stderr
    # a finished curve: the tool replots it without playing (every point is in the file)
    stage = shipped_stage(tmp_path / "s_seed1" / "g1_hard", [row(719, 300.0, 720)])
    out = tmp_path / "curve"
    settings = C.play_settings([stage], 5, 0, None, None, "cpu")
    ckpt = stage / "model_719.pt"
    pt = {"pipeline": "s_seed1", "stage": "g1_hard", "iteration": 719, "checkpoint": f"{ckpt}:{ckpt.stat().st_size}",
          "wall_s": 300.0, "loop_s": 1.5, "samples": 98304, "floor": "hard", "stands": True,
          "noisy": {"successes": 5, "worlds": 5, "rate": 1.0, "ci95": [0.57, 1.0], "mean_final_pelvis_height_m": 0.78},
          "deterministic": {"final_pelvis_height_m": 0.781, "stand_height_m": 0.782, "final_uprightness": 0.999}}
    C.save_points(out / C.RESULT, settings, [pt])
    p = run(str(stage), "--num-envs", "5", "--device", "cpu", "--out", str(out))
    assert p.returncode == 0, p.stderr
    table = (out / "success_curve.md").read_text()
    assert "| s_seed1 | g1_hard (hard) | 719 | 0.1 | 300 | 2 | 5/5 = 100.0 % [57.0, 100.0] | 0.781 / 0.782 m / 0.999 | yes |" \
        in table
    assert "- s_seed1: g1_hard iteration 719, 300 s of process wall-clock, 0.1 M samples" in table
    assert (out / "success_curve.png").stat().st_size > 0
    # two curves (other calls, other sessions) in one table; a run in both is refused
    done = json.loads((out / "success_curve.json").read_text())
    other = json.loads(json.dumps(done).replace("s_seed1", "t_seed1"))
    other["points"][0]["stands"], other["time_to_standing"]["t_seed1"] = False, None
    # a point where none stood, with the lower bound an older wilson_interval rounded to 2e-19 (plotted, not refused)
    other["points"][0]["noisy"].update(successes=0, rate=0.0, ci95=[2.168404344971009e-19, 0.434])
    (tmp_path / "other.json").write_text(json.dumps(other))
    p = run("--from-json", str(out / "success_curve.json"), str(tmp_path / "other.json"), "--out", str(tmp_path / "both"))
    assert p.returncode == 0, p.stderr
    both = (tmp_path / "both" / "success_curve.md").read_text()
    assert "| s_seed1 | g1_hard (hard) | 719 |" in both and "| t_seed1 | g1_hard (hard) | 719 |" in both
    assert "- t_seed1: does not stand at any point played" in both
    assert "| t_seed1 | g1_hard (hard) | 719 | 0.1 | 300 | 2 | 0/5 = 0.0 % [0.0, 43.4] |" in both
    assert (tmp_path / "both" / "success_curve.png").stat().st_size > 0
    p = run("--from-json", str(out / "success_curve.json"), str(out / "success_curve.json"), "--out", str(tmp_path / "b"))
    assert p.returncode != 0 and "run 's_seed1' is in curve 1 and curve 2" in p.stderr
    p = run(str(stage), "--from-json", str(out / "success_curve.json"))
    assert p.returncode != 0 and "not both" in p.stderr
