"""Small tools: the jsonl log writer, tools/run_summary.py, ship_policy.py, side_by_side.py, convert_motion.py and
quickstart.py (the study machinery: tests/test_study.py)."""

import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
import torch

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))


def tool(*args):
    return subprocess.run([sys.executable, *args], cwd=ROOT, capture_output=True, text=True, timeout=120, check=False)


def test_jsonl_writer_writes_a_row_when_a_checkpoint_is_saved(tmp_path):
    from standup.logwriter import JsonlLogWriter

    w = JsonlLogWriter(str(tmp_path))
    w.add_scalar("Train/mean_reward", 1.5, 0)
    w.add_scalar("Train/mean_reward", 2.5, 1)  # iteration 0's row goes out when iteration 1 starts
    assert len((tmp_path / "metrics.jsonl").read_text().splitlines()) == 1
    w.save_model("model_1.pt", 1)  # a run killed right after this checkpoint keeps iteration 1's row
    rows = [json.loads(r) for r in (tmp_path / "metrics.jsonl").read_text().splitlines()]
    assert rows == [{"iteration": 0, "Train/mean_reward": 1.5}, {"iteration": 1, "Train/mean_reward": 2.5}]


def test_run_summary_prints_every_nth_and_the_last_row(tmp_path):
    lines = [json.dumps({"iteration": i, "Train/mean_reward": float(i), "Perf/total_fps": 100.0}) for i in range(7)]
    (tmp_path / "metrics.jsonl").write_text("\n".join(lines) + "\n")
    p = tool("tools/run_summary.py", str(tmp_path), "--every", "3", "--keys", "Train/mean_reward", "Episode/x")
    assert p.returncode == 0, p.stderr
    body = [line for line in p.stdout.splitlines() if line.startswith("| ") and not line.startswith("| iter")]
    assert [line.split("|")[1].strip() for line in body] == ["0", "3", "6"]
    assert body[-1].split("|")[2].strip() == "6" and body[-1].split("|")[3].strip() == "-"
    assert "7 iterations, mean 100 policy steps/s" in p.stdout


def test_run_summary_reads_tensorboard_logs(tmp_path):
    from torch.utils.tensorboard import SummaryWriter

    w = SummaryWriter(str(tmp_path))  # what rsl_rl's default logger writes into the run folder
    for i in range(5):
        w.add_scalar("Train/mean_reward", 10.0 + i, i)
        w.add_scalar("Episode/final_pelvis_height", 0.1 * i, i)
    w.close()
    p = tool("tools/run_summary.py", str(tmp_path), "--every", "2", "--keys", "Train/mean_reward",
             "Episode/final_pelvis_height")
    assert p.returncode == 0, p.stderr
    body = [line.split("|") for line in p.stdout.splitlines() if line.startswith("| ") and not line.startswith("| iter")]
    assert [(r[1].strip(), r[2].strip(), r[3].strip()) for r in body] == [("0", "10", "0"), ("2", "12", "0.2"),
                                                                           ("4", "14", "0.4")]


def test_run_summary_names_a_bad_file(tmp_path):
    p = tool("tools/run_summary.py", str(tmp_path))
    assert p.returncode != 0 and "no metrics file" in p.stderr and "TensorBoard" in p.stderr
    (tmp_path / "metrics.jsonl").write_text('{"iteration": 0}\nnot json\n')
    p = tool("tools/run_summary.py", str(tmp_path))
    assert p.returncode != 0 and "metrics.jsonl:2 is not JSON" in p.stderr


def test_run_summary_segments_give_each_command_of_a_resumed_run_its_rate(tmp_path):
    """Killed at iteration 4, resumed from model_2.pt (iterations 3-4 logged twice), then alone on the card:
    two commands, each rate the median without its first (compiling) iteration."""
    def row(i, fps, sec):
        return json.dumps({"iteration": i, "Perf/total_fps": fps, "Perf/collection_time": sec - 0.1,
                           "Perf/learning_time": 0.1})
    first = [row(0, 10.0, 90.0)] + [row(i, 100.0 + i, 2.0) for i in range(1, 5)]     # median of 101-104: 102.5
    second = [row(3, 20.0, 80.0)] + [row(i, 300.0, 0.5) for i in range(4, 8)]
    (tmp_path / "metrics.jsonl").write_text("\n".join(first + second) + "\n")
    p = tool("tools/run_summary.py", str(tmp_path), "--segments")
    assert p.returncode == 0, p.stderr
    body = [[c.strip() for c in line.split("|")[1:-1]] for line in p.stdout.splitlines()
            if line.startswith("| ") and not line.startswith("| command")]
    assert body == [["1", "0-4", "102", "2.000"], ["2", "3-7", "300", "0.500"]]
    from torch.utils.tensorboard import SummaryWriter

    SummaryWriter(str(tmp_path / "tb")).close()
    p = tool("tools/run_summary.py", str(tmp_path / "tb"), "--segments")
    assert p.returncode != 0 and "--segments needs metrics.jsonl" in p.stderr


