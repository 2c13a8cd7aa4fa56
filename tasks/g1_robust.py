"""g1_robust: one stand-up policy for any floor softness, observing only what a real G1 measures (issue #24).

Actor: proprioception (``mdp_tables.proprio_observations``, with sensor noise); critic: the privileged state
(asymmetric actor-critic, rsl_rl observation groups "policy" and "critic"). Every world draws its floor
(time constant 0.02-0.2 s, friction 0.4-1.2), masses, centres of mass, PD gains, action latency (0-2 steps),
heading and start position at each reset and is pushed during the rise (``mdp_tables.robust_randomisation``);
the softness, latency and push ranges widen over training (``mdp_tables.robust_curriculum``).

Stage 2 of hard -> randomised: fine-tuned for 800 iterations (78.6 M samples at 4096 worlds) from a g1_hard
policy with the same actor observation, ``python tools/train.py task=g1_hard obs=proprio`` (the paper's
g1_hard/g1_soft policies observe root height and world velocities and cannot initialise it);
``init_checkpoint=auto`` is the shipped one, ``policies/g1_hard_proprio_default.pt``. That recipe made the
shipped ``policies/g1_robust_default.pt`` (policies/README.md). One stage from scratch,
``init_checkpoint=null agent.max_iterations=2000``, still lay on the floor at 740 of 2000 iterations (seed 1).
"""

from standup.config import TaskCfg
from standup.sim import floor
from standup.tasks import mdp_tables as t
from standup.tasks.g1_hard import g1_hard


def g1_robust() -> TaskCfg:
    task = g1_hard()
    task.task_name = "g1_robust"
    task.env.floor = floor.soft()  # the compiled floor; every world redraws its own at each reset
    task.env.observations = t.proprio_observations(noise=t.PROPRIO_NOISE)
    task.env.events = {**t.reset_events(std_q=0.005, std_qd=0.005), **t.robust_randomisation()}
    task.env.curriculum = t.robust_curriculum()
    task.agent.max_iterations = 800  # 78.6 M samples at 4096 worlds; the curriculum widens the ranges over them
    task.init_checkpoint = "auto"  # standup/jobs/train.py SHIPPED_HARD["g1_robust"]: the proprioceptive hard stage
    return task
