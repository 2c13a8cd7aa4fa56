"""Command terms. The stand-up task's command is its reference motion (paper, Sec. II).

:class:`ReferenceMotion` owns the motion, each world's start frame, the frame index that follows from
elapsed time, the phase, the reference state at that frame, and the paper's phase gates that reward
terms name as their ``gate``. It also defines the episode: the motion's duration plus a hold time.
"""

from __future__ import annotations

import math

import torch

from standup.managers.command_manager import UPDATE_STAGES
from standup.managers.terms import register
from standup.mdp.gates import phase_gates
from standup.motion import load_motion

ROOT_VELOCITY = ("finite_difference", "zero")
ROOT_QVEL = 6  # a free root joint's velocity columns (linear, angular)


@register("command", "reference_motion")
class ReferenceMotion:
    """A reference motion played from each world's start frame: i_t = start + round(t * fps), held at the
    last frame. ``update_after`` picks when the frame advances in a step: ``"step"`` (right after the
    physics, so rewards score the new state against the frame it reached) or ``"reward"`` (after the
    rewards, which then score it against the frame the action aimed at). ``root_velocity="zero"``
    zeroes the reference's root velocity. Gates: w_t = clip((phi - gate_start) / gate_span, 0, 1)
    ("stand"), w_track = 1 - gate_track_drop * w_t ("track")."""

    gate_names = ("stand", "track")

    def __init__(self, env, motion: str = "default", height: str = "ground", hand_carry_s: float = 0.0,
                 root_velocity: str = "finite_difference", hold_time_s: float = 2.0, update_after: str = "step",
                 gate_start: float = 0.65, gate_span: float = 0.35, gate_track_drop: float = 0.5):
        if root_velocity not in ROOT_VELOCITY:
            raise ValueError(f"reference_motion: root_velocity must be one of {ROOT_VELOCITY}, got {root_velocity!r}")
        if update_after not in UPDATE_STAGES:
            raise ValueError(f"reference_motion: update_after must be one of {UPDATE_STAGES}, got {update_after!r}")
        self.env = env
        self.update_after = update_after
        self.gate_params = (gate_start, gate_span, gate_track_drop)
        self.motion = load_motion(motion, env.mj_model, height=height, hand_carry_s=float(hand_carry_s))
        dev, f32 = env.device, torch.float32
        self.motion_qpos = torch.as_tensor(self.motion.qpos, dtype=f32, device=dev)
        self.motion_qvel = torch.as_tensor(self.motion.qvel, dtype=f32, device=dev)
        if root_velocity == "zero":
            self.motion_qvel[:, :ROOT_QVEL] = 0.0
        self.fps = float(self.motion.fps)
        self.num_frames = self.motion.num_frames
        self.episode_steps = math.ceil(self.motion.duration / env.dt) + int(round(hold_time_s / env.dt))
        from standup.sim.scene import column_index

        self._joints = column_index(env.robot.qpos_adr)
        self.start_frame = torch.zeros(env.num_envs, dtype=torch.long, device=dev)
        self._update()

    def _update(self):
        t = self.env.episode_length_buf.to(torch.float32) * self.env.dt
        idx = self.start_frame + torch.round(t * self.fps).long()
        self.index = idx.clamp(max=self.num_frames - 1)
        self.qpos = self.motion_qpos[self.index]
        self.qvel = self.motion_qvel[self.index]
        for transform in self.env.reference_transforms:  # e.g. each world's reference turned with its start pose
            self.qpos, self.qvel = transform(self.env, self.qpos, self.qvel)
        self.phase = self.index.to(torch.float32) / max(1, self.num_frames - 1)

    def update(self, stage: str):
        if stage == self.update_after:
            self._update()

    def reset(self, mask: torch.Tensor):
        self._update()  # a function of each world's start frame and elapsed time: exact for every world

    @property
    def joint_pos_target(self) -> torch.Tensor:
        """The reference's actuated joint positions (num_envs, nu), actuator order."""
        return self.qpos[:, self._joints]

    def gates(self) -> dict[str, torch.Tensor]:
        return phase_gates(self.phase, *self.gate_params)

    def episode_log(self, done: torch.Tensor) -> dict[str, torch.Tensor]:
        return {"final_pelvis_height": torch.where(done, self.env.qpos[:, 2], 0.0).nan_to_num().sum()}
