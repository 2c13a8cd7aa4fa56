"""Task configs (``standup.tasks``): the paper's MDP written as term tables.

``make_task(name)`` returns a TaskCfg that builds without Hydra (motion "default").
``register_configs()`` puts every task into Hydra's ConfigStore (group ``task``), so that
``python tools/train.py task=g1_soft`` selects one and ``env.rewards.pose.weight=3`` reaches
any term, and every floor preset of ``standup.sim.floor.PRESETS`` (group ``floor``: ``floor=soft``;
play and the API read the same table). Nothing happens on import.
"""

from __future__ import annotations

from standup.tasks.ablation_track_only import ablation_track_only, ablation_track_only_soft
from standup.tasks.g1_hard import g1_hard
from standup.tasks.g1_robust import g1_robust
from standup.tasks.g1_soft import g1_soft

TASKS = {
    "g1_hard": g1_hard,
    "g1_soft": g1_soft,
    "ablation_track_only": ablation_track_only,
    "ablation_track_only_soft": ablation_track_only_soft,
    "g1_robust": g1_robust,
}


def make_task(name: str):
    if name not in TASKS:
        raise KeyError(f"unknown task {name!r}; known tasks: {sorted(TASKS)}")
    return TASKS[name]()


def register_configs():
    from hydra.core.config_store import ConfigStore
    from omegaconf import OmegaConf

    cs = ConfigStore.instance()
    for name, make in TASKS.items():
        # stored untyped so the task merges into the root beside motion/device/seed; the TaskCfg
        # schema is applied again (with type checks) when train/play build the task from it
        node = OmegaConf.to_container(OmegaConf.structured(make()))
        node["env"]["motion"] = "${motion}"  # the top-level `motion=` (conf/config.yaml) picks the reference
        cs.store(group="task", name=name, node=node, package="_global_")
    from standup.sim.floor import PRESETS

    for name, make in PRESETS.items():  # floor=<name> replaces the task's floor
        cs.store(group="floor", name=name, node=OmegaConf.to_container(OmegaConf.structured(make())),
                 package="env.floor")
