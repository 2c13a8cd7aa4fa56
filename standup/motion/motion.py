"""The reference-motion type the MDP consumes, and its compact ``.npz`` file format.

Units: root position [m] (world), root orientation as a unit quaternion (w, x, y, z), joint
angles [rad] in MJCF actuator order; velocities follow MuJoCo's qvel convention: root linear
velocity [m/s] in the world frame, root angular velocity [rad/s] in the body frame, joint
velocities [rad/s]. ``fps`` [Hz] is the frame rate; frame ``i`` is at time ``i / fps`` [s].
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import mujoco
import numpy as np

from standup.motion.kinematics import finite_difference_qvel, quat_normalize

ROOT_NQ, ROOT_NV = 7, 6  # the free root joint: position + quaternion / linear + angular velocity
MIN_FRAMES = 10


class MotionFormatError(ValueError):
    """A motion file (CSV or npz) is malformed; the message names the file and the problem."""


@dataclass
class Motion:
    """A kinematic reference trajectory sampled at ``fps``; see the module docstring for units."""

    qpos: np.ndarray  # (T, nq): free root (7) + hinge joints, the model's qpos
    qvel: np.ndarray  # (T, nv = nq - 1)
    fps: float
    source: str = ""
    joint_names: tuple[str, ...] = field(default_factory=tuple)  # MJCF order, one per hinge (may be empty)
    # how the file was made from its source (e.g. a .csv's height correction and arm-fix carry): plain
    # JSON values, kept in the .npz and recorded with a policy trained on it (standup.motion.provenance)
    preprocessing: dict = field(default_factory=dict)

    def __post_init__(self):
        self.qpos = np.ascontiguousarray(self.qpos, dtype=np.float64)
        self.qvel = np.ascontiguousarray(self.qvel, dtype=np.float64)
        self.fps = float(self.fps)
        self.joint_names = tuple(str(n) for n in self.joint_names)
        self.preprocessing = dict(self.preprocessing)
        problem = validate_arrays(self.qpos, self.qvel, self.fps, self.joint_names)
        if problem:
            raise MotionFormatError(f"motion {self.source or '<unnamed>'}: {problem}")

    @property
    def num_frames(self) -> int:
        return int(self.qpos.shape[0])

    @property
    def duration(self) -> float:
        """Time of the last frame [s]: (T - 1) / fps."""
        return (self.num_frames - 1) / self.fps

    def frame_index(self, t) -> np.ndarray | int:
        """Frame index [0, T-1] nearest to time ``t`` [s] (scalar or array); held at the last frame."""
        idx = np.clip(np.rint(np.asarray(t, dtype=np.float64) * self.fps), 0, self.num_frames - 1).astype(int)
        return int(idx) if idx.ndim == 0 else idx

    @property
    def root_pos(self) -> np.ndarray:
        return self.qpos[:, :3]

    @property
    def root_quat(self) -> np.ndarray:
        return self.qpos[:, 3:7]

    @property
    def joint_pos(self) -> np.ndarray:
        return self.qpos[:, 7:]

    @property
    def joint_vel(self) -> np.ndarray:
        return self.qvel[:, 6:]

    @staticmethod
    def from_qpos(model: mujoco.MjModel, qpos: np.ndarray, fps: float, source: str = "",
                  joint_names=(), preprocessing: dict | None = None) -> "Motion":
        """Build a Motion from positions only; velocities by finite differences (see kinematics)."""
        qpos = np.array(qpos, dtype=np.float64)
        qpos[:, 3:7] = quat_normalize(qpos[:, 3:7])
        return Motion(qpos, finite_difference_qvel(model, qpos, fps), fps, source, tuple(joint_names),
                      dict(preprocessing or {}))

    def save(self, path: str | Path) -> Path:
        """Write a compressed npz with qpos, qvel, fps, source, joint_names, preprocessing (a JSON string)."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        with open(path, "wb") as f:  # np.savez would append .npz to other suffixes
            np.savez_compressed(f, qpos=self.qpos, qvel=self.qvel, fps=np.float64(self.fps),
                                source=np.str_(self.source), joint_names=np.array(self.joint_names, dtype=np.str_),
                                preprocessing=np.str_(json.dumps(self.preprocessing, sort_keys=True)))
        return path

    @staticmethod
    def load(path: str | Path) -> "Motion":
        """Read a file written by :meth:`save`; malformed content raises MotionFormatError."""
        path = Path(path)
        if not path.is_file():
            raise FileNotFoundError(f"motion file not found: {path}")
        try:
            with np.load(path, allow_pickle=False) as z:
                data = {k: z[k] for k in z.files}
        except Exception as e:  # zipfile / pickle / format errors
            raise MotionFormatError(f"{path}: not a readable motion .npz ({type(e).__name__}: {e})") from e
        missing = [k for k in ("qpos", "qvel", "fps") if k not in data]
        if missing:
            raise MotionFormatError(f"{path}: missing arrays {missing} (has {sorted(data)})")
        fps = np.asarray(data["fps"])
        if fps.size != 1 or not np.issubdtype(fps.dtype, np.number):
            raise MotionFormatError(f"{path}: 'fps' must be one number, got {fps!r}")
        source = str(data["source"]) if "source" in data else path.name
        names = tuple(str(n) for n in data.get("joint_names", np.array([], dtype=np.str_)))
        problem = validate_arrays(data["qpos"], data["qvel"], float(fps), names)
        if problem:
            raise MotionFormatError(f"{path}: {problem}")
        prep = {}
        if "preprocessing" in data:  # absent in files written before it was kept
            try:
                prep = json.loads(str(data["preprocessing"]))
            except json.JSONDecodeError as e:
                raise MotionFormatError(f"{path}: 'preprocessing' is not JSON ({e})") from e
            if not isinstance(prep, dict):
                raise MotionFormatError(f"{path}: 'preprocessing' must be a JSON object, got {type(prep).__name__}")
        return Motion(data["qpos"], data["qvel"], float(fps), source, names, prep)


