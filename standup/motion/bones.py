"""BONES-SEED G1 CSV reader/writer and the paper's "preconditioning" of a stand-up clip.

File layout (one header row, one row per frame, 120 fps by default, no velocities):
``Frame``, ``root_translateX/Y/Z`` [cm], ``root_rotateX/Y/Z`` [deg, extrinsic XYZ Euler:
R = Rz(Z) Ry(Y) Rx(X)], then one ``<mjcf joint name>_dof`` column [deg] per joint, in any order.
An optional ``Time``/``time`` column [s] is checked against ``fps``.

Preconditioning (:func:`read_bones_csv`): cm -> m, deg -> rad, joints mapped by name to MJCF
order, joint-limit check (clip within ``limit_margin_deg``, error beyond), first frame aligned to
the model's ``fallen`` keyframe (position and a world-frame rotation offset), then a per-frame
height correction computed by forward kinematics of the collision geoms (see
:func:`height_offsets`); with ``height="body"`` the hands are then lifted out of the floor by their
arms (:func:`standup.motion.authoring.retarget.lift_hands`), with ``height="balanced"`` also the centre of mass
moved over both feet (:func:`standup.motion.authoring.retarget.balance_com`).
"""

from __future__ import annotations

import csv
import difflib
import functools
import io
import warnings
from pathlib import Path

import mujoco
import numpy as np

from standup.motion.kinematics import (euler_xyz_to_quat, floor_clearance, hand_geoms, quat_conj, quat_mul,
                                       quat_to_euler_xyz, quat_to_mat, robot_collision_geoms)
from standup.motion.motion import MIN_FRAMES, Motion, MotionFormatError
from standup.motion.root_checks import check_root_spikes, check_root_units

FPS = 120.0
ROOT_POS_SCALE = 0.01  # file units (cm) -> m
FRAME_COL = "Frame"
TIME_COLS = ("Time", "time", "timestamp")
ROOT_POS_COLS = ("root_translateX", "root_translateY", "root_translateZ")
ROOT_ROT_COLS = ("root_rotateX", "root_rotateY", "root_rotateZ")
CSV_DECIMALS = 6  # digits after the point that write_bones_csv writes (cm, deg)
HEIGHT_MODES = ("ground", "body", "balanced", "lift", "constant", "none")
MAX_START_CLEARANCE = 0.01  # [m] frame-0 clearance that "ground" keeps (so frame 0 stays on the keyframe)


def joint_column(joint: str) -> str:
    return f"{joint}_dof"


@functools.lru_cache(maxsize=1)
def default_model() -> mujoco.MjModel:
    """The project's G1 scene (hard floor; the floor does not matter for kinematics)."""
    from standup.sim.floor import hard
    from standup.sim.scene import build_model
    return build_model(hard())


# ---------------------------------------------------------------- parsing


def read_rows(path: Path) -> tuple[list[str], list[list[str]]]:
    """Header and non-blank rows of a text CSV (cells unparsed); a binary file is "not a text CSV"."""
    if not path.is_file():
        raise FileNotFoundError(f"motion CSV not found: {path}")
    try:
        text = path.read_bytes().decode("utf-8")
    except UnicodeDecodeError:
        text = "\0"
    if "\0" in text:  # undecodable or NUL bytes: a binary file; nothing of it is quoted
        raise MotionFormatError(f"not a text CSV: {path}")
    rows = list(csv.reader(io.StringIO(text, newline="")))
    if not rows:
        raise MotionFormatError(f"{path}: empty file")
    return [h.strip() for h in rows[0]], [r for r in rows[1:] if any(c.strip() for c in r)]