def test_run_summary_names_runs_apart_by_their_parent_folders(tmp_path):
    sys.path.insert(0, str(ROOT / "tools"))
    from run_summary import run_names

    a, b = tmp_path / "w4096_seed1" / "g1_hard", tmp_path / "w8192_seed1" / "g1_hard"
    soft = tmp_path / "w4096_seed1" / "g1_soft"
    for d in (a, b, soft):
        d.mkdir(parents=True)
    assert run_names([a, soft]) == ["g1_hard", "g1_soft"]
    assert run_names([a, b]) == ["w4096_seed1/g1_hard", "w8192_seed1/g1_hard"]
    (b / "metrics.jsonl").write_text("")
    assert run_names([a, b / "metrics.jsonl"]) == ["w4096_seed1/g1_hard", "w8192_seed1/g1_hard"]


def test_run_summary_x_axes_chain_stages_or_overlay_runs():
    sys.path.insert(0, str(ROOT / "tools"))
    from run_summary import x_axes

    runs = [("hard", [{"iteration": i} for i in range(3)]), ("soft", [{"iteration": i} for i in range(2)])]
    assert x_axes(runs, overlay=False) == [[0, 1, 2], [3, 4]]  # the soft stage continues the hard one
    assert x_axes(runs, overlay=True) == [[0, 1, 2], [0, 1]]  # an ablation beside its baseline


def test_run_summary_keeps_the_rows_of_a_resumed_run(tmp_path):
    # killed after iteration 4, resumed from model_2.pt: iterations 3 and 4 ran twice
    its = [0, 1, 2, 3, 4, 3, 4, 5]
    lines = [json.dumps({"iteration": it, "Train/mean_reward": float(n)}) for n, it in enumerate(its)]
    (tmp_path / "metrics.jsonl").write_text("\n".join(lines) + "\n")
    sys.path.insert(0, str(ROOT / "tools"))
    from run_summary import read_metrics

    rows = read_metrics(tmp_path)
    assert [r["iteration"] for r in rows] == [0, 1, 2, 3, 4, 5]
    assert [r["Train/mean_reward"] for r in rows][3:] == [5.0, 6.0, 7.0]  # the second pass of 3 and 4


def test_run_summary_overlay_needs_a_plot(tmp_path):
    (tmp_path / "metrics.jsonl").write_text('{"iteration": 0}\n')
    p = tool("tools/run_summary.py", str(tmp_path), "--overlay")
    assert p.returncode != 0 and "--overlay only changes the plot" in p.stderr


def test_ship_policy_drops_the_optimiser_and_copies_the_config(tmp_path):
    run = tmp_path / "run"
    run.mkdir()
    w = {"mlp.0.weight": torch.randn(4, 3)}
    torch.save({"actor_state_dict": w, "critic_state_dict": w, "iter": 7, "infos": {"env_state": {"k": 1}},
                "optimizer_state_dict": {"state": {0: torch.zeros(1000)}}}, run / "model_7.pt")
    torch.save({"actor_state_dict": w, "critic_state_dict": w, "iter": 3}, run / "model_3.pt")
    (run / "config.yaml").write_text("task_name: g1_hard\n")
    p = tool("tools/ship_policy.py", str(run), "mine", "--dest", str(tmp_path / "out"), "--no-export")  # a fake net
    assert p.returncode == 0, p.stderr
    saved = torch.load(tmp_path / "out" / "mine.pt", weights_only=False)
    assert saved["iter"] == 7 and "optimizer_state_dict" not in saved  # the latest checkpoint, slimmed
    assert saved["infos"] == {"env_state": {"k": 1}}
    torch.testing.assert_close(saved["actor_state_dict"]["mlp.0.weight"], w["mlp.0.weight"])
    assert (tmp_path / "out" / "mine.yaml").read_text() == "task_name: g1_hard\n"


def test_ship_policy_refuses_a_file_that_is_not_a_checkpoint(tmp_path):
    torch.save({"weights": 1}, tmp_path / "model_0.pt")
    (tmp_path / "config.yaml").write_text("x: 1\n")
    p = tool("tools/ship_policy.py", str(tmp_path / "model_0.pt"), "bad", "--dest", str(tmp_path / "out"))
    assert p.returncode != 0 and "not an rsl_rl checkpoint" in p.stderr


def test_a_shipped_policy_cannot_be_resumed_and_says_why(tmp_path):
    from standup.jobs.training import StandUpRunner, strip_checkpoint

    w = {"mlp.0.weight": torch.randn(2, 2)}
    torch.save({"actor_state_dict": w, "critic_state_dict": w, "iter": 1, "optimizer_state_dict": {}}, tmp_path / "a.pt")
    strip_checkpoint(tmp_path / "a.pt", tmp_path / "b.pt")
    with pytest.raises(ValueError, match="weights only.*init_checkpoint"):
        StandUpRunner.resume(object.__new__(StandUpRunner), str(tmp_path / "b.pt"))


