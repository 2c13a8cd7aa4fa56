"""Evaluation: rollout recording, the paper's metrics, plots, offscreen rendering, floor drop test.

Import submodules directly (``from standup.eval.render import render_video``): ``render`` must pick
its OpenGL backend before anything creates a GL context, so this package imports nothing eagerly.
"""
