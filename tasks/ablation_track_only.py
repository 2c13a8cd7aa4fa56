"""ablation_track_only: the paper's ablation, r_t = r_track only (no standing terms, no penalties)."""

from standup.config import TaskCfg
from tasks import mdp_tables as t
from tasks.g1_hard import g1_hard


def ablation_track_only() -> TaskCfg:
    task = g1_hard()
    task.task_name = "ablation_track_only"
    task.env.rewards = t.tracking_rewards(gate=None)
    return task
