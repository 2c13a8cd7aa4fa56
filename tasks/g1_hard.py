"""g1_hard: stage 1, the full reward on MuJoCo's default (hard) contact."""

from standup.config import EnvCfg, TaskCfg
from standup.sim import floor
from tasks import mdp_tables as t


def g1_hard() -> TaskCfg:
    env = EnvCfg(
        motion="${motion}",
        floor=floor.hard(),
        observations=t.observations(),
        rewards=t.full_reward(),
        terminations=t.terminations(),
        events=t.reset_events(std_q=0.005, std_qd=0.005),
        curriculum={},
    )
    return TaskCfg(task_name="g1_hard", env=env)
