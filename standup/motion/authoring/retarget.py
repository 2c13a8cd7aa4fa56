"""Kinematic re-targeting fixes for a clip retargeted to another G1 model: hands put back on the floor,
the centre of mass moved over the feet.

A BONES-SEED clip retargeted to the G1 by a kinematic retargeter can push a hand through the floor
of this model (the authors' clip: the right hand up to 0.176 m deep, 288 frames = 2.4 s, before the rise).
A whole-body height correction that removes that penetration lifts everything else off the floor
and leaves the reference standing on one hand. :func:`lift_hands` instead bends the arm: per frame
and side, the arm joints (shoulder pitch, roll, yaw, elbow) take a small change (damped least
squares, within the joint limits) that raises the hand's lowest point to the floor. By default
(``carry_s=0``, the reference the shipped clip policies were trained on) each frame's solve starts
from the clip's own angles; where the hand's lowest point moves between its geoms the least-squares
direction flips, and the authors' clip's right arm then swings at up to 10.8 rad/s around 4.57 s (the
clip's own right arm: at most 3.6 rad/s). With ``carry_s`` > 0 each frame's solve starts from the
previous frame's change, decayed with that time constant, so the change is continuous in time: it
starts where the clip's own hand meets the floor and fades out within a few ``carry_s`` after it leaves.

A human rise uses momentum that a robot lagging its reference does not have. Where both feet alone
touch the floor, :func:`balance_com` shifts the root horizontally, legs solved by IK onto the clip's
own foot poses, until the centre of mass is ``margin`` inside the feet's support; the shift is a
smooth bump (dilated, then Hann-filtered over ``blend_s``), so it fades in and out. Units: [m], [rad], [s].
"""

from __future__ import annotations

import mujoco
import numpy as np

from standup.motion.authoring.checks import feet_support
from standup.motion.authoring.keyposes import LEGS, Ctx, foot_poses, leg_ik
from standup.motion.kinematics import geom_lowest_z, hand_geoms, robot_collision_geoms

ARM_JOINTS = ("shoulder_pitch", "shoulder_roll", "shoulder_yaw", "elbow")  # moved to lift a hand
SIDES = ("left", "right")
FADED = 1e-4  # [rad] a carried arm change smaller than this is dropped (the arm back on the clip's angles)


def _lowest(model, data, q, geoms) -> float:
    data.qpos[:] = q
    mujoco.mj_kinematics(model, data)
    return float(geom_lowest_z(model, data, geoms).min())


def lift_hand(model: mujoco.MjModel, data: mujoco.MjData, q: np.ndarray, geoms: np.ndarray, qadr: np.ndarray,
              low: np.ndarray, high: np.ndarray, tol: float = 1e-5, iters: int = 50, damping: float = 1e-3,
              max_step: float = 0.1) -> tuple[np.ndarray, float]:
    """Move the joints at ``qadr`` of one frame ``q`` until the lowest point of ``geoms`` is on the floor.

    Damped least squares on the 1-d constraint lowest(q) = 0 (finite-difference gradient), steps of at
    most ``max_step`` [rad], joints clipped to [low, high]. Returns (q, remaining depth [m], >= 0).
    """
    x = q.copy()
    for _ in range(iters):
        f = _lowest(model, data, x, geoms)
        if f > -tol:
            return x, 0.0
        grad = np.empty(len(qadr))
        for k, a in enumerate(qadr):
            xx = x.copy()
            xx[a] += 1e-5
            grad[k] = (_lowest(model, data, xx, geoms) - f) / 1e-5
        step = grad * (-f) / (grad @ grad + damping)
        step *= min(1.0, max_step / max(float(np.abs(step).max()), 1e-12))
        x[qadr] = np.clip(x[qadr] + step, low, high)
    return x, max(0.0, -_lowest(model, data, x, geoms))