def validate_arrays(qpos, qvel, fps: float, joint_names=()) -> str:
    """Empty string if the arrays form a valid motion, else a description of the first problem."""
    qpos, qvel = np.asarray(qpos), np.asarray(qvel)
    if not np.isfinite(fps) or fps <= 0:
        return f"fps must be a positive number, got {fps}"
    if qpos.ndim != 2 or qpos.shape[1] <= ROOT_NQ:
        return f"qpos must have shape (T, nq) with nq > {ROOT_NQ} (free root + joints), got {qpos.shape}"
    nq, nj = qpos.shape[1], qpos.shape[1] - ROOT_NQ
    nv = ROOT_NV + nj
    if qvel.ndim != 2 or qvel.shape[1] != nv:
        return f"qvel must have shape (T, {nv}) (qpos has {nq} columns), got {qvel.shape}"
    if qpos.shape[0] != qvel.shape[0]:
        return f"qpos has {qpos.shape[0]} frames but qvel has {qvel.shape[0]}"
    if qpos.shape[0] < 2:
        return f"need at least 2 frames, got {qpos.shape[0]}"
    for name, arr in (("qpos", qpos), ("qvel", qvel)):
        if not np.issubdtype(arr.dtype, np.number):
            return f"{name} is not numeric (dtype {arr.dtype})"
        bad = np.argwhere(~np.isfinite(arr))
        if len(bad):
            return f"{name} has {len(bad)} non-finite values, first at frame {bad[0][0]}, column {bad[0][1]}"
    norms = np.linalg.norm(qpos[:, 3:7], axis=1)
    if np.any(np.abs(norms - 1) > 1e-3):
        i = int(np.argmax(np.abs(norms - 1)))
        return f"root quaternion (qpos[:, 3:7]) is not unit norm (frame {i}: |q| = {norms[i]:.4f})"
    if joint_names and len(joint_names) != nj:
        return f"joint_names must list {nj} joints (qpos has {nq} columns), got {len(joint_names)}"
    return ""
