"""Hydra composition: tasks, floor presets, term overrides, and errors for bad names."""

from pathlib import Path

import pytest
from hydra import compose, initialize_config_dir
from hydra.core.global_hydra import GlobalHydra
from omegaconf import OmegaConf

from standup import tasks
from standup.jobs.train import resolve_init_checkpoint, to_task

CONF = str(Path(__file__).resolve().parent.parent / "conf")


@pytest.fixture(autouse=True)
def hydra_conf():
    tasks.register_configs()
    GlobalHydra.instance().clear()
    with initialize_config_dir(config_dir=CONF, version_base="1.3"):
        yield
    GlobalHydra.instance().clear()


def test_tasks_read_like_the_paper():
    hard = to_task(compose("config"))
    assert hard.task_name == "g1_hard" and hard.env.floor.name == "hard"
    w = {k: (v.weight, v.gate) for k, v in hard.env.rewards.items()}
    assert w == {"pose": (2.0, "track"), "vel": (0.7, "track"), "root_xy": (0.2, "track"), "height": (1.0, "track"),
                 "orientation": (0.5, "track"), "stand_pose": (2.0, "stand"), "upright": (2.0, "stand"),
                 "stand_height": (1.5, "stand"), "alive": (0.2, None), "foot_slip": (-0.15, None),
                 "action": (-0.002, None), "action_smoothness": (-0.005, None)}
    assert hard.agent.gamma == 0.995 and hard.agent.lam == 0.95 and hard.agent.hidden_dims == [512, 256, 128]
    soft = to_task(compose("config", overrides=["task=g1_soft"]))
    assert soft.env.floor.solref == [0.1, 1.0] and soft.env.floor.solimp[:3] == [0.0, 0.95, 0.02]
    assert soft.agent.learning_rate == 1e-4 and soft.agent.entropy_coef == 0.001
    assert set(soft.env.curriculum) == {"joint_noise", "velocity_noise"}
    track = to_task(compose("config", overrides=["task=ablation_track_only"]))
    assert set(track.env.rewards) == {"pose", "vel", "root_xy", "height", "orientation"}
    assert all(t.gate is None for t in track.env.rewards.values())


def test_overrides_reach_every_term_and_the_floor():
    cfg = compose("config", overrides=["task=g1_hard", "floor=soft", "env.rewards.upright.weight=3",
                                       "env.rewards.pose.params.scale=6", "env.floor.solref=[0.05,1]",
                                       "motion=/data/clip.csv", "env.motion_height=body", "agent.max_iterations=7"])
    t = to_task(cfg)
    assert t.env.motion_height == "body" and to_task(compose("config")).env.motion_height == "ground"
    assert t.env.floor.name == "soft" and t.env.floor.solref == [0.05, 1.0]
    assert t.env.rewards["upright"].weight == 3 and t.env.rewards["pose"].params["scale"] == 6
    assert t.env.motion == "/data/clip.csv" and t.agent.max_iterations == 7
    assert "weight: 3" in OmegaConf.to_yaml(cfg)  # printable, savable


def test_bad_names_fail_clearly():
    from hydra.errors import ConfigCompositionException

    with pytest.raises(ConfigCompositionException, match="g1_mud"):
        compose("config", overrides=["task=g1_mud"])
    with pytest.raises(Exception, match="weight"):
        to_task(compose("config", overrides=["env.rewards.upright.weight=heavy"]))
    with pytest.raises(KeyError, match="unknown task"):
        tasks.make_task("g1_mud")
    with pytest.raises(ValueError, match="init_checkpoint"):
        resolve_init_checkpoint("auto", "/data/clip.csv")
    with pytest.raises(FileNotFoundError):
        resolve_init_checkpoint("/no/such/model.pt", "default")


