"""``policy.json``: everything a runtime needs to run an exported policy (no torch, no training code).

Written by :func:`make_spec` at export, read and checked by :func:`load_spec`. Sections: ``files``
(the networks), ``network`` (input/output names and shapes), ``robot`` (joints in action order),
``action`` (the residual rule and its limits), ``pd`` (gains, torque limits), ``timing``,
``observation`` (layout), ``reference`` (the motion the policy was trained on), ``task`` (task and floor).
"""

from __future__ import annotations

import json
import math
from dataclasses import asdict, is_dataclass
from pathlib import Path

import mujoco
import numpy as np

from standup.deploy import observation as O
from standup.motion.bones import file_sha256

FORMAT = "standup-policy/1"
INPUT_NAME, OUTPUT_NAME = "obs", "actions"
ACTION_RULE = "q_cmd = clip(q_ref + scale * clip(a, -1, 1), q_low, q_high)"


def sha256(path: str | Path) -> str:
    """A file's whole SHA-256 (hex)."""
    return file_sha256(path, digits=64)


def make_spec(task, model: mujoco.MjModel, motion, motion_file: Path, obs_size: int, num_actions: int,
              source: dict) -> dict:
    """The policy.json dict for a TaskCfg ``task`` on the compiled scene ``model`` with its reference ``motion``."""
    from standup.sim.scene import RobotIndex
    from standup.paths import G1_XML

    env = task.env
    idx = RobotIndex.from_model(model)
    group = env.observations["policy"]  # the actor's input; a privileged "critic" group is training-only
    blocks = O.layout(group.terms, getattr(group, "noise", None))
    history = int(getattr(group, "history", 1))
    O.check_layout(blocks, obs_size, history)
    if num_actions != model.nu:
        raise ValueError(f"the policy has {num_actions} outputs, the robot {model.nu} actuators")
    physics_dt = float(model.opt.timestep)
    control_dt = env.sim.frame_skip * physics_dt
    term = env.terminations.get("pelvis_height")
    return {
        "format": FORMAT,
        "source": source,
        "files": {"onnx": "policy.onnx", "torchscript": "policy.pt"},
        "network": {"input": INPUT_NAME, "input_shape": [1, obs_size], "output": OUTPUT_NAME,
                    "output_shape": [1, num_actions], "dtype": "float32",
                    "normaliser": "inside the networks: (obs - mean) / (std + 0.01)",
                    "output_meaning": "the Gaussian policy's mean action (deterministic)"},
        "robot": {"model": G1_XML.name, "model_sha256": sha256(G1_XML), "joint_names": list(idx.joint_names),
                  "qpos_adr": [int(a) for a in model.jnt_qposadr[model.actuator_trnid[:, 0]]],
                  "dof_adr": [int(a) for a in model.jnt_dofadr[model.actuator_trnid[:, 0]]],
                  "stand_qpos": _list(idx.stand_qpos), "stand_height_m": float(idx.stand_qpos[2]),
                  # geoms that collide with nothing (env.robot.visual_only); written only when there are some
                  **({"visual_only": list(env.robot.visual_only)} if env.robot.visual_only else {})},
        "action": {"size": num_actions, "rule": ACTION_RULE, "scale": float(env.action_scale), "clip": [-1.0, 1.0],
                   "q_ref": "joint angles of the reference frame i_t current when the action is applied",
                   "q_low": _list(idx.ctrl_low), "q_high": _list(idx.ctrl_high), "units": "rad",
                   "at_reset": "q_cmd = clip(q_reset[7:], q_low, q_high), previous action 0"},
        "pd": {"law": "tau = clip(kp (q_cmd - q) - kd qdot, -torque_limit, torque_limit)",
               "kp": _list(model.actuator_gainprm[:, 0]), "kd": _list(-model.actuator_biasprm[:, 2]),
               "torque_limit": _list(idx.torque_limit), "units": "kp N m/rad, kd N m s/rad, torque N m"},
        "timing": {"physics_dt_s": physics_dt, "frame_skip": int(env.sim.frame_skip), "control_dt_s": control_dt,
                   "control_hz": 1.0 / control_dt,
                   "reference_frame": "i_t = start + round(t * fps) with t = steps * control_dt (float32), "
                                      "held at the last frame; phase = i_t / (frames - 1)",
                   "episode_steps": math.ceil(motion.duration / control_dt) + int(round(env.stand_time / control_dt))},
        "observation": {"size": obs_size, "dtype": "float32", "group": "policy", "blocks": blocks, "history": history,
                        "stacking": "the input is the blocks' vector of this policy step, then of the step before, ... "
                                    "(history vectors, newest first); after a reset every one is the first step's",
                        "noise": "noise_std: the std of the Gaussian sensor noise added to each element of a block in "
                                 "training (domain randomisation); a runtime adds none",
                        "critic": "not exported" if "critic" in env.observations else "none (the actor's input)"},
        "reference": {"spec": str(env.motion), "file": motion_file.name, "sha256": sha256(motion_file),
                      "frames": motion.num_frames, "fps": float(motion.fps), "duration_s": float(motion.duration),
                      "height": str(env.motion_height), "hand_carry_s": float(env.motion_hand_carry),
                      "preprocessing": dict(motion.preprocessing), "start_frame": 0},
        "task": {"name": task.task_name, "floor": _plain(env.floor), "stand_time_s": float(env.stand_time),
                 "termination_pelvis_height_m": [term.params.get("min_height", -0.1), term.params.get("max_height", 1.8)]
                 if term is not None else None},
    }


def _list(x) -> list[float]:
    return [float(v) for v in np.asarray(x).ravel()]


def _plain(x):
    return asdict(x) if is_dataclass(x) else dict(x)


def write_spec(spec: dict, path: str | Path) -> Path:
    path = Path(path)
    path.write_text(json.dumps(spec, indent=1) + "\n")
    return path


def load_spec(path: str | Path) -> dict:
    """Read a policy.json (or the folder holding one) and check its layout; adds ``_dir``."""
    path = Path(path)
    if path.is_dir():
        path = path / "policy.json"
    if not path.is_file():
        raise FileNotFoundError(f"no policy.json at {path} (export a checkpoint with tools/export.py)")
    spec = json.loads(path.read_text())
    if spec.get("format") != FORMAT:
        raise ValueError(f"{path}: format {spec.get('format')!r}, expected {FORMAT!r}")
    O.check_layout(spec["observation"]["blocks"], spec["observation"]["size"], spec["observation"].get("history", 1))
    spec["_dir"] = str(path.parent)
    return spec
