"""Recipes: named sets of training settings over a task's own, chosen with the top-level ``recipe=<name>``
(``python tools/train.py task=g1_hard recipe=fast then=g1_soft``). ``recipe=null`` (the default) trains the tasks
as they are: the paper's protocol. Each recipe gives, per task, the overrides it applies, as dotted keys of the
composed config (``agent.*``, ``env.*``, the top-level ``start``); an override on the command line wins over the
recipe's value of the same key. The recipe is applied when a run starts (``standup.jobs.train.apply_recipe``), so
the run's saved ``config.yaml`` holds the values it trained with, and ``then=`` passes the recipe on to the next
stage. What each recipe measured: ``policies/README.md`` (the study cells ``fast_ssc_8k_sf_std08_h260s200`` and
``fast`` train ``fast``).
"""

from __future__ import annotations

# fast: both stages at 8192 worlds x 12 steps a rollout (the same 98,304 samples an iteration and the same PPO
# minibatches as the tasks' 4096 x 24, with twice the worlds stepped at once), the sync-free PPO update and TF32
# matmuls for actor and critic; the hard stage shortened to 260 of its 720 iterations, its start frames drawn over
# the whole motion and narrowed to the paper's first 6 by 70 % of training, its action std starting at 0.8; the soft
# stage lengthened from its 100 iterations to 200 (the study cell fast_ssc_8k_sf_std08_h260s200: both seeds stood on
# soft, 1000 of 1000 noisy worlds each, where 360 + 100 stood in one seed of two; policies/README.md, 2026-12-24).
FAST_EVERY_STAGE = {
    "agent.num_envs": 8192,
    "agent.num_steps_per_env": 12,
    "agent.sync_free_update": True,
    "agent.matmul_precision": "high",
}
FAST_HARD = {"agent.max_iterations": 260, "agent.init_noise_std": 0.8, "start": "curriculum"}
FAST_SOFT = {"agent.max_iterations": 200}

RECIPES: dict[str, dict[str, dict]] = {
    "fast": {
        "g1_hard": {**FAST_EVERY_STAGE, **FAST_HARD},
        "g1_soft": {**FAST_EVERY_STAGE, **FAST_SOFT},
    },
}


def recipe_overrides(name: str, task_name: str) -> dict:
    """The overrides recipe ``name`` applies to task ``task_name``; an unknown recipe, or a task the recipe has no
    settings for, is an error that names what there is."""
    if name not in RECIPES:
        raise ValueError(f"recipe={name!r}: known recipes {sorted(RECIPES)} (or null: the tasks' own settings)")
    if task_name not in RECIPES[name]:
        raise ValueError(f"recipe={name!r} has settings for the tasks {sorted(RECIPES[name])}, not {task_name!r}: "
                         "drop recipe= for it (recipe=null)")
    return dict(RECIPES[name][task_name])
