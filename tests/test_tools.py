"""Small tools: the jsonl log writer, tools/run_summary.py, tools/ship_policy.py."""

import json
import os
import shutil
import subprocess
import sys
import time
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


def test_study_cells_pass_their_settings_to_reproduce(tmp_path):
    clip = tmp_path / "clip.npz"
    clip.write_bytes(b"")  # only its existence is checked in a dry run
    env = dict(os.environ, DRY="1", CLIP=str(clip), CELLS="default rsi mb48 track nohand", SEEDS="1 2")
    p = subprocess.run(["bash", "tools/study.sh"], cwd=ROOT, env=env, capture_output=True, text=True, timeout=60)
    assert p.returncode == 0, p.stderr
    lines = p.stdout.splitlines()
    assert len(lines) == 10 and all(line.endswith(("reproduce.sh default", f"reproduce.sh {clip}")) for line in lines)
    rsi = [x for x in lines if "rsi_seed2" in x][0]
    assert 'HARD_ARGS="start=whole"' in rsi and "seed=2" in rsi
    mb = [x for x in lines if "mb48_seed1" in x][0]
    assert 'HARD_ARGS=""' in mb and "agent.num_mini_batches=48" in mb  # both stages
    assert [x for x in lines if "track_seed1" in x][0].startswith('STAGES="ablation"')
    nohand = [x for x in lines if "nohand_seed1" in x][0]  # every stage: the hands collide with nothing
    assert "env.robot.visual_only=[left_hand_collision,right_hand_collision]\"" in nohand and 'HARD_ARGS=""' in nohand
    # WORLDS=8192: the same samples (720 + 100 iterations at 4096 -> 360 + 50) and minibatch size (4 -> 8)
    w = subprocess.run(["bash", "tools/study.sh"], cwd=ROOT, env=dict(env, CELLS="rsi mb48", SEEDS="2", WORLDS="8192"),
                       capture_output=True, text=True, timeout=60)
    assert w.returncode == 0, w.stderr
    rsi, mb = w.stdout.splitlines()
    assert "RESULTS=logs/study/rsi_w8192_seed2 " in rsi
    assert 'HARD_ARGS="agent.max_iterations=360 start=whole" SOFT_ARGS="agent.max_iterations=50"' in rsi
    assert 'TRAIN_ARGS="seed=2 logger=jsonl agent.num_envs=8192 agent.num_mini_batches=8"' in rsi
    assert "agent.num_mini_batches=8 agent.num_mini_batches=48" in mb  # the cell's own setting comes last: it wins
    odd = subprocess.run(["bash", "tools/study.sh"], cwd=ROOT, env=dict(env, WORLDS="5000"), capture_output=True,
                         text=True, timeout=60)
    assert odd.returncode == 2 and "multiple of the tasks' 4096 worlds" in odd.stderr
    bad = subprocess.run(["bash", "tools/study.sh"], cwd=ROOT, env=dict(env, CELLS="nope"), capture_output=True,
                         text=True, timeout=60)
    assert bad.returncode == 2 and "unknown cell 'nope'" in bad.stderr
    known = bad.stderr.split("(known: ")[1].split(")")[0].split()  # the list the message names is the cells there are
    assert {"default", "paper", "rsi", "reverse", "nohand", "track"} <= set(known)
    every = subprocess.run(["bash", "tools/study.sh"], cwd=ROOT, capture_output=True, text=True, timeout=60,
                           env=dict(env, CELLS=" ".join(known), SEEDS="1", CLIP_GROUND=str(clip), CLIP_NONE=str(clip)))
    assert every.returncode == 0, every.stderr
    assert [line.split("RESULTS=logs/study/")[1].split("_seed1")[0] for line in every.stdout.splitlines()] == known
    roll = subprocess.run(["bash", "tools/study.sh"], cwd=ROOT, env=dict(env, CELLS="roll"), capture_output=True,
                          text=True, timeout=60)  # the second shipped motion through both stages, the default protocol
    assert roll.returncode == 0, roll.stderr
    assert [line.endswith("reproduce.sh motions/roll_standup.csv") and f"seed={s} " in line and 'STAGES="complete"' in line
            and 'HARD_ARGS=""' in line for s, line in zip((1, 2), roll.stdout.splitlines())] == [True, True]
    robust = subprocess.run(["bash", "tools/study.sh"], cwd=ROOT, env=dict(env, CELLS="robust", SEEDS="3"),
                            capture_output=True, text=True, timeout=60)  # g1_robust, one stage, on the default motion
    assert robust.returncode == 0, robust.stderr
    assert robust.stdout.strip().startswith('STAGES="robust" RESULTS=logs/study/robust_seed3 ')
    assert robust.stdout.strip().endswith("reproduce.sh default") and "seed=3 " in robust.stdout
    push = subprocess.run(["bash", "tools/study.sh"], cwd=ROOT, env=dict(env, CELLS="robust_push", SEEDS="1"),
                          capture_output=True, text=True, timeout=60)  # staged, the push range full from half-way on
    assert push.returncode == 0, push.stderr
    assert 'STAGES="robust_staged" RESULTS=logs/study/robust_push_seed1 ' in push.stdout
    assert 'HARD_ARGS="" SOFT_ARGS="+env.curriculum.push.params.until=0.5"' in push.stdout
    for cell, history in (("robust_push_wide", 1), ("robust_hist", 5)):  # their robust-stage overrides compose
        line = subprocess.run(["bash", "tools/study.sh"], cwd=ROOT, env=dict(env, CELLS=cell, SEEDS="1"),
                              capture_output=True, text=True, timeout=60, check=True).stdout
        task = composed_task(["task=g1_robust", *line.split('SOFT_ARGS="')[1].split('"')[0].split()])
        push, widen = task.env.events["push"].params, task.env.curriculum["push"].params
        assert (list(push["speed_range"]), list(push["phase_range"])) == ([0.0, 0.75], [0.2, 1.0]), cell
        assert (list(widen["end"]), widen["until"]) == ([0.0, 0.75], 0.5), cell
        assert task.env.observations["policy"].history == history and task.env.observations["critic"].history == 1
    shipped = composed_task(["task=g1_robust"])  # the task as it trains without a cell's overrides
    for cell, history, entropy in (("robust_hist_only", 5, shipped.agent.entropy_coef), ("robust_ent", 1, 0.001)):
        line = subprocess.run(["bash", "tools/study.sh"], cwd=ROOT, env=dict(env, CELLS=cell, SEEDS="1"),
                              capture_output=True, text=True, timeout=60, check=True).stdout
        task = composed_task(["task=g1_robust", *line.split('SOFT_ARGS="')[1].split('"')[0].split()])
        assert task.env.events["push"].params == shipped.env.events["push"].params, cell  # the task's own pushes
        assert task.env.observations["policy"].history == history and task.agent.entropy_coef == entropy, cell
    assert shipped.agent.entropy_coef == 0.003  # robust_ent changes it
    from standup.tasks.mdp_tables import START_FRAMES_PAPER

    paper_hard, paper_soft = composed_task(["task=g1_hard"]), composed_task(["task=g1_soft"])
    for cell, frames, curriculum, soft_its in (("fast_rsi", -1, None, None), ("fast_ssc", -1, "anneal_start_frames", 40),
                                               ("fast_rev", -1, "anneal_first_frame", None),
                                               ("fast_ssc_8k", -1, "anneal_start_frames", None)):  # the speed issue's
        fast = dict(env, CELLS=cell, SEEDS="1", FAST_HARD="240", **({"FAST_SOFT": str(soft_its)} if soft_its else {}))
        line = subprocess.run(["bash", "tools/study.sh"], cwd=ROOT, env=fast, capture_output=True, text=True,
                              timeout=60, check=True).stdout
        assert line.strip().endswith("reproduce.sh default") and 'STAGES="complete"' in line, cell
        every = line.split('TRAIN_ARGS="')[1].split('"')[0].split()[2:]  # after seed= and logger=
        hard = composed_task(["task=g1_hard", *line.split('HARD_ARGS="')[1].split('"')[0].split(), *every])
        soft = composed_task(["task=g1_soft", *line.split('SOFT_ARGS="')[1].split('"')[0].split(), *every])
        assert (hard.agent.max_iterations, soft.agent.max_iterations) == (240, soft_its or paper_soft.agent.max_iterations), cell
        assert hard.env.events["start_frame"].params["start_frames"] == frames, cell
        start = hard.env.curriculum.get("start_state")
        assert (start.func if start else None) == curriculum, cell
        assert hard.env.rewards == paper_hard.env.rewards and soft.env.events["start_frame"].params["start_frames"] == START_FRAMES_PAPER
        for task, paper in ((hard, paper_hard), (soft, paper_soft)):  # fast_ssc_8k: twice the worlds, half the steps
            worlds, steps = (8192, 12) if cell == "fast_ssc_8k" else (paper.agent.num_envs, paper.agent.num_steps_per_env)
            assert (task.agent.num_envs, task.agent.num_steps_per_env) == (worlds, steps), cell
            assert task.agent.num_envs * task.agent.num_steps_per_env == paper.agent.num_envs * paper.agent.num_steps_per_env
            assert task.agent.num_mini_batches == paper.agent.num_mini_batches, cell
    for cell, std, entropy in (("fast_ssc_8k_sf", 1.0, 0.003), ("fast_ssc_8k_sf_std08", 0.8, 0.003),
                               ("fast_ssc_8k_sf_ent", 1.0, 0.001)):  # the hard stage's exploration noise only
        line = subprocess.run(["bash", "tools/study.sh"], cwd=ROOT, env=dict(env, CELLS=cell, SEEDS="1"),
                              capture_output=True, text=True, timeout=60, check=True).stdout
        every = line.split('TRAIN_ARGS="')[1].split('"')[0].split()[2:]
        hard = composed_task(["task=g1_hard", *line.split('HARD_ARGS="')[1].split('"')[0].split(), *every])
        soft = composed_task(["task=g1_soft", *line.split('SOFT_ARGS="')[1].split('"')[0].split(), *every])
        assert (hard.agent.init_noise_std, hard.agent.entropy_coef) == (std, entropy), cell
        assert (paper_hard.agent.init_noise_std, paper_hard.agent.entropy_coef) == (1.0, 0.003)  # the cells change it
        assert soft.agent.entropy_coef == paper_soft.agent.entropy_coef == 0.001, cell  # the soft stage: the paper's
        assert hard.env.curriculum["start_state"].func == "anneal_start_frames" and hard.agent.max_iterations == 360
        for task in (hard, soft):
            assert (task.agent.num_envs, task.agent.num_steps_per_env, task.agent.sync_free_update,
                    task.agent.matmul_precision) == (8192, 12, True, "high"), cell
    scaled = subprocess.run(["bash", "tools/study.sh"], cwd=ROOT, env=dict(env, CELLS="robust_staged", WORLDS="8192"),
                            capture_output=True, text=True, timeout=60)  # WORLDS scales g1_hard/g1_soft only
    assert scaled.returncode == 2 and "run it without WORLDS" in scaled.stderr and not scaled.stdout
    missing = subprocess.run(["bash", "tools/study.sh"], cwd=ROOT, env=dict(env, CELLS="paper", CLIP="/no/clip.npz"),
                             capture_output=True, text=True, timeout=60)
    assert missing.returncode == 2 and "not found" in missing.stderr


