"""g1_soft: stage 2, fine-tuned from a g1_hard checkpoint on the compliant floor.

Paper: lr 3e-4 -> 1e-4, entropy 0.003 -> 0.001, observation-normaliser statistics kept,
reset-noise curriculum sigma_q 0.005 -> 0.030, sigma_qdot 0.005 -> 0.100 over training.
"""

from standup.config import TaskCfg
from standup.sim import floor
from standup.tasks import mdp_tables as t
from standup.tasks.g1_hard import g1_hard


def g1_soft() -> TaskCfg:
    task = g1_hard()
    task.task_name = "g1_soft"
    task.env.floor = floor.soft()
    task.env.curriculum = t.reset_noise_curriculum()
    task.agent.learning_rate = 1.0e-4
    task.agent.entropy_coef = 0.001
    task.agent.schedule = "fixed"
    task.agent.max_iterations = 100  # 9.8 M samples at 4096 worlds; the noise curriculum spans them
    task.init_checkpoint = "auto"
    return task
