"""Sim-to-sim: an exported policy (policy.onnx + policy.json) on plain CPU MuJoCo in float64.

No Warp, no torch, no training code: the project's scene on any floor, the reference from the motion
file, the observation rebuilt from policy.json's layout, the residual rule and frame skip of the
training env (``standup/envs/standup_env.py``) and the PD actuators of the model. The reset is the
evaluation one: reference frame 0, no noise.
"""

from __future__ import annotations

import math
from pathlib import Path

import mujoco
import numpy as np

from standup.deploy import observation as O
from standup.deploy.spec import load_spec, sha256
from standup.sim.floor import FloorCfg


class MotionMismatch(ValueError):
    """The reference motion found is not the one the policy was trained on."""


def reference_motion(spec: dict, model: mujoco.MjModel, motion: str | None = None):
    """The policy's training motion (policy.json ``reference``), or ``motion`` (a name or file) instead.
    The trained one must have the recorded sha256; another one is used as it is."""
    from standup.motion import load_motion, resolve_motion_path

    ref = spec["reference"]
    given = motion is not None
    try:
        path = resolve_motion_path(motion if given else ref["spec"])
    except (FileNotFoundError, ValueError) as e:
        raise FileNotFoundError(f"reference motion {motion or ref['spec']!r} ({ref['file']}) not found: {e}; "
                                "give --motion <path to that .csv/.npz>") from None
    if not given and sha256(path) != ref["sha256"]:
        raise MotionMismatch(f"{path} is not the motion this policy was trained on (sha256 differs from "
                             f"policy.json's {ref['sha256'][:12]}…): give --motion <the training file>, or "
                             "--motion <this file> to run on it anyway")
    m = load_motion(str(path), model, height=ref.get("height", "ground"), hand_carry_s=ref.get("hand_carry_s", 0.0))
    if not given and (m.num_frames != ref["frames"] or not math.isclose(m.fps, ref["fps"])):
        raise MotionMismatch(f"{path}: {m.num_frames} frames at {m.fps} fps, policy.json says "
                             f"{ref['frames']} at {ref['fps']}")
    return m, path