def composed_task(overrides: list[str]):
    """The task tools/train.py would build from these command-line overrides."""
    from hydra import compose, initialize_config_dir
    from hydra.core.global_hydra import GlobalHydra

    from standup import tasks
    from standup.jobs.train import to_task

    tasks.register_configs()
    GlobalHydra.instance().clear()
    try:
        with initialize_config_dir(config_dir=str(ROOT / "conf"), version_base="1.3"):
            return to_task(compose("config", overrides=overrides))
    finally:
        GlobalHydra.instance().clear()


def test_pack_results_keeps_the_small_files_and_the_newest_checkpoint_of_each_stage(tmp_path):
    """tools/pack_results.sh: logs, configs and metrics; the newest model_<iter>.pt per stage, whole where the
    stage is unfinished (resume= needs the optimiser), weights only where it reached max_iterations."""
    import tarfile

    import torch

    def ckpt(path, it):
        torch.save({"actor_state_dict": {"w": torch.ones(3)}, "critic_state_dict": {"w": torch.zeros(3)},
                    "optimizer_state_dict": {"state": {0: torch.ones(1000)}}, "iter": it, "infos": None}, path)

    cell = tmp_path / "root" / "paper_seed1"
    for stage, its, want in (("g1_hard", (10, 20), 21), ("g1_soft", (10, 30), 100)):
        (cell / stage).mkdir(parents=True)
        (cell / stage / "config.yaml").write_text(f"task_name: {stage}\nagent:\n  max_iterations: {want}\n")
        (cell / stage / "metrics.jsonl").write_text('{"iteration": 1}\n')
        (cell / stage / "events.out.tfevents.1").write_bytes(b"x")
        for it in its:
            ckpt(cell / stage / f"model_{it}.pt", it)
    (cell / "stat_g1_soft").mkdir()
    (cell / "stat_g1_soft" / "metrics.json").write_text("{}")
    (cell / "stat_g1_soft" / "video.mp4").write_bytes(b"x")
    (cell / "study.log").write_text("[study] paper seed 1: rc=75\n")
    p = subprocess.run(["bash", "tools/pack_results.sh", str(tmp_path / "root"), str(tmp_path / "out")], cwd=ROOT,
                       capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stderr
    with tarfile.open(tmp_path / "out" / "paper_seed1.tgz") as t:
        names = set(t.getnames())
        assert names == {"paper_seed1/study.log", "paper_seed1/stat_g1_soft/metrics.json",
                         *(f"paper_seed1/{s}/{f}" for s in ("g1_hard", "g1_soft") for f in ("config.yaml", "metrics.jsonl")),
                         "paper_seed1/g1_hard/model_20.pt", "paper_seed1/g1_soft/model_30.pt"}
        t.extractall(tmp_path / "back", filter="data")
    hard = torch.load(tmp_path / "back/paper_seed1/g1_hard/model_20.pt", weights_only=True)
    soft = torch.load(tmp_path / "back/paper_seed1/g1_soft/model_30.pt", weights_only=True)
    assert "optimizer_state_dict" not in hard and hard["iter"] == 20 and torch.equal(hard["actor_state_dict"]["w"], torch.ones(3))
    assert "optimizer_state_dict" in soft and soft["iter"] == 30  # unfinished (30 of 100): resumable
    bad = subprocess.run(["bash", "tools/pack_results.sh", str(tmp_path / "nope"), str(tmp_path / "o")], cwd=ROOT,
                         capture_output=True, text=True, timeout=60)
    assert bad.returncode == 2 and "is not a folder" in bad.stderr


def test_pack_results_packs_the_folder_that_moved_last_first(tmp_path):
    """A time limit may cut the pack short: the run written to last is packed first (not the alphabetical first,
    e.g. a stale folder holding only a copied stage 1), and only whole archives appear in the output folder."""
    root = tmp_path / "root"
    for name, age_s in (("a_stale_seed1", 3600), ("b_running_seed2", 0), ("c_older_seed3", 600)):
        (root / name / "sub").mkdir(parents=True)
        f = root / name / "sub" / "metrics.jsonl"
        f.write_text('{"iteration": 1}\n')
        t = time.time() - age_s
        os.utime(f, (t, t))
    p = subprocess.run(["bash", "tools/pack_results.sh", str(root), str(tmp_path / "out")], cwd=ROOT,
                       capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stderr
    order = [line.split("/")[-1].split(".tgz")[0] for line in p.stdout.splitlines() if line.startswith("[pack]")]
    assert order == ["b_running_seed2", "c_older_seed3", "a_stale_seed1"]
    assert sorted(x.name for x in (tmp_path / "out").iterdir()) == [f"{n}.tgz" for n in sorted(order)]


FAKE_MPS = """#!/usr/bin/env bash
# a stand-in for nvidia-cuda-mps-control: -d starts the 'daemon' (a state file), stdin commands talk to it
state="$(dirname "$0")/daemon"
if [ "${1:-}" = -d ]; then echo "-d" >> "$state.log"
  # daemon.starting: another process's daemon, not answering yet; daemon.broken: -d fails for another reason
  if [ -f "$state.starting" ]; then echo "An instance of this daemon is already running" >&2; exit 1; fi
  if [ -f "$state.broken" ]; then echo "cannot open the GPU" >&2; exit 1; fi
  touch "$state"; exit 0; fi
read -r cmd
echo "$cmd" >> "$state.log"
if [ ! -f "$state" ]; then echo "Cannot find MPS control daemon process"; exit 1; fi
if [ "$cmd" = quit ]; then rm -f "$state"; fi
exit 0
"""


@pytest.fixture
def fake_mps(tmp_path, monkeypatch):
    """A fake nvidia-cuda-mps-control first on PATH; returns its folder (daemon = state file, daemon.log = calls)."""
    exe = tmp_path / "nvidia-cuda-mps-control"
    exe.write_text(FAKE_MPS)
    exe.chmod(0o755)
    monkeypatch.setenv("PATH", f"{tmp_path}{os.pathsep}{os.environ['PATH']}")
    return tmp_path


def test_mps_daemon_starts_and_stops_only_a_daemon_it_started(fake_mps):
    from standup.jobs.mps import mps_daemon

    with mps_daemon("auto") as on:
        assert on and (fake_mps / "daemon").exists()
    assert not (fake_mps / "daemon").exists()  # it started it, so it stopped it
    assert (fake_mps / "daemon.log").read_text().split() == ["get_server_list", "-d", "quit"]
    (fake_mps / "daemon").touch()  # one already running (another user of the card): left alone
    with mps_daemon("on") as on:
        assert on
    assert (fake_mps / "daemon").exists()
    with mps_daemon("off") as on:
        assert not on
    assert (fake_mps / "daemon.log").read_text().split()[3:] == ["get_server_list"]  # 'off' never asked


def test_mps_start_while_another_process_starts_the_daemon(fake_mps, capsys):
    """Studies started together: the daemon another one just started does not answer yet, and '-d' says it
    is already running: in use, not started (so never stopped) here, no error. Any other failure of '-d' is
    an error that names it."""
    from standup.jobs.mps import main, mps_daemon

    (fake_mps / "daemon.starting").touch()
    with mps_daemon("on") as on:
        assert on
    assert (fake_mps / "daemon.log").read_text().split() == ["get_server_list", "-d"]  # no quit
    assert main(["start"]) == 0 and capsys.readouterr().out == "running\n"  # what tools/study.sh reads
    (fake_mps / "daemon.starting").unlink()
    (fake_mps / "daemon.broken").touch()
    with pytest.raises(RuntimeError, match=r"-d failed \(rc 1\): cannot open the GPU"):
        with mps_daemon("on"):
            pass


def test_mps_on_without_the_control_program_says_what_is_missing(monkeypatch, tmp_path):
    from standup.jobs.mps import mps_daemon

    monkeypatch.setenv("PATH", str(tmp_path))  # nothing there
    with mps_daemon("auto") as on:
        assert not on
    with pytest.raises(RuntimeError, match="nvidia-cuda-mps-control is not on PATH"):
        with mps_daemon("on"):
            pass
    with pytest.raises(ValueError, match="expected one of"):
        with mps_daemon("yes"):
            pass


def test_study_starts_mps_for_its_cells_and_stops_it(fake_mps, tmp_path):
    """MPS=on: the daemon runs while the cells do, and is gone after; an unknown cell starts nothing."""
    env = dict(os.environ, CELLS="nope", MPS="on")
    bad = subprocess.run(["bash", "tools/study.sh"], cwd=ROOT, env=env, capture_output=True, text=True, timeout=60)
    assert bad.returncode == 2 and "unknown cell 'nope'" in bad.stderr
    assert not (fake_mps / "daemon.log").exists()
    env = dict(env, CELLS="default", RESULTS_ROOT=str(tmp_path / "study"), STAGGER="0",
               TRAIN_ARGS="device=cpu agent.num_envs=2 agent.num_steps_per_env=2 agent.max_iterations=1",
               DEADLINE="1")  # reproduce.sh stops at once (under its 20 s floor): only the MPS bracket runs
    p = subprocess.run(["bash", "tools/study.sh"], cwd=ROOT, env=env, capture_output=True, text=True, timeout=120)
    assert "[study] CUDA MPS: started" in p.stdout, p.stdout + p.stderr
    assert (fake_mps / "daemon.log").read_text().split() == ["get_server_list", "-d", "quit"]
    assert not (fake_mps / "daemon").exists()
    (fake_mps / "daemon").touch()  # another study's daemon: used, and left running
    p = subprocess.run(["bash", "tools/study.sh"], cwd=ROOT, env=env, capture_output=True, text=True, timeout=120)
    assert "[study] CUDA MPS: running" in p.stdout, p.stdout + p.stderr
    assert (fake_mps / "daemon").exists() and (fake_mps / "daemon.log").read_text().split()[3:] == ["get_server_list"]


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