def lift_hands(model: mujoco.MjModel, qpos: np.ndarray, fps: float, joints=ARM_JOINTS, tol: float = 1e-5,
               carry_s: float = 0.0) -> tuple[np.ndarray, dict]:
    """Every frame of (T, nq) ``qpos`` at ``fps`` [Hz] with its hands out of the floor by their arm ``joints``.

    A hand less than ``tol`` [m] below the floor counts as on it. Frame by frame, the arm starts from the
    clip's angles plus the previous frame's change times exp(-1 / (``carry_s`` fps)) and, where the hand is
    then below the floor, takes the smallest further change that puts it on the floor (``carry_s`` = 0: each
    frame from the clip's own angles). Returns (qpos, info): info per side has the frame count where the
    clip's hand is below the floor, the deepest hand point before [m] (<= 0 where it went through), what is
    left after (>= 0), the frames changed (those and the fade-out) and the largest change per joint [rad].
    """
    from standup.sim.scene import RobotIndex
    if not (np.isfinite(fps) and fps > 0):
        raise ValueError(f"lift_hands: fps must be positive, got {fps}")
    if not (np.isfinite(carry_s) and carry_s >= 0):
        raise ValueError(f"lift_hands: carry_s must be >= 0 [s], got {carry_s}")
    idx = RobotIndex.from_model(model)
    data = mujoco.MjData(model)
    geoms = robot_collision_geoms(model)
    clip = np.array(qpos, dtype=np.float64, copy=True)
    out = clip.copy()
    keep = float(np.exp(-1.0 / (carry_s * fps))) if carry_s > 0 else 0.0
    info = {}
    for side in SIDES:
        g = geoms[hand_geoms(model, geoms, side)]
        names = [f"{side}_{j}_joint" for j in joints]
        missing = [n for n in names if n not in idx.joint_names]
        if missing:
            raise ValueError(f"lift_hands: the model has no joint(s) {missing}")
        jid = [idx.joint_names.index(n) for n in names]
        qadr = 7 + np.array(jid)
        low, high = idx.ctrl_low[jid], idx.ctrl_high[jid]
        frames, deepest, left = 0, 0.0, 0.0
        change = np.zeros(len(qadr))
        for i in range(len(out)):
            depth = _lowest(model, data, clip[i], g)
            if depth <= -tol:
                frames, deepest = frames + 1, min(deepest, depth)
            change *= keep
            if depth > -tol and np.abs(change).max() < FADED:  # the clip's hand is out, the last change faded
                change[:] = 0.0
                continue
            out[i, qadr] = np.clip(clip[i, qadr] + change, low, high)
            if _lowest(model, data, out[i], g) <= -tol:
                out[i], rest = lift_hand(model, data, out[i], g, qadr, low, high, tol=tol)
                left = max(left, rest)
            change = out[i, qadr] - clip[i, qadr]
        moved = np.abs(out[:, qadr] - clip[:, qadr])
        info[side] = {"frames": frames, "deepest_before": deepest, "left_after": left,
                      "frames_changed": int((moved.max(axis=1) > 0).sum()),
                      "max_change": dict(zip(names, moved.max(axis=0).tolist()))}
    return out, info


def format_balance_fix(info: dict) -> str:
    if info["min_margin_before"] is None:
        return "centre of mass over both feet: no frame touches the floor with both feet alone"
    return (f"centre of mass over both feet: root shifted in {info['frames_shifted']} frames by up to "
            f"{info['max_shift'] * 100:.1f} cm ({info['rounds']} rounds), smallest margin on both feet "
            f"{info['min_margin_before'] * 100:+.1f} -> {info['min_margin_after'] * 100:+.1f} cm, "
            f"feet moved by the leg IK up to {info['foot_error'] * 1000:.1f} mm")