class Sim2Sim:
    """One plain-MuJoCo world stepped like one world of StandUpEnv (deterministic, no auto-reset)."""

    def __init__(self, spec: dict, floor: FloorCfg, motion: str | None = None, policy=None, latency: int = 0):
        from standup.sim.scene import RobotIndex, build_model

        self.spec = spec
        self.model = build_model(floor, visual_only=tuple(spec["robot"].get("visual_only", ())))
        self.floor = floor
        self.robot = RobotIndex.from_model(self.model)
        rob, act, tim = spec["robot"], spec["action"], spec["timing"]
        if list(self.robot.joint_names) != rob["joint_names"]:
            raise ValueError("the scene's actuated joints differ from policy.json's joint_names (another robot model?)")
        if not math.isclose(self.model.opt.timestep, tim["physics_dt_s"]):
            raise ValueError(f"scene timestep {self.model.opt.timestep} s, policy.json {tim['physics_dt_s']} s")
        self.motion, self.motion_path = reference_motion(spec, self.model, motion)
        self.frame_skip = int(tim["frame_skip"])
        self.dt = self.frame_skip * float(self.model.opt.timestep)
        self.scale = float(act["scale"])
        self.q_low, self.q_high = np.asarray(act["q_low"]), np.asarray(act["q_high"])
        self.stand_qpos = np.asarray(rob["stand_qpos"])
        self.blocks = spec["observation"]["blocks"]
        self.history = O.History(spec["observation"].get("history", 1))  # stacked steps (1: this one only)
        self.max_steps = math.ceil(self.motion.duration / self.dt) + int(round(spec["task"]["stand_time_s"] / self.dt))
        lim = spec["task"].get("termination_pelvis_height_m") or [-math.inf, math.inf]
        self.height_range = (float(lim[0]), float(lim[1]))
        self.policy = policy
        if int(latency) < 0:
            raise ValueError(f"latency must be >= 0 policy steps, got {latency}")
        self.latency = int(latency)  # policy steps the whole PD target arrives late (the env's action_latency)
        self.data = mujoco.MjData(self.model)
        self.reset()

    # -- the env's bookkeeping, numpy -----------------------------------------------------------
    def reference_index(self, steps: int) -> int:
        """i_t = start + round(t * fps), t = steps * dt, in float32 as the env computes it; held at the end."""
        t = np.float32(steps) * np.float32(self.dt)
        i = int(np.rint(np.float32(t * np.float32(self.motion.fps))))
        return min(i, self.motion.num_frames - 1)

    def _set_reference(self):
        i = self.reference_index(self.steps)
        self.ref_index = i
        self.ref_qpos, self.ref_qvel = self.motion.qpos[i], self.motion.qvel[i]
        self.phase = i / max(1, self.motion.num_frames - 1)

    def reset(self) -> np.ndarray:
        """Reference frame 0, no noise; PD targets hold the start pose; previous action 0."""
        d = self.data
        mujoco.mj_resetData(self.model, d)
        d.qpos[:], d.qvel[:] = self.motion.qpos[0], self.motion.qvel[0]
        d.ctrl[:] = np.clip(d.qpos[7:], self.q_low, self.q_high)
        self.pending = np.repeat(d.ctrl[None].copy(), self.latency + 1, axis=0)  # [k] = q_cmd(t - k); held pose first
        mujoco.mj_forward(self.model, d)
        self.steps, self.action, self.prev_action = 0, np.zeros(self.model.nu), np.zeros(self.model.nu)
        self._set_reference()
        return self.history.push(self.observation(), fresh=True)

    def observation(self) -> np.ndarray:
        """policy.json's blocks from MjData, this step's only (``reset`` and ``step`` return the policy's input, with
        the history where it has one): the IMU blocks read the pelvis (free root) orientation qpos[3:7] and its
        pelvis-frame angular velocity qvel[3:6]. No sensor noise (policy.json's noise_std is training-time only)."""
        s = O.State(qpos=self.data.qpos.copy(), qvel=self.data.qvel.copy(), ref_qpos=self.ref_qpos,
                    ref_qvel=self.ref_qvel, stand_qpos=self.stand_qpos, phase=self.phase, action=self.action,
                    prev_action=self.prev_action)
        return O.build(self.blocks, s)

    def step(self, action: np.ndarray) -> np.ndarray:
        """q_cmd = clip(q_ref + scale clip(a, -1, 1), limits) -> frame_skip physics steps -> next observation.
        With ``latency`` k the motors get q_cmd(t - k) (the reset pose before k steps), as in the env."""
        a = np.clip(np.asarray(action, dtype=np.float64), -1.0, 1.0)
        q_cmd = np.clip(self.ref_qpos[7:] + self.scale * a, self.q_low, self.q_high)
        self.pending = np.concatenate([q_cmd[None], self.pending[:-1]])
        self.data.ctrl[:] = self.pending[-1]
        mujoco.mj_step(self.model, self.data, nstep=self.frame_skip)
        self.steps += 1
        self.prev_action, self.action = self.action, a
        self._set_reference()
        return self.history.push(self.observation(), fresh=False)

    def terminated(self) -> bool:
        q, v = self.data.qpos, self.data.qvel
        lo, hi = self.height_range
        return not (np.isfinite(q).all() and np.isfinite(v).all()) or not lo <= q[2] <= hi


def load(policy_dir: str | Path, floor: FloorCfg | None = None, motion: str | None = None, latency: int = 0) -> Sim2Sim:
    """A Sim2Sim for an exported policy folder, on its training floor unless ``floor`` is given; ``latency``:
    policy steps the PD targets arrive late."""
    from standup.deploy.onnx_policy import OnnxPolicy

    spec = load_spec(policy_dir)
    net = spec["network"]
    policy = OnnxPolicy(Path(spec["_dir"]) / spec["files"]["onnx"], net["input"], net["output"])
    floor = floor or FloorCfg(**spec["task"]["floor"])
    return Sim2Sim(spec, floor, motion=motion, policy=policy, latency=latency)


def rollout(sim: Sim2Sim, steps: int | None = None, label: str = "sim2sim", on_step=None):
    """Reset, then run the policy for ``steps`` (default: the episode) policy steps, recording a Rollout
    like tools/play.py's (metrics ignore the steps after a termination). ``on_step(sim)`` runs after every step."""
    from standup.eval.record import Recorder

    m, robot = sim.model, sim.robot
    rec = Recorder(1, sim.dt, float(sim.stand_qpos[2]), robot, floor=sim.floor, num_ref_frames=sim.motion.num_frames,
                   motion_duration=sim.motion.duration, stand_interval=sim.spec["task"]["stand_time_s"], label=label)
    obs = sim.reset()
    rec.add_mjdata(m, sim.data, t=0.0, ref_qpos=sim.ref_qpos[None], phase=sim.phase)
    for i in range(sim.max_steps if steps is None else int(steps)):
        obs = sim.step(sim.policy(obs))
        done = sim.terminated()
        rec.add_mjdata(m, sim.data, t=(i + 1) * sim.dt, ref_qpos=sim.ref_qpos[None], phase=sim.phase,
                       terminated=np.array([done]))
        if on_step is not None:
            on_step(sim)
    return rec.finish()