@pytest.mark.parametrize("override, key", [
    ("env.floor.solref=[nan,1]", "env.floor.solref[0]"),
    ("env.floor.solimp=[0.9,0.95,0.001,nan,2]", "env.floor.solimp[3]"),
    ("env.floor.friction=[inf,0.005,0.0001]", "env.floor.friction[0]"),
    ("env.action_scale=nan", "env.action_scale"),
    ("env.rewards.upright.weight=nan", "env.rewards.upright.weight"),
    ("env.rewards.pose.params.scale=inf", "env.rewards.pose.params.scale"),
    ("env.sim.nconmax=0", "env.sim.nconmax"),
    ("env.sim.njmax=0", "env.sim.njmax"),
    ("env.sim.preload_workers=-1", "env.sim.preload_workers"),
    ("agent.save_interval=0", "agent.save_interval"),
    ("agent.num_steps_per_env=0", "agent.num_steps_per_env"),
    ("agent.num_mini_batches=49", "agent.num_mini_batches"),  # 2 worlds x 24 steps = 48 samples
    ("agent.schedule=adaptiv", "agent.schedule"),
    ("agent.torch_compile_mode=reduce-overhead", "agent.torch_compile_mode"),  # CUDA graphs: refused
    ("agent.torch_compile_mode=defualt", "agent.torch_compile_mode"),
    ("agent.matmul_precision=tf32", "agent.matmul_precision"),  # torch's names: highest, high, medium
])
def test_bad_numbers_are_refused_with_their_key(override, key):
    from standup.validate import ConfigValueError, validate

    task = to_task(compose("config", overrides=["agent.num_envs=2", override]))
    with pytest.raises(ConfigValueError) as err:
        validate(task)
    assert str(err.value).startswith(key + " "), err.value
    validate(to_task(compose("config", overrides=["agent.num_envs=2", "agent.num_mini_batches=48"])))  # the limit


def test_the_env_refuses_bad_numbers_before_building_anything():
    from standup.envs.standup_env import StandUpEnv
    from standup.validate import ConfigValueError

    task = to_task(compose("config", overrides=["env.sim.nconmax=0"]))
    with pytest.raises(ConfigValueError, match="env.sim.nconmax = 0"):
        StandUpEnv(task.env, num_envs=1, device="cpu")


def test_hydra_runs_in_the_run_folder_itself(tmp_path):
    """checkpoint_dir= / resume= are Hydra's run folder (no extra empty folder under logs/); a new run's
    folder is unique even for two runs started in the same second."""
    from standup.run_dir import register_resolvers

    register_resolvers()

    def run_dir(*overrides):
        return compose("config", overrides=list(overrides), return_hydra_config=True).hydra.run.dir

    assert run_dir(f"checkpoint_dir={tmp_path / 'a'}") == str(tmp_path / "a")
    assert run_dir(f"resume={tmp_path / 'b'}") == str(tmp_path / "b")
    first, second = run_dir("seed=7"), run_dir("seed=7")
    assert first != second and first.startswith("logs/g1_hard/") and first.endswith("_seed7")
    assert compose("config", return_hydra_config=True).hydra.output_subdir is None


def test_start_selects_where_episodes_begin():
    """start=paper|whole|curriculum (tasks/mdp_tables.py START_STATES): the start_frame event's frames and the
    start-state curriculum; null keeps the task's own (the paper's first 6 frames)."""
    own = to_task(compose("config"))
    assert own.env.events["start_frame"].params["start_frames"] == 6 and "start_state" not in own.env.curriculum
    whole = to_task(compose("config", overrides=["start=whole"]))
    assert whole.env.events["start_frame"].params["start_frames"] == -1 and "start_state" not in whole.env.curriculum
    cur = to_task(compose("config", overrides=["task=g1_hard", "start=curriculum"]))
    assert cur.env.events["start_frame"].params["start_frames"] == -1
    term = cur.env.curriculum["start_state"]
    assert term.func == "anneal_start_frames" and term.params == {"end": 6, "until": 0.7, "hold": 0.0}
    assert set(cur.env.curriculum) == {"start_state"}  # g1_hard has no other curriculum term
    soft = to_task(compose("config", overrides=["task=g1_soft", "start=curriculum"]))
    assert set(soft.env.curriculum) == {"joint_noise", "velocity_noise", "start_state"}  # the noise curriculum stays
    paper = to_task(compose("config", overrides=["start=paper", "env.events.start_frame.params.start_frames=-1"]))
    assert paper.env.events["start_frame"].params["start_frames"] == 6  # the named protocol wins over the field
    rev = to_task(compose("config", overrides=["task=g1_hard", "start=reverse"]))
    assert rev.env.events["start_frame"].params == {"start_frames": -1, "first_frame": 0}
    assert rev.env.curriculum["start_state"].func == "anneal_first_frame"
    assert rev.env.curriculum["start_state"].params == {"begin": 0.75, "until": 0.7, "hold": 0.0}
    with pytest.raises(ValueError, match="start='rsi': known start states"):
        to_task(compose("config", overrides=["start=rsi"]))


