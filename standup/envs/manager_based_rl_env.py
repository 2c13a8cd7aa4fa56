"""A generic manager-based RL env on batched MuJoCo Warp worlds, with rsl_rl's VecEnv API.

It knows a robot on a floor, the simulation and its managers, nothing about any one task: a task is
the term tables of its config plus its command and action terms.

Built: scene -> command and action managers -> curriculum, event, termination and reward managers ->
per-world model fields the event terms write -> startup events -> reset of every world -> observations.
Per policy step: actions -> actuator commands -> ``sim.frame_skip`` physics steps -> commands
(stage "step") -> terminations -> rewards -> commands (stage "reward") -> masked in-place reset of the
finished worlds -> interval events -> observations. Nothing in ``step()`` synchronises with the host
except the overflow check (every ``sim.overflow_check_interval`` steps) and the log flush (every
``log_interval`` steps, which the trainer sets to one per iteration).
"""

from __future__ import annotations

import math

import torch
from rsl_rl.env import VecEnv
from tensordict import TensorDict

from standup.config import ManagerBasedRLEnvCfg
from standup.managers import (ActionManager, CommandManager, CurriculumManager, EventManager, ObservationManager,
                              RewardManager, TerminationManager)
from standup.sim.scene import RobotIndex, build_robot_model
from standup.sim.warp_sim import WarpSim
from standup.validate import validate_env

DEFAULT_LOG_INTERVAL = 24  # policy steps between extras["log"] (rsl_rl: one iteration of num_steps_per_env)


