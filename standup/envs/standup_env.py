"""The stand-up environment: scene + reference motion + managers, stepped on batched Warp worlds.

Built: scene -> managers -> per-world model fields the event terms write -> startup events -> reset.
Per policy step (16 ms): q_cmd = clip(q_ref + s_a a, joint limits) -> 8 physics steps ->
terminations -> rewards -> masked in-place reset of finished worlds -> interval events -> observations.
Nothing in ``step()`` synchronises with the host except rsl_rl's own bookkeeping and the
periodic overflow check (every ``sim.overflow_check_interval`` steps).
"""

from __future__ import annotations

import math

import torch
from rsl_rl.env import VecEnv
from tensordict import TensorDict

from standup.config import EnvCfg
from standup.managers import CurriculumManager, EventManager, ObservationManager, RewardManager, TerminationManager
from standup.mdp.gates import phase_gates
from standup.motion import load_motion
from standup.sim.scene import RobotIndex, build_robot_model
from standup.sim.warp_sim import WarpSim
from standup.validate import validate_env


REWARD_FRAMES = ("next", "commanded")
REF_ROOT_VELOCITY = ("finite_difference", "zero")


class StandUpEnv(VecEnv):
    def __init__(self, cfg: EnvCfg, num_envs: int, device: str | None = "auto"):
        validate_env(cfg)
        self.cfg = cfg
        if cfg.reward_frame not in REWARD_FRAMES:
            raise ValueError(f"env.reward_frame must be one of {REWARD_FRAMES}, got {cfg.reward_frame!r}")
        if cfg.ref_root_velocity not in REF_ROOT_VELOCITY:
            raise ValueError(f"env.ref_root_velocity must be one of {REF_ROOT_VELOCITY}, got {cfg.ref_root_velocity!r}")
        self.mj_model = build_robot_model(cfg.floor, cfg.robot)
        self.robot = RobotIndex.from_model(self.mj_model, cfg.robot)
        self.sim = WarpSim(
            self.mj_model, num_envs, device=device, substeps=cfg.sim.frame_skip,
            nconmax=cfg.sim.nconmax, njmax=cfg.sim.njmax,
        )
        self.num_envs = num_envs
        self.num_actions = self.mj_model.nu
        self.device = self.sim.torch_device
        self.dt = cfg.sim.frame_skip * float(self.mj_model.opt.timestep)

        motion = load_motion(cfg.motion, self.mj_model, height=cfg.motion_height)
        self.motion = motion
        dev, f32 = self.device, torch.float32
        self.motion_qpos = torch.as_tensor(motion.qpos, dtype=f32, device=dev)
        self.motion_qvel = torch.as_tensor(motion.qvel, dtype=f32, device=dev)
        if cfg.ref_root_velocity == "zero":
            self.motion_qvel[:, :6] = 0.0
        self.motion_fps = float(motion.fps)
        self.num_frames = motion.num_frames
        self.reward_scale = self.dt if cfg.reward_scale is None else float(cfg.reward_scale)
        self.max_episode_length = math.ceil(motion.duration / self.dt) + int(round(cfg.stand_time / self.dt))

        self.stand_qpos = torch.as_tensor(self.robot.stand_qpos, dtype=f32, device=dev)
        self.ctrl_low = torch.as_tensor(self.robot.ctrl_low, dtype=f32, device=dev)
        self.ctrl_high = torch.as_tensor(self.robot.ctrl_high, dtype=f32, device=dev)
        geom_foot = torch.full((self.mj_model.ngeom,), -1, dtype=torch.long, device=dev)
        for g in self.robot.foot_geoms:
            geom_foot[g] = self.robot.foot_bodies.index(int(self.mj_model.geom_bodyid[g]))
        self._geom_foot = geom_foot

        n = num_envs
        self.qpos, self.qvel = self.sim.qpos, self.sim.qvel  # zero-copy views of the Warp state
        self.episode_length_buf = torch.zeros(n, dtype=torch.long, device=dev)
        self.start_frame = torch.zeros(n, dtype=torch.long, device=dev)
        self.actions = torch.zeros(n, self.num_actions, device=dev)
        self.prev_actions = torch.zeros_like(self.actions)
        self.reset_qpos = torch.zeros_like(self.qpos)
        self.reset_qvel = torch.zeros_like(self.qvel)
        # Hooks for event terms (standup.mdp.randomization): f(env, a) -> a on the clipped action before the
        # PD targets (action latency); f(env) editing env.ref_qpos/ref_qvel per world (a turned start pose).
        self.action_transforms: list = []
        self.reference_transforms: list = []
        self.common_step_counter = 0
        self.training_horizon = 0  # env steps over which curriculum progress goes 0 -> 1 (set by the trainer)
        self.log_interval = cfg.sim.overflow_check_interval
        self.auto_reset = True  # evaluation turns this off to record the state at termination
        # Per-world time limit. The first training episodes end at random times so that the worlds
        # spread over the motion's phases (otherwise every rollout would see one 24-step slice of
        # the reference); after their first reset every world runs the full episode.
        self.episode_horizon = torch.full((n,), self.max_episode_length, dtype=torch.long, device=dev)
        self._update_reference()

        self.curriculum_manager = CurriculumManager(cfg.curriculum, self)
        self.event_manager = EventManager(cfg.events, self)
        self.termination_manager = TerminationManager(cfg.terminations, self)
        self.reward_manager = RewardManager(cfg.rewards, self, gate_names=self.reward_gates())
        # before anything steps (and a CUDA graph records the model's pointers)
        self.sim.expand_model_fields(self.event_manager.model_fields)
        self.event_manager.apply_startup()
        self._reset(torch.ones(n, dtype=torch.bool, device=dev))
        self.observation_manager = ObservationManager(cfg.observations, self)
        self._log_acc = self._new_log_acc()
        self.obs = self.observation_manager.compute()

    # -- reference ----------------------------------------------------------------------------
    def _update_reference(self):
        """Reference frame from elapsed time: i_t = start + round(t * fps), held at the last frame."""
        t = self.episode_length_buf.to(torch.float32) * self.dt
        idx = self.start_frame + torch.round(t * self.motion_fps).long()
        self.ref_index = idx.clamp(max=self.num_frames - 1)
        self.ref_qpos = self.motion_qpos[self.ref_index]
        self.ref_qvel = self.motion_qvel[self.ref_index]
        for transform in self.reference_transforms:
            transform(self)
        self.phase = self.ref_index.to(torch.float32) / max(1, self.num_frames - 1)

    def reward_gates(self) -> dict[str, torch.Tensor]:
        """The per-world factors reward terms may name as their ``gate``: the paper's phase gates."""
        gc = self.cfg.phase_gate
        return phase_gates(self.phase, gc.start, gc.span, gc.track_drop)

    def training_progress(self) -> float:
        if self.training_horizon <= 0:
            return 0.0
        return min(1.0, self.common_step_counter / self.training_horizon)

    # -- contacts and bodies (used by terms) ----------------------------------------------------
    def foot_lin_vel(self) -> torch.Tensor:
        """World linear velocity of the foot body origins, (N, feet, 3)."""
        return self.sim.body_lin_vel(list(self.robot.foot_bodies))

    def foot_contact(self) -> torch.Tensor:
        """(N, feet) bool: foot has at least one active contact with the floor."""
        s = self.sim
        g0, g1 = s.contact_geom[:, 0].long(), s.contact_geom[:, 1].long()
        floor = self.robot.floor_geom
        foot = torch.where(g0 == floor, self._geom_foot[g1.clamp(min=0)], self._geom_foot[g0.clamp(min=0)])
        valid = s.active_contacts() & ((g0 == floor) | (g1 == floor)) & (foot >= 0)
        nfeet = len(self.robot.foot_bodies)
        out = torch.zeros(self.num_envs * nfeet, device=self.device)
        slot = s.contact_world.long().clamp(0, self.num_envs - 1) * nfeet + foot.clamp(min=0)
        out.index_add_(0, slot, valid.float())
        return out.view(self.num_envs, nfeet) > 0

    # -- VecEnv API -----------------------------------------------------------------------------
    def get_observations(self) -> TensorDict:
        return TensorDict(self.obs, batch_size=[self.num_envs])

    def step(self, actions: torch.Tensor):
        a = actions.clamp(-1.0, 1.0)
        self.prev_actions = self.actions
        self.actions = a
        self.ref_qpos_at_action = self.ref_qpos[:, 7:]
        for transform in self.action_transforms:
            a = transform(self, a)
        ctrl = (self.ref_qpos_at_action + self.cfg.action_scale * a).clamp(self.ctrl_low, self.ctrl_high)
        self.sim.ctrl[:] = ctrl
        self.sim.step()
        self.episode_length_buf += 1
        self.common_step_counter += 1
        scored_now = self.cfg.reward_frame == "commanded"  # score against the frame the action aimed at
        if not scored_now:
            self._update_reference()

        terminated, time_out = self.termination_manager.compute()
        reward = self.reward_manager.compute(self.reward_gates())
        if scored_now:
            self._update_reference()
        done = terminated | time_out
        self._accumulate_log(done, terminated, time_out)
        if self.auto_reset:
            self._reset(done)
        self.event_manager.apply_interval(self.dt)
        self.obs = self.observation_manager.compute()

        extras = {"time_outs": time_out, "terminated": terminated}
        if self.common_step_counter % self.log_interval == 0:
            self.sim.check_overflow()
            extras["log"] = self._flush_log()
        return self.get_observations(), reward * self.reward_scale, done, extras

    # -- reset ----------------------------------------------------------------------------------
    def _reset(self, mask: torch.Tensor):
        """Reset worlds in ``mask`` in place (masked writes, no index lists, no host sync)."""
        self.curriculum_manager.update()
        self.event_manager.apply_reset(mask)
        m2 = mask.unsqueeze(-1)
        self.qpos[:] = torch.where(m2, self.reset_qpos, self.qpos)
        self.qvel[:] = torch.where(m2, self.reset_qvel, self.qvel)
        self.sim.qacc_warmstart.masked_fill_(m2, 0.0)
        hold = self.reset_qpos[:, 7:].clamp(self.ctrl_low, self.ctrl_high)
        self.sim.ctrl[:] = torch.where(m2, hold, self.sim.ctrl)
        self.episode_length_buf.masked_fill_(mask, 0)
        self.episode_horizon.masked_fill_(mask, self.max_episode_length)
        self.actions.masked_fill_(m2, 0.0)
        self.prev_actions.masked_fill_(m2, 0.0)
        self._update_reference()

    def stagger_episodes(self, generator: torch.Generator | None = None):
        """Give every world's *current* episode a random time limit in [1, max_episode_length]."""
        self.episode_horizon = torch.randint(1, self.max_episode_length + 1, (self.num_envs,), device=self.device,
                                             generator=generator)

    def reset(self):
        """Reset every world (used by evaluation; training resets worlds as they finish)."""
        self._reset(torch.ones(self.num_envs, dtype=torch.bool, device=self.device))
        self.obs = self.observation_manager.compute()
        return self.get_observations()

    # -- logging --------------------------------------------------------------------------------
    def _new_log_acc(self):
        z = lambda: torch.zeros((), device=self.device)  # noqa: E731
        acc = {f"Episode_Reward/{k}": z() for k in self.reward_manager.names}
        acc.update({f"Episode_Termination/{k}": z() for k in self.termination_manager.names})
        acc["episodes"] = z()
        acc["Episode/length_s"] = z()
        acc["Episode/final_pelvis_height"] = z()
        return acc

    def _accumulate_log(self, done, terminated, time_out):
        acc = self._log_acc
        sums = self.reward_manager.reset(done)
        steps = self.episode_length_buf.clamp(min=1).float()
        for k, v in sums.items():
            acc[f"Episode_Reward/{k}"] += (v / steps).sum()  # mean reward per step of each finished episode
        for k, v in self.termination_manager.last.items():
            acc[f"Episode_Termination/{k}"] += (v & done).sum()
        acc["episodes"] += done.sum()
        acc["Episode/length_s"] += (done * steps).sum() * self.dt
        acc["Episode/final_pelvis_height"] += torch.where(done, self.qpos[:, 2], 0.0).nan_to_num().sum()

    def _flush_log(self) -> dict[str, float]:
        acc = self._log_acc
        n = float(acc.pop("episodes"))
        out = {}
        if n > 0:
            out = {k: float(v) / n for k, v in acc.items()}
        out["Curriculum/progress"] = self.training_progress()
        for k, v in self.curriculum_manager.state.items():
            out[f"Curriculum/{k}"] = float(v)
        out["Sim/nan_reward_terms"] = float(self.reward_manager.nan_count)
        self._log_acc = self._new_log_acc()
        return out

    # -- checkpoint state -----------------------------------------------------------------------
    def state_dict(self) -> dict:
        return {"common_step_counter": self.common_step_counter, "training_horizon": self.training_horizon}

    def load_state_dict(self, state: dict):
        self.common_step_counter = int(state.get("common_step_counter", 0))
        self.training_horizon = int(state.get("training_horizon", self.training_horizon))
