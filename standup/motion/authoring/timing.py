"""Re-timing a reference motion: play one segment slower, so that a fast human rise becomes one a
robot can follow without the human's momentum.

:func:`slow_segment` warps time smoothly: the output clock runs ``factor`` times faster than the
source's inside [start, end] [s] (the motion there takes ``factor`` times longer), at the source's
rate outside, with quintic ramps of ``ramp`` [s] just inside the segment's ends, so the reference
velocity has no jump. Frames before the segment are unchanged; positions are interpolated (lerp for
root position and joints, slerp for the root quaternion), velocities recomputed by finite differences.
Units: [s], [m], [rad].
"""

from __future__ import annotations

import mujoco
import numpy as np

from standup.motion.authoring.keyposes import smootherstep
from standup.motion.kinematics import slerp
from standup.motion.motion import Motion


def slow_weight(t: np.ndarray, start: float, end: float, ramp: float) -> np.ndarray:
    """0 outside [start, end], 1 inside it beyond ``ramp`` [s] of either end, quintic in between."""
    ramp = max(min(ramp, (end - start) / 2), 1e-9)
    return smootherstep((t - start) / ramp) * smootherstep((end - t) / ramp)


def sample(motion: Motion, t: np.ndarray) -> np.ndarray:
    """(N, nq) qpos at source times ``t`` [s] (within [0, duration]): lerp, slerp for the quaternion."""
    x = np.clip(np.asarray(t, dtype=np.float64) * motion.fps, 0, motion.num_frames - 1)
    i = np.minimum(np.floor(x).astype(int), motion.num_frames - 2)
    s = x - i
    q = (1 - s)[:, None] * motion.qpos[i] + s[:, None] * motion.qpos[i + 1]
    for k in range(len(t)):
        q[k, 3:7] = slerp(motion.qpos[i[k], 3:7], motion.qpos[i[k] + 1, 3:7], s[k:k + 1])[0]
    return q


def slow_segment(motion: Motion, model: mujoco.MjModel, start: float, end: float, factor: float,
                 ramp: float = 0.2) -> Motion:
    """``motion`` with [start, end] [s] played ``factor`` (>= 1) times slower; see the module docstring.
    The result lasts duration + (factor - 1) * the integral of :func:`slow_weight` longer."""
    if not 0 <= start < end <= motion.duration:
        raise ValueError(f"slow_segment: need 0 <= start < end <= {motion.duration:.3f} s, got [{start}, {end}]")
    if not factor >= 1:
        raise ValueError(f"slow_segment: factor must be >= 1 (a slower segment), got {factor}")
    fine = np.linspace(0.0, motion.duration, 20 * motion.num_frames)  # source clock
    rate = 1.0 + (factor - 1.0) * slow_weight(fine, start, end, ramp)  # d(output time) / d(source time)
    out_t = np.r_[0.0, np.cumsum((rate[1:] + rate[:-1]) / 2 * np.diff(fine))]
    frames = np.arange(int(np.floor(out_t[-1] * motion.fps + 1e-9)) + 1) / motion.fps
    src_t = np.interp(frames, out_t, fine)
    source = f"{motion.source} (slowed x{factor:g} over {start:g}-{end:g} s, ramps {ramp:g} s)"
    prep = {**motion.preprocessing, "slow": [float(start), float(end), float(factor), float(ramp)]}
    return Motion.from_qpos(model, sample(motion, src_t), motion.fps, source, motion.joint_names, prep)
