"""Reference motions: the :class:`Motion` type, the BONES-SEED CSV loader, and ``load_motion``.

``load_motion(spec)`` accepts ``"default"``, the name of a motion shipped in ``motions/``
(``<name>.csv`` in the BONES-SEED layout or ``<name>.npz``), or a path to a ``.csv`` / ``.npz``.
"""

from __future__ import annotations

from pathlib import Path

import mujoco

from standup.motion.bones import MotionFormatError, load_bones_csv, read_bones_csv, write_bones_csv
from standup.motion.motion import Motion
from standup.paths import MOTIONS

DEFAULT_MOTION = "default_standup"
_SUFFIXES = (".csv", ".npz")

__all__ = ["Motion", "MotionFormatError", "load_motion", "shipped_motions", "load_bones_csv", "read_bones_csv",
           "write_bones_csv", "DEFAULT_MOTION"]


def shipped_motions(directory: Path = MOTIONS) -> dict[str, Path]:
    """Name -> file of every motion shipped in ``motions/`` (a .csv wins over an .npz of the same name)."""
    found: dict[str, Path] = {}
    for suffix in reversed(_SUFFIXES):
        for p in sorted(Path(directory).glob(f"*{suffix}")):
            found[p.stem] = p
    return dict(sorted(found.items()))


def resolve_motion_path(spec: str, directory: Path = MOTIONS) -> Path:
    """Turn a motion spec ("default", a shipped name, or a file path) into an existing file path."""
    spec = str(spec).strip()
    shipped = shipped_motions(directory)
    name = DEFAULT_MOTION if spec == "default" else spec
    if name in shipped:
        return shipped[name]
    p = Path(spec).expanduser()
    if p.suffix.lower() in _SUFFIXES:
        if p.is_file():
            return p
        raise FileNotFoundError(f"motion file not found: {p}")
    raise ValueError(f"unknown motion {spec!r}: give 'default', one of the shipped motions "
                     f"{sorted(shipped)} (in {directory}), or a path to a .csv (BONES-SEED layout) or .npz file")


def load_motion(spec: str, model: mujoco.MjModel | None = None, **csv_kwargs) -> Motion:
    """Load a reference motion for ``model`` (default: the project's G1 scene).

    CSVs go through :func:`standup.motion.bones.read_bones_csv` (preconditioning, velocities by
    finite differences); ``csv_kwargs`` are passed on (fps, height, root_pos_scale, ...).
    An ``.npz`` (written by :meth:`Motion.save`) is checked against the model's joint names.
    """
    path = resolve_motion_path(spec)
    if path.suffix.lower() == ".csv":
        return load_bones_csv(path, model, **csv_kwargs)
    height, carry = csv_kwargs.get("height", "ground"), float(csv_kwargs.get("hand_carry_s", 0.0))
    if height != "ground" or carry != 0.0:
        what = f"height={height!r}" if height != "ground" else f"hand_carry_s={carry:g}"
        raise MotionFormatError(f"{path}: {what} corrects a .csv clip while it is read; an .npz is stored corrected "
                                "(write it with tools/convert_motion.py --height ... --hand-carry ...) and is used as "
                                "it is")
    motion = Motion.load(path)
    if model is not None:
        from standup.sim.scene import RobotIndex
        names = RobotIndex.from_model(model).joint_names
        if motion.joint_names and tuple(motion.joint_names) != tuple(names):
            bad = [f"{a}!={b}" for a, b in zip(motion.joint_names, names) if a != b]
            raise MotionFormatError(f"{path}: joint order differs from the model's ({', '.join(bad[:3])})")
        if model.nq != motion.qpos.shape[1]:
            raise MotionFormatError(f"{path}: qpos has {motion.qpos.shape[1]} columns, the model nq={model.nq}")
    return motion
