"""Jobs: the code that wires config, env, runner and evaluation together (the console scripts call these).

``train`` (tools/train.py, standup-train), ``play`` (tools/play.py, standup-play) and ``training`` (the rsl_rl
runner glue: AgentCfg -> rsl_rl config, atomic resumable checkpoints, torchrun); ``robustness``
(tools/robustness.py) and ``success_curve`` (tools/success_curve.py) play checkpoints over a grid of conditions and
against the training's wall-clock. Nothing below this layer
(envs, managers, mdp, sim, motion, eval) imports it.
"""