def test_start_takes_its_option_parameters():
    """start={name:curriculum,until:0.5}: the option's own parameters reach its curriculum term; a parameter the
    option does not take, or a mapping without a known name, is refused by name."""
    cur = to_task(compose("config", overrides=["task=g1_hard", "start={name:curriculum,until:0.5}"]))
    assert cur.env.events["start_frame"].params["start_frames"] == -1
    assert cur.env.curriculum["start_state"].params == {"end": 6, "until": 0.5, "hold": 0.0}
    held = to_task(compose("config", overrides=["task=g1_hard", "start={name:curriculum,hold:0.6,until:0.9}"]))
    assert held.env.curriculum["start_state"].params == {"end": 6, "until": 0.9, "hold": 0.6}
    whole = to_task(compose("config", overrides=["start={name:whole}"]))
    assert whole.env.events["start_frame"].params["start_frames"] == -1 and "start_state" not in whole.env.curriculum
    with pytest.raises(ValueError, match=r"start=whole: unknown parameter\(s\) \['until'\]; it takes none"):
        to_task(compose("config", overrides=["start={name:whole,until:0.5}"]))
    with pytest.raises(ValueError, match=r"start=curriculum: unknown parameter\(s\) \['end'\]; it takes \['until', 'hold'\]"):
        to_task(compose("config", overrides=["start={name:curriculum,end:3}"]))
    with pytest.raises(ValueError, match="known start states"):
        to_task(compose("config", overrides=["start={until:0.5}"]))


def test_visual_only_geoms_from_the_command_line():
    """env.robot.visual_only=[...] reaches the task config and the scene it builds (the study's nohand cell)."""
    from standup.sim import scene

    hands = ["left_hand_collision", "right_hand_collision"]
    cfg = to_task(compose("config", overrides=["task=g1_hard", f"env.robot.visual_only=[{','.join(hands)}]"]))
    assert list(cfg.env.robot.visual_only) == hands
    m = scene.build_robot_model(cfg.env.floor, cfg.env.robot)
    assert [int(m.geom_contype[m.geom(n).id]) for n in hands] == [0, 0]
    assert int(m.geom_contype[m.geom("left_wrist_collision").id]) == 1  # the wrist still collides
    assert list(to_task(compose("config")).env.robot.visual_only) == []  # the default: every geom collides


def test_auto_init_is_the_shipped_hard_stage_with_the_tasks_actor_observation():
    """init_checkpoint=auto: g1_soft fine-tunes policies/g1_hard_default.pt (the paper's observation), g1_robust
    the proprioceptive policies/g1_hard_proprio_default.pt, whose actor terms are g1_robust's (it adds sensor noise)."""
    from standup.jobs.train import observation_differences

    robust = tasks.make_task("g1_robust")
    assert robust.init_checkpoint == "auto" and robust.agent.max_iterations == 800
    init = resolve_init_checkpoint("auto", "default", "g1_robust")
    assert Path(init).name == "g1_hard_proprio_default.pt"
    diffs = observation_differences(init, robust)
    assert diffs and all(d.startswith("policy.noise.") for d in diffs), diffs
    soft = resolve_init_checkpoint("auto", "default", "g1_soft")
    assert Path(soft).name == "g1_hard_default.pt" and observation_differences(soft, tasks.make_task("g1_soft")) == []
    assert any(d.startswith("policy.terms") for d in observation_differences(soft, robust))  # the paper's actor
    with pytest.raises(ValueError, match="g1_hard_proprio_default.pt"):
        resolve_init_checkpoint("auto", "/data/clip.csv", "g1_robust")


def test_next_stage_overrides_take_a_task_or_quoted_overrides_and_carry_the_demonstration(tmp_path):
    from standup.jobs.train import compose_next_stage, next_stage_overrides

    first = compose("config", overrides=["task=g1_hard", "seed=3", "motion=roll", "agent.max_iterations=360",
                                         "then=g1_soft"])
    assert next_stage_overrides(first, tmp_path) == [
        "motion=roll", "seed=3", "device=auto", "logger=tensorboard", "wandb_project=standup",
        f"init_checkpoint={tmp_path}", "task=g1_soft"]
    nxt, _ = compose_next_stage(first, tmp_path)
    task = to_task(nxt)  # the soft task's own iterations, not the first stage's 360
    assert (task.task_name, task.env.motion, nxt.seed, task.agent.max_iterations) == ("g1_soft", "roll", 3, 100)
    assert task.init_checkpoint == str(tmp_path) and task.env.floor.name == "soft"

    first.then = "task=g1_soft seed=7 agent.max_iterations=40 'checkpoint_dir=a b'"  # named here: not carried over
    out = next_stage_overrides(first, None)
    assert out[-4:] == ["task=g1_soft", "seed=7", "agent.max_iterations=40", "checkpoint_dir=a b"]
    assert "seed=3" not in out and not any(o.startswith("init_checkpoint=") for o in out)
    assert to_task(compose_next_stage(first, None)[0]).agent.max_iterations == 40