def test_side_by_side_runs_each_training_in_its_own_folder_and_sums_the_throughput(tmp_path):
    p = subprocess.run([sys.executable, "tools/side_by_side.py", "--out", str(tmp_path), "--stagger", "0",
                        "--seeds", "1", "2", "--", "device=cpu", "logger=jsonl", "agent.num_envs=2",
                        "agent.num_steps_per_env=4", "agent.max_iterations=1"],
                       cwd=ROOT, capture_output=True, text=True, timeout=600, check=False)
    assert p.returncode == 0, p.stdout[-2000:] + p.stderr[-2000:]
    folders = sorted(d.name for d in tmp_path.iterdir())
    assert folders == ["0_seed-1", "1_seed-2"]  # named by what differs
    for d, seed in zip(sorted(tmp_path.iterdir()), (1, 2)):
        assert (d / "model_0.pt").exists() and f"seed: {seed}" in (d / "config.yaml").read_text()
    rows = [r for r in p.stdout.splitlines() if r.startswith("| ")]
    assert [r.split("|")[4].strip() for r in rows[1:3]] == ["8", "8"]  # 2 worlds x 4 steps x 1 iteration each
    assert rows[-1].split("|")[4].strip() == "16"


def test_side_by_side_parses_train_py_closing_line():
    from tools.side_by_side import parse_trained, plan

    log = "...\n[standup] rank 0/1: trained 720 iterations, 70778880 policy steps in 571.6 s (123 steps/s) -> x\n"
    assert parse_trained(log) == (720, 70778880, 571.6)
    assert parse_trained("no closing line") is None
    runs = plan([["task=g1_hard", "checkpoint_dir=/tmp/mine"], ["task=g1_soft"]], Path("/o"))
    assert runs[0].folder == Path("/tmp/mine") and runs[0].overrides == ["task=g1_hard", "checkpoint_dir=/tmp/mine"]
    assert runs[0].name == "0_task-g1_hard_checkpoint_dir-tmp-mine"
    assert runs[1].folder == Path("/o/1_task-g1_soft") and runs[1].overrides[-1] == "checkpoint_dir=/o/1_task-g1_soft"


def test_convert_motion_never_overwrites_its_input(tmp_path):
    clip = tmp_path / "a.csv"
    shutil.copyfile(ROOT / "motions" / "default_standup.csv", clip)
    before = clip.read_bytes()
    for out in (clip, tmp_path / "." / "a.csv"):  # the same file, spelled twice
        p = tool("tools/convert_motion.py", str(clip), str(out))
        assert p.returncode == 2 and "must end in .npz" in p.stderr, p.stderr
    link = tmp_path / "a.npz"
    link.symlink_to(clip)  # an .npz name that resolves to the input
    p = tool("tools/convert_motion.py", str(clip), str(link))
    assert p.returncode == 2 and "is the input" in p.stderr, p.stderr
    p = tool("tools/convert_motion.py", str(clip), str(tmp_path / "b.txt"))
    assert p.returncode == 2 and "must end in .npz" in p.stderr and not (tmp_path / "b.txt").exists()
    assert clip.read_bytes() == before


def test_quickstart_on_a_gpu_trains_both_stages_in_one_process_unless_the_soft_one_has_started(tmp_path, monkeypatch):
    import importlib.util

    import standup.sim.warp_sim as warp_sim

    spec = importlib.util.spec_from_file_location("quickstart", ROOT / "tools" / "quickstart.py")
    qs = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(qs)
    calls = []
    monkeypatch.setattr(qs, "sh", lambda *args: calls.append(list(args)))
    monkeypatch.setattr(warp_sim, "resolve_device", lambda device=None: "cuda:0")
    out = tmp_path / "qs"
    qs.main(["--out", str(out)])
    assert calls == [["tools/train.py", "task=g1_hard", f"checkpoint_dir={out / 'g1_hard'}",
                      f"then='task=g1_soft checkpoint_dir={out / 'g1_soft'}'"],
                     ["tools/play.py", f"checkpoint={out / 'g1_soft'}", f"out={out / 'play_soft'}"]]
    for stage in ("g1_hard", "g1_soft"):  # a quickstart cut short in its soft stage: each stage resumes on its own
        (out / stage).mkdir(parents=True)
        (out / stage / "config.yaml").write_text("task_name: x\n")
        (out / stage / "model_3.pt").write_bytes(b"")
    calls.clear()
    qs.main(["--out", str(out)])
    assert calls[:2] == [["tools/train.py", f"resume={out / 'g1_hard'}"], ["tools/train.py", f"resume={out / 'g1_soft'}"]]
