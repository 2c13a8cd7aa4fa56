"""Rolling without slipping (key-pose option ``no_slip: true``): in the segment that ends at such a pose the root
moves over the floor so that the geoms touching it do not slide on average.

A body that rolls over its side travels sideways; a reference that rolls in place (its root's floor position
interpolated between key poses) drags everything it lies on instead, and a tracking policy that rolls as a body
does ends up off the reference. The slide is ``checks.slide_vectors``'s: the horizontal displacement of each
touching geom's material point nearest the floor. A horizontal shift of the root moves every such point alike and
changes no height, so which geoms touch stays the same and one pass is exact: each corrected step moves the root
by minus the mean slide of the geoms touching in both of its frames (the least-squares shift), and every later
frame moves with it. What is left is the geoms' slide relative to one another (a limb swung over the floor).
"""

from __future__ import annotations

import mujoco
import numpy as np

from standup.motion.authoring.checks import slide_vectors


def roll_without_slipping(model: mujoco.MjModel, qpos: np.ndarray, steps: np.ndarray, touch: float = 0.01
                          ) -> tuple[np.ndarray, np.ndarray]:
    """(qpos with the root's x, y moved, the (T, 2) shift [m] of each frame): ``steps`` (T-1,) bool marks the frame
    steps t -> t+1 to correct; a step where nothing touches the floor is left as it is."""
    steps = np.asarray(steps, bool)
    if steps.shape != (len(qpos) - 1,):
        raise ValueError(f"steps must mark the {len(qpos) - 1} frame steps, got shape {steps.shape}")
    _, vec, touching = slide_vectors(model, qpos, touch)
    n = touching.sum(axis=1)
    mean = np.where(n[:, None] > 0, (vec * touching[..., None]).sum(axis=1) / np.maximum(n, 1)[:, None], 0.0)
    delta = np.where(steps[:, None], -mean, 0.0)
    shift = np.vstack([np.zeros((1, 2)), np.cumsum(delta, axis=0)])
    out = qpos.copy()
    out[:, :2] += shift
    return out, shift


def no_slip_steps(key_specs: list[dict], key_times: np.ndarray, t: np.ndarray) -> np.ndarray:
    """(T-1,) bool: the frame steps inside a segment that ends at a key pose with ``no_slip: true``."""
    mask = np.zeros(len(t) - 1, bool)
    for k in range(1, len(key_specs)):
        if key_specs[k].get("no_slip"):
            mask |= (t[1:] > key_times[k - 1]) & (t[1:] <= key_times[k] + 1e-9)
    return mask