def parse_numbers(header: list[str], body: list[list[str]], path: Path) -> np.ndarray:
    """(rows, columns) float array; non-numeric / non-finite cells are errors."""
    out = np.empty((len(body), len(header)))
    for i, row in enumerate(body):
        if len(row) != len(header):
            raise MotionFormatError(f"{path}: data row {i} (file line {i + 2}) has {len(row)} cells, "
                                    f"the header has {len(header)}")
        for j, cell in enumerate(row):
            try:
                out[i, j] = float(cell)
            except ValueError:
                raise MotionFormatError(f"{path}: non-numeric value {cell.strip()!r} in column {header[j]!r}, "
                                        f"data row {i} (file line {i + 2})") from None
    bad = np.argwhere(~np.isfinite(out))
    if len(bad):
        i, j = bad[0]
        raise MotionFormatError(f"{path}: {out[i, j]} (NaN/inf) in column {header[j]!r}, data row {i} "
                                f"(file line {i + 2}); {len(bad)} non-finite cells in all")
    return out


def column_indices(header: list[str], required: list[str], path: Path) -> list[int]:
    """Index of each required column; missing ones raise, with the closest header name as a hint."""
    pos = {h: i for i, h in enumerate(header)}
    dup = sorted({h for h in header if header.count(h) > 1})
    if dup:
        raise MotionFormatError(f"{path}: duplicated columns {dup}")
    missing = [c for c in required if c not in pos]
    if len(missing) == len(required):  # not a motion: quote nothing of it
        raise MotionFormatError(f"{path} is not a BONES-SEED motion CSV: its first row has none of the columns "
                                f"{FRAME_COL!r}, {ROOT_POS_COLS[0]!r}, ..., '<joint>_dof' (see motions/README.md)")
    if missing:
        unused = [h for h in header if h not in required]
        hints = []
        for c in missing:
            close = difflib.get_close_matches(c, unused, n=1, cutoff=0.6)
            hints.append(f"{c!r}" + (f" (found {close[0]!r}: misspelled? did you mean {c!r}?)" if close else ""))
        raise MotionFormatError(f"{path}: missing column(s) {', '.join(hints)}")
    return [pos[c] for c in required]


def check_frames(frame: np.ndarray, path: Path) -> None:
    if len(frame) < MIN_FRAMES:
        raise MotionFormatError(f"{path}: only {len(frame)} frames; a motion needs at least {MIN_FRAMES}")
    step = np.diff(frame)
    bad = np.flatnonzero(np.abs(step - 1) > 1e-9)
    if len(bad):
        i = bad[0]
        raise MotionFormatError(f"{path}: the {FRAME_COL!r} column is not consecutive: {frame[i]:g} is followed by "
                                f"{frame[i + 1]:g} at data row {i + 1} (dropped, repeated or reordered frames)")


def resolve_fps(fps: float | None, time: np.ndarray | None, path: Path) -> float:
    """The frame rate [Hz]: ``fps`` if given (checked against a time column), else the time column's, else 120."""
    if fps is not None and not (np.isfinite(fps) and fps > 0):
        raise MotionFormatError(f"{path}: fps must be positive, got {fps}")
    if time is None:
        return float(fps) if fps is not None else FPS
    dt = np.diff(time)
    if np.any(dt <= 0):
        raise MotionFormatError(f"{path}: the time column is not increasing (data row {int(np.argmax(dt <= 0)) + 1})")
    file_fps = 1.0 / float(np.median(dt))
    if fps is not None and abs(file_fps - fps) > 1e-3 * fps:
        raise MotionFormatError(f"{path}: fps={fps:g} disagrees with the file's time column ({file_fps:.4g} fps)")
    return float(fps) if fps is not None else file_fps