class ManagerBasedRLEnv(VecEnv):
    """``commands`` and ``actions`` map term names to ``CommandTermCfg``/``ActionTermCfg``. ``training_horizon``
    is the number of env steps over which ``training_progress()`` goes 0 -> 1 (0: always 0; the trainer
    passes ``max_iterations * num_steps_per_env``)."""

    def __init__(self, cfg: ManagerBasedRLEnvCfg, num_envs: int, device: str | None = "auto", *,
                 commands: dict | None = None, actions: dict | None = None,
                 log_interval: int = DEFAULT_LOG_INTERVAL, training_horizon: int = 0):
        validate_env(cfg)
        self.cfg = cfg
        # -- scene
        self.mj_model = build_robot_model(cfg.floor, cfg.robot)
        self.robot = RobotIndex.from_model(self.mj_model, cfg.robot)
        self.sim = WarpSim(self.mj_model, num_envs, device=device, substeps=cfg.sim.frame_skip,
                           nconmax=cfg.sim.nconmax, njmax=cfg.sim.njmax, preload_workers=cfg.sim.preload_workers)
        self.num_envs = num_envs
        self.device = dev = self.sim.torch_device
        self.dt = cfg.sim.frame_skip * float(self.mj_model.opt.timestep)
        self.reward_scale = self.dt if cfg.reward_scale is None else float(cfg.reward_scale)
        self.qpos, self.qvel = self.sim.qpos, self.sim.qvel  # zero-copy views of the Warp state
        self.reset_qpos = torch.zeros_like(self.qpos)  # staging state the reset events write
        self.reset_qvel = torch.zeros_like(self.qvel)
        self._geom_foot = self._foot_of_geom()
        # Hooks event terms may register (standup.mdp.randomization): f(env, ctrl) -> ctrl on the action
        # term's PD targets before they reach the sim; f(env, qpos, qvel) -> (qpos, qvel) on the command's reference.
        self.ctrl_transforms: list = []
        self.reference_transforms: list = []
        # -- counters
        self.episode_length_buf = torch.zeros(num_envs, dtype=torch.long, device=dev)
        self.common_step_counter = 0
        self.training_horizon = int(training_horizon)
        self.log_interval = int(log_interval)
        self.overflow_check_interval = int(cfg.sim.overflow_check_interval)
        self.auto_reset = True  # evaluation turns this off to record the state at termination
        # -- managers
        self.command_manager = CommandManager(commands or {}, self)
        self.action_manager = ActionManager(actions or {}, self)
        self.num_actions = self.action_manager.action_dim
        self.max_episode_length = self._episode_steps()
        # Per-world time limit: max_episode_length, shorter only for episodes stagger_episodes() cut.
        self.episode_horizon = torch.full((num_envs,), self.max_episode_length, dtype=torch.long, device=dev)
        self.curriculum_manager = CurriculumManager(cfg.curriculum, self)
        self.event_manager = EventManager(cfg.events, self)
        self.termination_manager = TerminationManager(cfg.terminations, self)
        self.reward_manager = RewardManager(cfg.rewards, self, gate_names=self.command_manager.gate_names)
        # before anything steps (and a CUDA graph records the model's pointers)
        self.sim.expand_model_fields(self.event_manager.model_fields)
        self.event_manager.apply_startup()
        self._reset(torch.ones(num_envs, dtype=torch.bool, device=dev))
        self.observation_manager = ObservationManager(cfg.observations, self)
        self._log_acc = self._new_log_acc()
        self.obs = self.observation_manager.compute()

    def _episode_steps(self) -> int:
        if self.cfg.episode_length_s is not None:
            return math.ceil(self.cfg.episode_length_s / self.dt)
        steps = self.command_manager.episode_steps()
        if steps is None:
            raise ValueError("env.episode_length_s is null and no command term defines an episode length")
        return steps

    # -- actions, progress ----------------------------------------------------------------------
    @property
    def actions(self) -> torch.Tensor:
        """a_t as the action terms processed it (e.g. clipped); 0 after a reset."""
        return self.action_manager.action

    @property
    def prev_actions(self) -> torch.Tensor:
        return self.action_manager.prev_action

    def training_progress(self) -> float:
        if self.training_horizon <= 0:
            return 0.0
        return min(1.0, self.common_step_counter / self.training_horizon)

    # -- contacts and bodies (used by terms) ----------------------------------------------------
    def _foot_of_geom(self) -> torch.Tensor:
        """(ngeom,) index of the foot (in robot.foot_bodies) a geom belongs to, -1 for the others."""
        geom_foot = torch.full((self.mj_model.ngeom,), -1, dtype=torch.long, device=self.device)
        for g in self.robot.foot_geoms:
            geom_foot[g] = self.robot.foot_bodies.index(int(self.mj_model.geom_bodyid[g]))
        return geom_foot

    def foot_lin_vel(self) -> torch.Tensor:
        """World linear velocity of the foot body origins, (N, feet, 3)."""
        return self.sim.body_lin_vel(self.robot.foot_bodies)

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
        self.action_manager.process_action(actions)
        self.action_manager.apply_action()
        self.sim.step()
        self.episode_length_buf += 1
        self.common_step_counter += 1
        self.command_manager.update("step")
        terminated, time_out = self.termination_manager.compute()
        reward = self.reward_manager.compute(self.command_manager.gates())
        self.command_manager.update("reward")
        done = terminated | time_out
        self._accumulate_log(done, terminated, time_out)
        if self.auto_reset:
            self._reset(done)
        self.event_manager.apply_interval(self.dt)
        self.obs = self.observation_manager.compute()

        extras = {"time_outs": time_out, "terminated": terminated}
        if self.common_step_counter % self.overflow_check_interval == 0:
            self.sim.check_overflow()
        if self.common_step_counter % self.log_interval == 0:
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
        self.action_manager.reset(mask)
        self.episode_length_buf.masked_fill_(mask, 0)
        self.episode_horizon.masked_fill_(mask, self.max_episode_length)
        self.command_manager.reset(mask)

    def stagger_episodes(self, generator: torch.Generator | None = None):
        """Give every world's *current* episode a random time limit in [1, max_episode_length], so that the
        first training episodes end at random times and the worlds spread over the episode (after their
        first reset every world runs the full episode)."""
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
        return {"reward": torch.zeros(len(self.reward_manager.names), device=self.device),
                "termination": torch.zeros(len(self.termination_manager.names), device=self.device),
                "episodes": z(), "length_s": z(), "command": {}}

    def _accumulate_log(self, done, terminated, time_out):
        """Add the episodes that ended this step to the log's device-side sums (no host sync)."""
        acc = self._log_acc
        sums = self.reward_manager.reset(done)  # (reward terms, N)
        steps = self.episode_length_buf.clamp(min=1).float()
        acc["reward"] += (sums / steps).sum(-1)  # mean reward per step of each finished episode, per term
        if self.termination_manager.names:
            acc["termination"] += (torch.stack(list(self.termination_manager.last.values())) & done).sum(-1)
        acc["episodes"] += done.sum()
        acc["length_s"] += (done * steps).sum() * self.dt
        cmd = acc["command"]
        for k, v in self.command_manager.episode_log(done).items():
            cmd[k] = cmd[k] + v if k in cmd else v

    def _flush_log(self) -> dict[str, float]:
        """The log's means over the episodes that ended since the last flush (one host sync), and reset it."""
        acc = self._log_acc
        keys = ([f"Episode_Reward/{k}" for k in self.reward_manager.names]
                + [f"Episode_Termination/{k}" for k in self.termination_manager.names]
                + ["Episode/length_s"] + [f"Episode/{k}" for k in acc["command"]])
        scalars = torch.stack([acc["length_s"], *acc["command"].values(), acc["episodes"]]).float()
        *values, n = torch.cat([acc["reward"], acc["termination"].float(), scalars]).tolist()
        out = {k: v / n for k, v in zip(keys, values)} if n > 0 else {}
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
