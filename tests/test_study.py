"""The study machinery: tools/study.sh's cells and the settings they pass to tools/reproduce.sh, tools/pack_results.sh,
and the CUDA MPS daemon that lets the cells share one card (standup/jobs/mps.py)."""

import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))


def test_study_cells_pass_their_settings_to_reproduce(tmp_path):
    clip = tmp_path / "clip.npz"
    clip.write_bytes(b"")  # only its existence is checked in a dry run
    env = dict(os.environ, DRY="1", CLIP=str(clip), CELLS="default rsi mb48 track nohand fast_h360", SEEDS="1 2")
    p = subprocess.run(["bash", "tools/study.sh"], cwd=ROOT, env=env, capture_output=True, text=True, timeout=60)
    assert p.returncode == 0, p.stderr
    lines = p.stdout.splitlines()
    assert len(lines) == 12 and all(line.endswith(("reproduce.sh default", f"reproduce.sh {clip}")) for line in lines)
    rsi = [x for x in lines if "rsi_seed2" in x][0]
    assert 'HARD_ARGS="start=whole"' in rsi and "seed=2" in rsi
    mb = [x for x in lines if "mb48_seed1" in x][0]
    assert 'HARD_ARGS=""' in mb and "agent.num_mini_batches=48" in mb  # both stages
    assert [x for x in lines if "track_seed1" in x][0].startswith('STAGES="ablation"')
    nohand = [x for x in lines if "nohand_seed1" in x][0]  # every stage: the hands collide with nothing
    assert "env.robot.visual_only=[left_hand_collision,right_hand_collision]\"" in nohand and 'HARD_ARGS=""' in nohand
    h360 = [x for x in lines if "fast_h360_seed1" in x][0]  # the recipe, its hard stage named longer on the command line
    assert 'HARD_ARGS="agent.max_iterations=360"' in h360 and "recipe=fast" in h360 and 'SOFT_ARGS=""' in h360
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
        task = composed_task(["task=g1_robust", *cell_args(line, "SOFT_ARGS")])
        push, widen = task.env.events["push"].params, task.env.curriculum["push"].params
        assert (list(push["speed_range"]), list(push["phase_range"])) == ([0.0, 0.75], [0.2, 1.0]), cell
        assert (list(widen["end"]), widen["until"]) == ([0.0, 0.75], 0.5), cell
        assert task.env.observations["policy"].history == history and task.env.observations["critic"].history == 1
    shipped = composed_task(["task=g1_robust"])  # the task as it trains without a cell's overrides
    for cell, history, entropy in (("robust_hist_only", 5, shipped.agent.entropy_coef), ("robust_ent", 1, 0.001)):
        line = subprocess.run(["bash", "tools/study.sh"], cwd=ROOT, env=dict(env, CELLS=cell, SEEDS="1"),
                              capture_output=True, text=True, timeout=60, check=True).stdout
        task = composed_task(["task=g1_robust", *cell_args(line, "SOFT_ARGS")])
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
        hard, soft = cell_stages(line)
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
    for cell, std, entropy, iterations in (("fast_ssc_8k_sf", 1.0, 0.003, (360, 100)),
                                           ("fast_ssc_8k_sf_std08", 0.8, 0.003, (360, 100)),
                                           ("fast_ssc_8k_sf_ent", 1.0, 0.001, (360, 100)),  # the hard stage's noise only
                                           ("fast_ssc_8k_sf_std08_s200", 0.8, 0.003, (360, 200)),  # a longer soft stage
                                           ("fast_ssc_8k_sf_std08_h260s200", 0.8, 0.003, (260, 200)),
                                           ("fast_ssc_8k_sf_std08_cap", 0.8, 0.003, (360, 100)),
                                           ("fast", 0.8, 0.003, (260, 200)),  # the recipe as it is now
                                           ("fast_clip", 0.8, 0.003, (260, 200))):  # and on the clip
        line = subprocess.run(["bash", "tools/study.sh"], cwd=ROOT, env=dict(env, CELLS=cell, SEEDS="1", FAST_SOFT="40"),
                              capture_output=True, text=True, timeout=60, check=True).stdout
        assert line.strip().endswith(f"reproduce.sh {clip}" if cell == "fast_clip" else "reproduce.sh default"), cell
        if iterations[1] == 100:  # FAST_SOFT shortens the soft stage of the cells that keep the task's (not fast's)
            iterations = (iterations[0], 40)
        hard, soft = cell_stages(line)
        assert (hard.agent.init_noise_std, hard.agent.entropy_coef) == (std, entropy), cell
        assert (paper_hard.agent.init_noise_std, paper_hard.agent.entropy_coef) == (1.0, 0.003)  # the cells change it
        assert soft.agent.entropy_coef == paper_soft.agent.entropy_coef == 0.001, cell  # the soft stage: the paper's
        assert hard.env.curriculum["start_state"].func == "anneal_start_frames", cell
        assert (hard.agent.max_iterations, soft.agent.max_iterations) == iterations, cell
        assert hard.agent.std_max is None, cell  # the soft stage's action std under a ceiling in the _cap cell only
        assert soft.agent.std_max == ([[0.5, 1.0], [1.0, 0.3]] if cell.endswith("_cap") else None), cell
        for task in (hard, soft):
            assert (task.agent.num_envs, task.agent.num_steps_per_env, task.agent.sync_free_update,
                    task.agent.matmul_precision) == (8192, 12, True, "high"), cell
    studied = subprocess.run(["bash", "tools/study.sh"], cwd=ROOT, env=dict(env, CELLS="fast_ssc_8k_sf_std08", SEEDS="1"),
                             capture_output=True, text=True, timeout=60, check=True).stdout  # no FAST_SOFT: 360 + 100
    hard, soft = cell_stages(studied)
    assert (hard.agent.max_iterations, soft.agent.max_iterations) == (360, 100)  # as studied, not the recipe's 260 + 200
    scaled = subprocess.run(["bash", "tools/study.sh"], cwd=ROOT, env=dict(env, CELLS="robust_staged", WORLDS="8192"),
                            capture_output=True, text=True, timeout=60)  # WORLDS scales g1_hard/g1_soft only
    assert scaled.returncode == 2 and "run it without WORLDS" in scaled.stderr and not scaled.stdout
    missing = subprocess.run(["bash", "tools/study.sh"], cwd=ROOT, env=dict(env, CELLS="paper", CLIP="/no/clip.npz"),
                             capture_output=True, text=True, timeout=60)
    assert missing.returncode == 2 and "not found" in missing.stderr


