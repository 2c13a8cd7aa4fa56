# standup: top-level Hydra config. Tasks (tasks/*.py) and floor presets (standup/sim/floor.py) are registered
# in Hydra's ConfigStore (standup.tasks.register_configs).
#   python tools/train.py task=g1_soft floor=soft motion=/path/clip.csv agent.max_iterations=100
defaults:
  - task: g1_hard
  - floor: null          # floor=hard|soft (standup/sim/floor.py PRESETS) replaces the task's floor; env.floor.solref=[...] for custom
  - _self_

motion: default          # "default", a shipped motion name, or a path to a BONES-SEED .csv / .npz
                         # env.motion_height=body|balanced|lift|constant|none changes a .csv motion's height correction
                         # (env.motion_hand_carry=S: its arm fix carried over S seconds; motions/README.md)
obs: null                # null: the task's observation; proprio: what a real G1 measures (actor) + privileged critic
start: null              # null: the task's start states; paper (first 6 frames) | whole (any frame) | curriculum
                         # (whole -> first 6 by 70 % of training) | reverse (last 25 % -> whole by 70 %):
                         # tasks/mdp_tables.py START_STATES;
                         # with parameters: start={name:curriculum,until:0.5}
recipe: null             # null: the tasks' own settings (the paper's protocol); fast: tasks/recipes.py RECIPES
                         # (8192 worlds x 12 steps, 260 hard + 200 soft iterations, ...); a key named here wins over it
device: auto             # auto | cpu | cuda | cuda:N
seed: 1
logger: tensorboard      # tensorboard | wandb (offline works: WANDB_MODE=offline) | jsonl
wandb_project: standup
resume: null             # a run folder: continue from its last (readable) checkpoint
checkpoint_dir: null     # where checkpoints go (default: a new logs/<task>/<time>_seed<seed>_<random>); not another run's
then: null               # a next stage in the same process, from this one's last checkpoint: then=g1_soft, or its
                         # overrides quoted: then='task=g1_soft agent.max_iterations=100 checkpoint_dir=logs/soft'
                         # (motion, seed, device, logger, wandb_project carry over unless named; standup/jobs/train.py)

hydra:
  output_subdir: null    # no .hydra/: the run's resolved config.yaml is its record (and resume= keeps the first one)
  run:                   # the run's own folder (standup/run_dir.py): resume=, checkpoint_dir= or a new unique one
    dir: ${standup_run_dir:${task_name},${seed},${checkpoint_dir},${resume}}
  sweep:
    dir: logs/multirun/${standup_stamp:}
    subdir: ${hydra.job.num}_${task_name}_seed${seed}
  job:
    chdir: false