def check_units(root_pos_file: np.ndarray, joints_file: np.ndarray, root_pos_scale: float, path: Path) -> None:
    """Reject joint angles that look like radians and root translations that look like metres."""
    joint_span = float(np.ptp(joints_file, axis=0).max())
    peak = float(np.abs(joints_file).max())
    if peak < 3.2 and joint_span > 0.05:
        raise MotionFormatError(f"{path}: joint values look like radians, not degrees (max |value| = {peak:.3f} < 3.2 "
                                "over the whole clip, a stand-up spans tens of degrees); convert them to degrees")
    root_span = float(np.ptp(root_pos_file, axis=0).max()) * root_pos_scale
    if root_span < 0.05 and joint_span > 20.0:
        raise MotionFormatError(
            f"{path}: root translation looks like metres, not cm: it spans {root_span / root_pos_scale:.3g} file units "
            f"= {root_span * 100:.2f} cm after x{root_pos_scale:g} while joints move up to {joint_span:.0f} deg; "
            "convert to cm or pass root_pos_scale=1.0")


def clip_to_limits(joints: np.ndarray, names, low, high, margin_deg: float, path: Path) -> tuple[np.ndarray, int]:
    """Clip joint angles [rad] to [low, high]; an excess above ``margin_deg`` is an error. Returns (clipped, count)."""
    excess = np.maximum(low - joints, joints - high)  # > 0 outside the range
    j = int(np.argmax(excess.max(axis=0)))
    if excess[:, j].max() > np.radians(margin_deg):
        t = int(np.argmax(excess[:, j]))
        raise MotionFormatError(
            f"{path}: joint {names[j]!r} is {np.degrees(excess[t, j]):.1f} deg beyond its limits "
            f"[{np.degrees(low[j]):.1f}, {np.degrees(high[j]):.1f}] deg at frame {t} "
            f"({np.degrees(joints[t, j]):.1f} deg; tolerance {margin_deg:g} deg): wrong joint order or units?")
    count = int((excess > 1e-9).sum())
    if count:
        worst = names[int(np.argmax(excess.max(axis=0)))]
        warnings.warn(f"{path.name}: clipped {count} joint values to the joint limits (worst {worst!r}, "
                      f"{np.degrees(excess.max()):.2f} deg over)", stacklevel=3)
    return np.clip(joints, low, high), count


# ---------------------------------------------------------------- alignment and height


