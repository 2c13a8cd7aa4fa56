"""The stand-up environment: the generic manager-based env configured with the stand-up terms.

Its command is the reference motion (``standup.mdp.commands.ReferenceMotion``: frame index, phase, start
frame, phase gates, episode length) and its action the residual PD target
q_cmd = clip(q_ref + s_a a, joint limits) (``standup.mdp.actions.ResidualJointPosition``); both are built
from the flat ``EnvCfg`` keys (``motion``, ``action_scale``, ``reward_frame``, ...), so saved configs and
command-line overrides keep their names. The reference's state is readable on the env (``env.ref_qpos``,
``env.phase``, ...) for the observation, reward and event terms.
"""

from __future__ import annotations

from functools import cached_property

import torch

from standup.config import EnvCfg
from standup.envs.manager_based_rl_env import DEFAULT_LOG_INTERVAL, ManagerBasedRLEnv
from standup.managers.terms import ActionTermCfg, CommandTermCfg
from standup.mdp.commands import ROOT_VELOCITY

REWARD_FRAMES = ("next", "commanded")
MOTION, JOINT_POS = "motion", "joint_pos"  # the names of the command and action terms


def command_terms(cfg: EnvCfg) -> dict[str, CommandTermCfg]:
    gate = cfg.phase_gate
    params = dict(motion=cfg.motion, height=cfg.motion_height, hand_carry_s=cfg.motion_hand_carry,
                  root_velocity=cfg.ref_root_velocity, hold_time_s=cfg.stand_time,
                  update_after="reward" if cfg.reward_frame == "commanded" else "step",
                  gate_start=gate.start, gate_span=gate.span, gate_track_drop=gate.track_drop)
    return {MOTION: CommandTermCfg("reference_motion", params)}


def action_terms(cfg: EnvCfg) -> dict[str, ActionTermCfg]:
    return {JOINT_POS: ActionTermCfg("residual_joint_position", {"command": MOTION, "scale": cfg.action_scale})}


class StandUpEnv(ManagerBasedRLEnv):
    def __init__(self, cfg: EnvCfg, num_envs: int, device: str | None = "auto", *,
                 log_interval: int = DEFAULT_LOG_INTERVAL, training_horizon: int = 0):
        if cfg.reward_frame not in REWARD_FRAMES:
            raise ValueError(f"env.reward_frame must be one of {REWARD_FRAMES}, got {cfg.reward_frame!r}")
        if cfg.ref_root_velocity not in ROOT_VELOCITY:  # the command term's choices, named by the env's key
            raise ValueError(f"env.ref_root_velocity must be one of {ROOT_VELOCITY}, got {cfg.ref_root_velocity!r}")
        super().__init__(cfg, num_envs, device, commands=command_terms(cfg), actions=action_terms(cfg),
                         log_interval=log_interval, training_horizon=training_horizon)

    # -- the reference motion (the command term's state) ------------------------------------------
    @property
    def reference(self):
        return self.command_manager.get_term(MOTION)

    motion = property(lambda self: self.reference.motion)
    motion_qpos = property(lambda self: self.reference.motion_qpos)
    motion_qvel = property(lambda self: self.reference.motion_qvel)
    motion_fps = property(lambda self: self.reference.fps)
    num_frames = property(lambda self: self.reference.num_frames)
    ref_index = property(lambda self: self.reference.index)
    ref_qpos = property(lambda self: self.reference.qpos)
    ref_qvel = property(lambda self: self.reference.qvel)
    phase = property(lambda self: self.reference.phase)

    @property
    def start_frame(self) -> torch.Tensor:
        return self.reference.start_frame

    @start_frame.setter
    def start_frame(self, value: torch.Tensor):  # written by the reset event reset_to_reference
        self.reference.start_frame = value

    def reward_gates(self) -> dict[str, torch.Tensor]:
        """The paper's phase gates ("stand", "track") at the current phase."""
        return self.reference.gates()

    # -- the action and the goal pose ----------------------------------------------------------------
    @property
    def ref_qpos_at_action(self) -> torch.Tensor:
        """The reference joint positions the last action was added to."""
        return self.action_manager.get_term(JOINT_POS).target

    ctrl_low = property(lambda self: self.action_manager.get_term(JOINT_POS).low)  # the joint limits q_cmd is clipped to
    ctrl_high = property(lambda self: self.action_manager.get_term(JOINT_POS).high)

    @cached_property
    def stand_qpos(self) -> torch.Tensor:
        """q_stand: the robot's ``stand`` keyframe (h_stand = its root height)."""
        return torch.as_tensor(self.robot.stand_qpos, dtype=torch.float32, device=self.device)

    # -- checkpoints: the training counters and which reference the policy tracks ------------------
    def state_dict(self) -> dict:
        """The generic env's counters plus the reference's record (:mod:`standup.motion.provenance`), which
        play, export and a fine-tune compare with the reference they build."""
        from standup.motion.provenance import signature

        return {**super().state_dict(), "motion": signature(self.motion)}
