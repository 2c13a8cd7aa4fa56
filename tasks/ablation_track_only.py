"""ablation_track_only: the paper's ablation, r_t = r_track only (no standing terms, no penalties).

``ablation_track_only_soft`` is its second stage, fine-tuned on the soft floor with exactly the
g1_soft settings, so the ablation compares like with like (paper, Table II).
"""

from standup.config import TaskCfg
from standup.tasks import mdp_tables as t
from standup.tasks.g1_hard import g1_hard
from standup.tasks.g1_soft import g1_soft


def ablation_track_only() -> TaskCfg:
    task = g1_hard()
    task.task_name = "ablation_track_only"
    task.env.rewards = t.tracking_rewards(gate=None)
    return task


def ablation_track_only_soft() -> TaskCfg:
    task = g1_soft()
    task.task_name = "ablation_track_only_soft"
    task.env.rewards = t.tracking_rewards(gate=None)
    task.init_checkpoint = None  # pass init_checkpoint=<an ablation_track_only run>
    return task