def align_to_keyframe(pos: np.ndarray, quat: np.ndarray, key_qpos: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Move the clip so frame 0 coincides with ``key_qpos``'s root; returns (pos (T,3) [m], quat (T,4)).

    Rotation: every frame is left-multiplied by q_off = q_key * q_0^-1 (a world-frame offset);
    positions rotate with it about the first root position: p'(t) = p_key + R_off (p(t) - p(0)).
    """
    q_off = quat_mul(key_qpos[3:7], quat_conj(quat[0]))
    r_off = quat_to_mat(q_off)
    pos2 = key_qpos[:3] + (pos - pos[0]) @ r_off.T
    quat2 = quat_mul(np.broadcast_to(q_off, quat.shape), quat)
    quat2 *= np.where(quat2[:, :1] < 0, -1.0, 1.0)
    return pos2, quat2


def height_offsets(lowest: np.ndarray, mode: str = "ground") -> np.ndarray:
    """Per-frame vertical root offsets dz (T,) [m] from the per-frame lowest collision point (T,) [m]
    (for ``body``: the lowest point of the geoms other than the hands).

    ``ground`` (default): every frame's lowest point is put at frame 0's clearance c0 =
        clip(lowest[0], 0, 1 cm): dz = c0 - lowest. A stand-up from the floor has no flight phase
        (something always touches the floor), so this removes both penetration and hovering from
        retargeting errors, and leaves frame 0 on the keyframe. dz is continuous; it has kinks
        where the lowest geom changes (the clip's own noise is larger).
    ``body``: ``ground`` on the body without the hands: a hand that a retargeter pushed through the
        floor does not lift the whole body (which would leave it standing on that hand);
        :func:`read_bones_csv` then lifts such a hand onto the floor by its arm.
    ``balanced``: ``body``, then where both feet alone touch the floor the root is shifted
        horizontally (legs by IK onto the clip's foot poses) until the centre of mass is 2 cm
        inside their support (:func:`standup.motion.authoring.retarget.balance_com`).
    ``lift``: dz = max(0, -lowest): raise only the frames that penetrate, by just enough.
    ``constant``: one offset, max(0, -min lowest), for the whole clip.
    ``none``: no correction (for inspection).
    """
    lowest = np.asarray(lowest, dtype=np.float64)
    if mode in ("ground", "body", "balanced"):
        return float(np.clip(lowest[0], 0.0, MAX_START_CLEARANCE)) - lowest
    if mode == "lift":
        return np.maximum(0.0, -lowest)
    if mode == "constant":
        return np.full_like(lowest, max(0.0, -float(lowest.min())))
    if mode == "none":
        return np.zeros_like(lowest)
    raise ValueError(f"unknown height correction {mode!r}; choose one of {HEIGHT_MODES}")


def clearance_summary(model: mujoco.MjModel, qpos: np.ndarray, foot_geoms) -> dict:
    """Lowest point of all collision geoms per frame (and of those other than the hands), and of the feet
    in the last frame [m]."""
    clear = floor_clearance(model, qpos)
    geoms = list(robot_collision_geoms(model))
    feet = [geoms.index(g) for g in foot_geoms]
    lowest = clear.min(axis=1)
    return {"lowest": lowest, "lowest_body": clear[:, ~hand_geoms(model, geoms)].min(axis=1),
            "min": float(lowest.min()), "argmin": int(lowest.argmin()), "final_foot": float(clear[-1, feet].min())}


# ---------------------------------------------------------------- reading and writing


def read_bones_csv(path: str | Path, model: mujoco.MjModel | None = None, fps: float | None = None,
                   root_pos_scale: float = ROOT_POS_SCALE, height: str = "ground", limit_margin_deg: float = 10.0,
                   check_unit_heuristics: bool = True, align: bool = True, hand_carry_s: float = 0.0
                   ) -> tuple[Motion, dict]:
    """Load and precondition a BONES-SEED G1 CSV; returns (Motion, info) -- info holds the diagnostics [m].
    ``hand_carry_s`` [s]: with ``height`` body or balanced, the arm fix carried from frame to frame
    (:func:`standup.motion.authoring.retarget.lift_hands` ``carry_s``; 0: each frame from the clip's angles)."""
    from standup.sim.scene import RobotIndex
    path = Path(path)
    model = default_model() if model is None else model
    idx = RobotIndex.from_model(model)
    header, body = read_rows(path)
    jcols = [joint_column(j) for j in idx.joint_names]
    cols = column_indices(header, [FRAME_COL, *ROOT_POS_COLS, *ROOT_ROT_COLS, *jcols], path)
    table = parse_numbers(header, body, path)
    tcol = next((header.index(c) for c in TIME_COLS if c in header), None)
    check_frames(table[:, cols[0]], path)
    rate = resolve_fps(fps, None if tcol is None else table[:, tcol], path)
    pos_file, rot_deg, joints_deg = table[:, cols[1:4]], table[:, cols[4:7]], table[:, cols[7:]]
    if check_unit_heuristics:
        check_units(pos_file, joints_deg, root_pos_scale, path)
        check_root_units(pos_file, rot_deg, root_pos_scale, path, ROOT_POS_COLS, ROOT_ROT_COLS)
    check_root_spikes(pos_file * root_pos_scale, rot_deg, rate, path, ROOT_POS_COLS, ROOT_ROT_COLS)
    joints, n_clipped = clip_to_limits(np.radians(joints_deg), idx.joint_names, idx.ctrl_low, idx.ctrl_high,
                                       limit_margin_deg, path)
    pos, quat = pos_file * root_pos_scale, euler_xyz_to_quat(np.radians(rot_deg))
    if align:
        pos, quat = align_to_keyframe(pos, quat, idx.fallen_qpos)
    qpos = np.concatenate([pos, quat, joints], axis=1)
    before = clearance_summary(model, qpos, idx.foot_geoms)
    dz = height_offsets(before["lowest_body" if height in ("body", "balanced") else "lowest"], height)
    qpos[:, 2] += dz
    hands = balance = None
    if height in ("body", "balanced"):
        from standup.motion.authoring.retarget import balance_com, lift_hands  # re-targeting fixes, only when asked

        qpos, hands = lift_hands(model, qpos, rate, carry_s=hand_carry_s)
    if height == "balanced":
        qpos, balance = balance_com(model, qpos, rate)
    after = clearance_summary(model, qpos, idx.foot_geoms)
    info = {
        "file": str(path), "frames": len(qpos), "fps": rate, "duration": (len(qpos) - 1) / rate,
        "joint_values_clipped": n_clipped, "height_mode": height, "hand_carry_s": hand_carry_s,
        "min_clearance_before": before["min"], "min_clearance_frame_before": before["argmin"],
        "final_foot_clearance_before": before["final_foot"],
        "dz_min": float(dz.min()), "dz_max": float(dz.max()), "dz_first": float(dz[0]), "dz_last": float(dz[-1]),
        "min_clearance_after": after["min"], "final_foot_clearance_after": after["final_foot"],
        "root_z_first": float(qpos[0, 2]), "root_z_last": float(qpos[-1, 2]), "hands": hands,
        "balance": balance,
    }
    source = (f"{path.name} (BONES-SEED csv; aligned to 'fallen'; height={height}: "
              f"dz {dz.min():+.3f}..{dz.max():+.3f} m, lowest point {before['min']:+.3f} -> {after['min']:+.3f} m)")
    prep = {"from": path.name, "sha256": file_sha256(path), "reader": "bones_csv", "fps": rate,
            "root_pos_scale": root_pos_scale, "limit_margin_deg": limit_margin_deg, "align": bool(align),
            "height": height, "hand_carry_s": float(hand_carry_s)}
    return Motion.from_qpos(model, qpos, rate, source, idx.joint_names, prep), info


def file_sha256(path: str | Path, digits: int = 16) -> str:
    """The first ``digits`` hex digits (64: all) of a file's SHA-256, read in 1 MiB chunks: which source a
    motion was made from (16), and the files a deployment spec names (``standup.deploy.spec.sha256``)."""
    import hashlib

    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()[:digits]


def load_bones_csv(path: str | Path, model: mujoco.MjModel | None = None, **kwargs) -> Motion:
    """:func:`read_bones_csv` without the diagnostics."""
    return read_bones_csv(path, model, **kwargs)[0]


def write_bones_csv(path: str | Path, qpos: np.ndarray, joint_names, root_pos_scale: float = ROOT_POS_SCALE) -> Path:
    """Write (T, 36) qpos [m, quat, rad] in the BONES-SEED layout (cm, deg, extrinsic XYZ Euler, MJCF order).

    The root's Euler angles are written in (-180, 180] at the file's precision: a rotation of exactly a half
    turn would otherwise come out as +180 or -180 by the sign of a zero (which differs between CPUs' libm),
    flipping from frame to frame. Near pitch +-90 deg the other two angles still jump by 180 deg together
    (the gimbal lock of any Euler convention); the rotation itself is continuous.
    """
    path = Path(path)
    qpos = np.asarray(qpos, dtype=np.float64)
    cols = [FRAME_COL, *ROOT_POS_COLS, *ROOT_ROT_COLS, *(joint_column(j) for j in joint_names)]
    rot = np.round(np.degrees(quat_to_euler_xyz(qpos[:, 3:7])), CSV_DECIMALS)
    rot[rot <= -180.0] += 360.0
    table = np.concatenate([qpos[:, :3] / root_pos_scale, rot, np.degrees(qpos[:, 7:])], axis=1)
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "w", newline="") as f:
        f.write(",".join(cols) + "\n")
        for i, row in enumerate(table):
            f.write(f"{i}," + ",".join(f"{v:.{CSV_DECIMALS}f}" for v in row) + "\n")
    return path
