"""Plausibility checks of a BONES-SEED clip's root columns (translation [cm], rotation [deg]).

The joints are checked for radians in :func:`standup.motion.bones.check_units`; these do the same
for the root, and catch single-frame jumps that no body makes in one frame (1/120 s at 120 fps).
Errors name the file, the data row and the column.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from standup.motion.kinematics import euler_xyz_to_quat
from standup.motion.motion import MotionFormatError

ROOT_MAX_SPAN_M = 3.0  # [m] a stand-up moves its root less than this; mm read as cm spans 10x the real motion
ROOT_RISE_M = 0.2  # [m] a root that rises this much tilts the pelvis by tens of degrees on the way up
ROOT_MAX_SPEED = 10.0  # [m/s] free fall from 1 m reaches 4.4 m/s; the shipped clips peak at 1.4 m/s
ROOT_MAX_ANGVEL = 20.0  # [rad/s] ~1150 deg/s; the shipped clips peak at ~240 deg/s


def _where(values: np.ndarray, cols: tuple[str, ...]) -> tuple[int, str]:
    """(data row, column name) of the largest |value| of a (T, 3) array."""
    i, j = np.unravel_index(int(np.argmax(np.abs(values))), values.shape)
    return int(i), cols[int(j)]


def check_root_units(pos_file: np.ndarray, rot_file: np.ndarray, root_pos_scale: float, path: Path,
                     pos_cols: tuple[str, ...], rot_cols: tuple[str, ...]) -> None:
    """Reject a root translation that looks like mm (not cm) and a root rotation that looks like radians."""
    span = np.ptp(pos_file, axis=0) * root_pos_scale
    if span.max() > ROOT_MAX_SPAN_M:
        j = int(np.argmax(span))
        row, _ = _where(pos_file[:, [j]] - pos_file[0, j], (pos_cols[j],))
        raise MotionFormatError(
            f"{path}: root translation looks like mm, not cm: column {pos_cols[j]!r} spans {span[j]:.1f} m after "
            f"x{root_pos_scale:g} (farthest at data row {row}), a stand-up moves less than {ROOT_MAX_SPAN_M:g} m; "
            "convert to cm or pass root_pos_scale=0.001")
    rise = float(np.ptp(pos_file[:, 2])) * root_pos_scale
    peak = float(np.abs(rot_file).max())
    if peak < 3.2 and float(np.ptp(rot_file, axis=0).max()) > 0.05 and rise > ROOT_RISE_M:
        row, col = _where(rot_file, rot_cols)
        raise MotionFormatError(
            f"{path}: root rotation looks like radians, not degrees: max |value| {peak:.3f} < 3.2 (column {col!r}, "
            f"data row {row}) while the root rises {rise:.2f} m; convert root_rotateX/Y/Z to degrees")


def _wrapped_deg(d: np.ndarray) -> np.ndarray:
    return np.abs((d + 180.0) % 360.0 - 180.0)


def check_root_spikes(pos_m: np.ndarray, rot_deg: np.ndarray, fps: float, path: Path,
                      pos_cols: tuple[str, ...], rot_cols: tuple[str, ...]) -> None:
    """Reject a frame-to-frame root jump faster than ROOT_MAX_SPEED / ROOT_MAX_ANGVEL."""
    step = np.abs(np.diff(pos_m, axis=0))
    limit = ROOT_MAX_SPEED / fps
    if step.max() > limit:
        i, col = _where(step, pos_cols)
        raise MotionFormatError(
            f"{path}: root translation jumps {step.max() * 100:.1f} cm in one frame in column {col!r} between data "
            f"rows {i} and {i + 1} ({step.max() * fps:.0f} m/s > {ROOT_MAX_SPEED:g} m/s): a spike or a cut in the clip")
    quat = euler_xyz_to_quat(np.radians(rot_deg))
    angle = 2.0 * np.arccos(np.clip(np.abs(np.sum(quat[1:] * quat[:-1], axis=1)), 0.0, 1.0))  # [rad] per frame
    if angle.max() > ROOT_MAX_ANGVEL / fps:
        i = int(np.argmax(angle))
        _, col = _where(_wrapped_deg(np.diff(rot_deg[i:i + 2], axis=0)), rot_cols)
        raise MotionFormatError(
            f"{path}: root rotation jumps {np.degrees(angle[i]):.1f} deg in one frame (largest in column {col!r}) "
            f"between data rows {i} and {i + 1} ({angle[i] * fps:.0f} rad/s > {ROOT_MAX_ANGVEL:g} rad/s): "
            "a spike or a cut in the clip")
