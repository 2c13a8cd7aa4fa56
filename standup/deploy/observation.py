"""The policy observation in numpy, block by block, as ``standup/mdp/observations.py`` builds it on the GPU.

Each block is named by the observation term that makes it in training (``tasks/mdp_tables.py``); its
size and units go into ``policy.json`` and a runtime rebuilds the vector from that layout. The paper's
terms (g1_hard, g1_soft) and the proprioceptive ones of g1_robust's actor (IMU gravity and gyro, encoders,
reference, clock, last action); a privileged critic group is never exported.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from functools import partial
from typing import Callable

import numpy as np

NJ = 29  # actuated joints


@dataclass(frozen=True)
class State:
    """Everything the observation reads at one policy step (MuJoCo conventions, float64)."""

    qpos: np.ndarray  # (36,) root x y z [m, world], root (pelvis) quat w x y z [world], 29 joints [rad]
    qvel: np.ndarray  # (35,) root linear velocity [m/s, world], pelvis angular velocity [rad/s, pelvis frame], joints [rad/s]
    ref_qpos: np.ndarray  # (36,) reference frame i_t
    ref_qvel: np.ndarray  # (35,)
    stand_qpos: np.ndarray  # (36,) the `stand` keyframe
    phase: float  # i_t / (N - 1)
    action: np.ndarray  # (29,) the action just applied, clipped to [-1, 1] (0 after a reset)
    prev_action: np.ndarray | None = None  # (29,) the one before it (policies with last_action delay 1)


@dataclass(frozen=True)
class Block:
    size: int
    units: str
    sensors: str  # what a real robot needs to provide it
    fn: Callable[..., np.ndarray]  # fn(state, **params)
    params: dict = field(default_factory=dict)  # parameter -> its allowed values (as the torch term takes them)


_ROOT_Q = "root height z [m, world], root orientation quaternion w x y z [world frame], 29 joint angles [rad]"
_ROOT_V = ("root linear velocity x y z [m/s, world frame], root angular velocity x y z [rad/s, pelvis frame], "
           "29 joint velocities [rad/s]")
_JOINTS = "joint encoders"
_BASE_Q = "root height (not measured on a G1: state estimation), orientation (IMU, yaw drifts), joint encoders"
_IMU_Q = "IMU orientation (pelvis; only its tilt is used, yaw may drift)"
_BASE_V = "world linear velocity (not measured on a G1: state estimation), IMU gyro, joint encoders"


def gravity_in_frame(quat: np.ndarray) -> np.ndarray:
    """R(quat)^T (0, 0, -1): world gravity's direction in the frame of orientation ``quat`` (w x y z), as
    ``standup.torch_math.quat_rotate_inverse`` computes it."""
    w, u = quat[0], -np.asarray(quat[1:], dtype=np.float64)
    v = np.array([0.0, 0.0, -1.0])
    t = 2.0 * np.cross(u, v)
    return v + w * t + np.cross(u, t)


BLOCKS: dict[str, Block] = {
    "base_qpos": Block(34, _ROOT_Q, _BASE_Q, lambda s: s.qpos[2:]),
    "base_qvel": Block(35, _ROOT_V, _BASE_V, lambda s: s.qvel),
    "ref_qpos": Block(34, "reference " + _ROOT_Q, "reference motion file", lambda s: s.ref_qpos[2:]),
    "ref_qvel": Block(35, "reference " + _ROOT_V, "reference motion file", lambda s: s.ref_qvel),
    "joint_pos_error": Block(NJ, "q - q_ref, 29 joints [rad]", _JOINTS, lambda s: s.qpos[7:] - s.ref_qpos[7:]),
    "joint_vel_error": Block(NJ, "qdot - qdot_ref, 29 joints [rad/s]", _JOINTS, lambda s: s.qvel[6:] - s.ref_qvel[6:]),
    "stand_pose_error": Block(NJ, "q - q_stand, 29 joints [rad]", _JOINTS, lambda s: s.qpos[7:] - s.stand_qpos[7:]),
    "phase": Block(1, "i_t / (N - 1), reference progress [0, 1]", "the controller's clock", lambda s: np.array([s.phase])),
    # delay 1: the action before the one just applied, which policies trained before the last-action fix
    # observed (standup/mdp/observations.py)
    "last_action": Block(NJ, "the action just applied, clip(a_t, -1, 1) (delay 0), or the one before it (delay 1); "
                         "0 after a reset [1]", "the controller",
                         lambda s, delay=0: s.action if delay == 0 else s.prev_action, {"delay": (0, 1)}),
    # proprioceptive terms (g1_robust's actor, tasks/mdp_tables.py: proprio_observations): what a G1 measures
    "projected_gravity": Block(3, "gravity direction R_pelvis^T (0, 0, -1) in the pelvis frame, unit [1] "
                               "((0, 0, -1) upright; no yaw)", _IMU_Q, lambda s: gravity_in_frame(s.qpos[3:7])),
    "base_ang_vel": Block(3, "pelvis angular velocity x y z [rad/s, pelvis frame]", "IMU gyro (pelvis)",
                          lambda s: s.qvel[3:6]),
    "joint_pos": Block(NJ, "q, 29 joint angles [rad]", _JOINTS, lambda s: s.qpos[7:]),
    "joint_vel": Block(NJ, "qdot, 29 joint velocities [rad/s]", _JOINTS, lambda s: s.qvel[6:]),
    "ref_joint_pos": Block(NJ, "q_ref, 29 reference joint angles [rad]", "reference motion file",
                           lambda s: s.ref_qpos[7:]),
    "ref_joint_vel": Block(NJ, "qdot_ref, 29 reference joint velocities [rad/s]", "reference motion file",
                           lambda s: s.ref_qvel[6:]),
    "ref_projected_gravity": Block(3, "gravity direction in the reference pelvis frame, R_ref^T (0, 0, -1) [1]",
                                   "reference motion file", lambda s: gravity_in_frame(s.ref_qpos[3:7])),
}
def block_of(term: str, params: dict) -> Block:
    """The block of ``term`` with its ``fn`` bound to ``params`` (each checked against the block's allowed values)."""
    b = BLOCKS[term]
    for k, v in params.items():
        if k not in b.params or v not in b.params[k]:
            raise ValueError(f"observation term {term!r}: params {params} are not supported by the deploy blocks "
                             f"(supported: {b.params or 'none'})")
    return replace(b, fn=partial(b.fn, **params)) if params else b


def layout(terms: dict, noise: dict | None = None) -> list[dict]:
    """``[{name, term, start, stop, size, units, sensors, noise_std}]`` for an observation group's
    ``{name: TermCfg}``; ``noise`` is the group's training-time sensor noise (term name -> std), recorded only."""
    noise = dict(noise or {})
    out, start = [], 0
    for name, term in terms.items():
        func, params = _func_params(term)
        if func not in BLOCKS:
            raise KeyError(f"observation term {name!r} uses {func!r}, which has no deploy block; known: {sorted(BLOCKS)}")
        b = block_of(func, params)
        out.append(dict(name=name, term=func, params=params, start=start, stop=start + b.size, size=b.size,
                        units=b.units, sensors=b.sensors, noise_std=float(noise.get(name, 0.0))))
        start += b.size
    return out


def _func_params(term) -> tuple[str, dict]:
    if isinstance(term, dict):
        return term["func"], dict(term.get("params") or {})
    return term.func, dict(term.params or {})


def check_layout(blocks: list[dict], size: int, history: int = 1) -> None:
    """The blocks tile [0, size / history) in order, each with its term's size and parameters the block takes
    (the input stacks ``history`` such vectors, newest first)."""
    if isinstance(history, bool) or int(history) != history or history < 1:
        raise ValueError(f"observation history must be a whole number of policy steps >= 1, got {history!r}")
    if size % int(history):
        raise ValueError(f"the policy input has {size} elements, not a whole number of {history} stacked steps")
    size //= int(history)
    pos = 0
    for b in blocks:
        if b["term"] not in BLOCKS:
            raise KeyError(f"observation block {b['name']!r}: unknown term {b['term']!r}; known: {sorted(BLOCKS)}")
        block_of(b["term"], b.get("params") or {})  # its params are ones the block takes
        if b["start"] != pos or b["stop"] - b["start"] != BLOCKS[b["term"]].size:
            raise ValueError(f"observation block {b['name']!r} spans [{b['start']}, {b['stop']}), expected "
                             f"[{pos}, {pos + BLOCKS[b['term']].size})")
        pos = b["stop"]
    if pos != size:
        raise ValueError(f"observation blocks add up to {pos}, the policy input has {size}"
                         + (f" per step ({history} stacked)" if history > 1 else ""))


def build(blocks: list[dict], state: State) -> np.ndarray:
    """The observation vector (float64) for ``state``, in the layout's order."""
    return np.concatenate([np.asarray(BLOCKS[b["term"]].fn(state, **(b.get("params") or {})), dtype=np.float64)
                           for b in blocks])


class History:
    """The stacked input of a policy trained with an observation history (``ObservationGroupCfg.history``):
    [o_t, o_{t-1}, ..., o_{t-H+1}], newest first; after a reset every slot holds the first observation."""

    def __init__(self, history: int):
        self.history = int(history)
        self.frames: list[np.ndarray] = []

    def push(self, frame: np.ndarray, fresh: bool) -> np.ndarray:
        """Add this step's ``frame`` (``fresh``: the first of an episode) and return the stacked input."""
        frame = np.asarray(frame, dtype=np.float64)
        self.frames = [frame] * self.history if fresh or not self.frames else [frame] + self.frames[:-1]
        return np.concatenate(self.frames)