def cell_args(line: str, name: str) -> list[str]:
    """The overrides of one of a DRY=1 line's variables (HARD_ARGS, SOFT_ARGS, TRAIN_ARGS)."""
    return line.split(f'{name}="')[1].split('"')[0].split()


def cell_stages(line: str):
    """The hard and soft tasks a DRY=1 line of tools/study.sh trains: each stage's own overrides, then every stage's
    (TRAIN_ARGS after its seed= and logger=)."""
    every = cell_args(line, "TRAIN_ARGS")[2:]
    return (composed_task(["task=g1_hard", *cell_args(line, "HARD_ARGS"), *every]),
            composed_task(["task=g1_soft", *cell_args(line, "SOFT_ARGS"), *every]))


def composed_task(overrides: list[str]):
    """The task tools/train.py would build from these command-line overrides."""
    from hydra import compose, initialize_config_dir
    from hydra.core.global_hydra import GlobalHydra

    from standup import tasks
    from standup.jobs.train import apply_recipe, to_task

    tasks.register_configs()
    GlobalHydra.instance().clear()
    try:
        with initialize_config_dir(config_dir=str(ROOT / "conf"), version_base="1.3"):
            return to_task(apply_recipe(compose("config", overrides=overrides), overrides))  # as train.py's run()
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