@pytest.mark.parametrize("then, error", [
    ("agent.max_iterations=40", "name the next stage's task"),
    ("task=g1_soft resume=logs/x", "resume= has no place"),
    ("task=g1_soft then=g1_hard", "then= has no place"),
    ("task=g1_soft 100", "are not overrides"),
    ("  ", "expected a task name"),
])
def test_next_stage_overrides_name_what_is_wrong(then, error):
    from standup.jobs.train import next_stage_overrides

    cfg = compose("config", overrides=["task=g1_hard"])
    cfg.then = then
    with pytest.raises(ValueError, match=error):
        next_stage_overrides(cfg, None)


def test_then_is_refused_under_torchrun_before_anything_runs(monkeypatch):
    from standup.jobs.train import run_stages

    monkeypatch.setenv("WORLD_SIZE", "2")
    with pytest.raises(ValueError, match="torchrun's ranks"):
        run_stages(compose("config", overrides=["task=g1_hard", "then=g1_soft"]))


def test_recipe_sets_its_values_per_task_and_the_command_line_wins():
    """recipe=fast (tasks/recipes.py): each task's settings of the recipe, the top-level start= included; a key
    named on the command line keeps its value; recipe=null (the default) is the task's own, the paper's."""
    from standup.jobs.train import apply_recipe

    def task_of(*overrides):
        return to_task(apply_recipe(compose("config", overrides=list(overrides)), list(overrides)))

    own = task_of("task=g1_hard")
    assert (own.agent.num_envs, own.agent.num_steps_per_env, own.agent.max_iterations) == (4096, 24, 720)
    fast = task_of("task=g1_hard", "recipe=fast")
    a = fast.agent
    assert (a.num_envs, a.num_steps_per_env, a.max_iterations, a.init_noise_std) == (8192, 12, 260, 0.8)
    assert a.sync_free_update is True and a.matmul_precision == "high"
    assert a.num_envs * a.num_steps_per_env == own.agent.num_envs * own.agent.num_steps_per_env  # same samples
    assert fast.env.events["start_frame"].params["start_frames"] == -1  # start=curriculum
    assert fast.env.curriculum["start_state"].params["end"] == 6
    mine = task_of("task=g1_hard", "recipe=fast", "agent.num_envs=4096", "start=paper")
    assert mine.agent.num_envs == 4096 and mine.agent.num_steps_per_env == 12  # the command line wins, key by key
    assert mine.env.events["start_frame"].params["start_frames"] == 6 and "start_state" not in mine.env.curriculum
    soft = task_of("task=g1_soft", "recipe=fast")  # 200 iterations (the task's 100), the paper's starts and std
    assert (soft.agent.num_envs, soft.agent.max_iterations, soft.agent.init_noise_std) == (8192, 200, 1.0)
    assert to_task(compose("config", overrides=["task=g1_soft"])).agent.max_iterations == 100
    assert soft.env.events["start_frame"].params["start_frames"] == 6
    cfg = compose("config", overrides=["task=g1_hard"])
    assert apply_recipe(cfg, []) is cfg  # recipe=null: nothing changes


def test_recipe_errors_name_what_there_is_and_then_carries_it(tmp_path):
    from standup.jobs.train import apply_recipe, compose_next_stage, next_stage_overrides

    with pytest.raises(ValueError, match=r"recipe='quick': known recipes \['fast'\]"):
        apply_recipe(compose("config", overrides=["recipe=quick"]), [])
    with pytest.raises(ValueError, match="has settings for the tasks .*'g1_hard', 'g1_soft'.*not 'g1_robust'"):
        apply_recipe(compose("config", overrides=["task=g1_robust", "recipe=fast"]), [])
    first = compose("config", overrides=["task=g1_hard", "recipe=fast", "then=g1_soft"])
    words = next_stage_overrides(first, tmp_path)
    assert "recipe=fast" in words  # the next stage trains with the same recipe
    nxt, words = compose_next_stage(first, tmp_path)
    second = to_task(apply_recipe(nxt, words)).agent  # the recipe's soft stage: its worlds and its 200 iterations
    assert (second.num_envs, second.max_iterations) == (8192, 200)
