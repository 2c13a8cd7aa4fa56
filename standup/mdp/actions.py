"""Action terms. The stand-up task's action is a residual on the reference's joint positions (paper, Sec. II-A)."""

from __future__ import annotations

import torch

from standup.managers.terms import register
from standup.sim.scene import column_index


@register("action", "residual_joint_position")
class ResidualJointPosition:
    """PD targets q_cmd = clip(q_ref + scale * clip(a, -clip, clip), joint limits), with q_ref the joint
    positions of command term ``command`` (its ``joint_pos_target``) at the step the action is taken; a
    reset world holds its reset pose. One action per actuator. The env's ``ctrl_transforms`` (e.g. action
    latency) then act on the whole target q_cmd, as a robot's delayed command would."""

    def __init__(self, env, command: str = "motion", scale: float = 0.25, clip: float = 1.0):
        self.env, self.command, self.scale, self.clip = env, command, scale, clip
        self.dim = env.mj_model.nu
        dev = env.device
        self.low = torch.as_tensor(env.robot.ctrl_low, dtype=torch.float32, device=dev)
        self.high = torch.as_tensor(env.robot.ctrl_high, dtype=torch.float32, device=dev)
        self._joints = column_index(env.robot.qpos_adr)
        self.target = torch.zeros(env.num_envs, self.dim, device=dev)  # q_ref the last action was added to
        self._action = self.target

    def process(self, actions: torch.Tensor) -> torch.Tensor:
        self._action = actions.clamp(-self.clip, self.clip)
        return self._action

    def apply(self):
        self.target = self.env.command_manager.get_term(self.command).joint_pos_target
        ctrl = (self.target + self.scale * self._action).clamp(self.low, self.high)
        for transform in self.env.ctrl_transforms:  # e.g. action latency; env.actions stays the policy's
            ctrl = transform(self.env, ctrl)
        self.env.sim.ctrl[:] = ctrl

    def reset(self, mask: torch.Tensor):
        hold = self.env.reset_qpos[:, self._joints].clamp(self.low, self.high)
        self.env.sim.ctrl[:] = torch.where(mask.unsqueeze(-1), hold, self.env.sim.ctrl)
