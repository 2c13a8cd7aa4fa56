"""g1_hard: stage 1, the full reward on MuJoCo's default (hard) contact."""

from standup.config import EnvCfg, TaskCfg
from standup.sim import floor
from standup.tasks import mdp_tables as t


def g1_hard() -> TaskCfg:
    env = EnvCfg(
        motion="default",  # Hydra: register_configs() makes it follow the top-level `motion`
        floor=floor.hard(),
        observations=t.observations(),
        rewards=t.full_reward(),
        terminations=t.terminations(),
        events=t.reset_events(),  # the paper's reset noise (t.RESET_NOISE_STD)
        curriculum={},
    )
    return TaskCfg(task_name="g1_hard", env=env)