def format_lift(info: dict) -> str:
    parts = []
    for side, s in info.items():
        if not s["frames"]:
            parts.append(f"{side} hand never below the floor")
            continue
        moved = ", ".join(f"{n.removeprefix(side + '_').removesuffix('_joint')} {np.degrees(v):.1f}"
                          for n, v in s["max_change"].items())
        parts.append(f"{side} hand below the floor in {s['frames']} frames (deepest {s['deepest_before']:+.3f} m), "
                     f"lifted by the arm (largest change [deg]: {moved}), {s['left_after'] * 1000:.1f} mm left")
    return "hands: " + "; ".join(parts)


def _bump(need: np.ndarray, half: int) -> np.ndarray:
    """(T, 2) smooth curve >= ``need`` where need has one sign per component: per component the
    largest-magnitude value within +-``half`` frames, then a Hann filter of the same half-width."""
    if half < 1:
        return need.copy()
    win = np.hanning(2 * half + 3)[1:-1]
    win /= win.sum()
    out = np.zeros_like(need)
    pad = np.pad(need, ((half, half), (0, 0)))
    for c in range(need.shape[1]):
        stack = np.lib.stride_tricks.sliding_window_view(pad[:, c], 2 * half + 1)
        wide = stack[np.arange(len(stack)), np.abs(stack).argmax(axis=1)]
        out[:, c] = np.convolve(np.pad(wide, half), win, mode="valid")
    return out


def _both_feet_margin(sup: dict) -> np.ndarray:
    """(T,) margin [m] of the frames where both feet alone touch the floor, NaN elsewhere."""
    return np.where(sup["feet_only"] & sup["foot_down"].all(axis=1), sup["margin"], np.nan)


def balance_com(model: mujoco.MjModel, qpos: np.ndarray, fps: float, margin: float = 0.02, blend_s: float = 0.15,
                touch: float = 0.02, rounds: int = 8, gain: float = 1.25) -> tuple[np.ndarray, dict]:
    """Shift the root horizontally where both feet alone touch the floor until the centre of mass is
    ``margin`` [m] inside their support; every shifted frame's legs by IK onto its own foot poses.
    Rounds of: the shortfall along the nearest edge's normal, times ``gain`` (a root shift moves the
    centre of mass less, the legs stay), as a smooth bump of half-width ``blend_s`` [s] added to the
    shift. Single-foot frames (a step) are left as they are: their balance is dynamic.
    Returns (qpos, info: the rounds, shifted frames, the largest shift [m], the smallest both-feet
    margin before and after [m] (None without such frames), the largest foot error after IK [m])."""
    ctx = Ctx.make(model, 0.0)
    base = np.array(qpos, dtype=np.float64, copy=True)
    feet = [foot_poses(ctx, q) for q in base]
    shift, out = np.zeros((len(base), 2)), base.copy()
    half = round(blend_s * fps)
    sup = feet_support(model, out, touch)
    m = _both_feet_margin(sup)
    before = None if np.isnan(m).all() else float(np.nanmin(m))
    r = 0
    while r < rounds:
        short = np.nan_to_num(margin - m, nan=0.0)
        if (short < 1e-4).all():
            break
        shift += _bump(np.where(short[:, None] > 0, gain * short[:, None] * sup["normal"], 0.0), half)
        for i in np.flatnonzero(np.abs(shift).max(axis=1) > 0):
            q = base[i].copy()
            q[:2] += shift[i]
            out[i] = leg_ik(ctx, q, feet[i])
        sup = feet_support(model, out, touch)
        m = _both_feet_margin(sup)
        r += 1
    moved = np.flatnonzero(np.abs(shift).max(axis=1) > 0)
    foot_err = max((float(np.abs(foot_poses(ctx, out[i])[s][0] - feet[i][s][0]).max()) for i in moved for s in LEGS),
                   default=0.0)
    return out, {"rounds": r, "frames_shifted": len(moved), "max_shift": float(np.linalg.norm(shift, axis=1).max()),
                 "min_margin_before": before, "min_margin_after": None if np.isnan(m).all() else float(np.nanmin(m)),
                 "foot_error": foot_err}
