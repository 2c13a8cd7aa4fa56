"""Kinematic re-targeting fixes for a clip retargeted to another G1 model: hands put back on the floor.

A BONES-SEED clip retargeted to the G1 by a kinematic retargeter can push a hand through the floor
of this model (the authors' clip: the right hand up to 0.176 m deep, 288 frames = 2.4 s, before the rise).
A whole-body height correction that removes that penetration lifts everything else off the floor
and leaves the reference standing on one hand. :func:`lift_hands` instead bends the arm: per frame
and side, the arm joints (shoulder pitch, roll, yaw, elbow) take the smallest change (damped least
squares from the clip's own angles, within the joint limits) that raises the hand's lowest point to
the floor. Frames where the hand is above the floor are left untouched, so the fix is continuous:
it starts and ends where the clip's own hand meets the floor. Units: [m], [rad].
"""

from __future__ import annotations

import mujoco
import numpy as np

from standup.motion.kinematics import geom_lowest_z, hand_geoms, robot_collision_geoms

ARM_JOINTS = ("shoulder_pitch", "shoulder_roll", "shoulder_yaw", "elbow")  # moved to lift a hand
SIDES = ("left", "right")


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


def lift_hands(model: mujoco.MjModel, qpos: np.ndarray, joints=ARM_JOINTS, tol: float = 1e-5
               ) -> tuple[np.ndarray, dict]:
    """Every frame of (T, nq) ``qpos`` with its hands out of the floor by their arm ``joints``.

    A hand less than ``tol`` [m] below the floor counts as on it. Returns (qpos, info): info per side
    has the lifted frame count, the deepest hand point before [m] (<= 0 where it went through), what
    is left after (>= 0) and the largest change per joint [rad].
    """
    from standup.sim.scene import RobotIndex
    idx = RobotIndex.from_model(model)
    data = mujoco.MjData(model)
    geoms = robot_collision_geoms(model)
    out = np.array(qpos, dtype=np.float64, copy=True)
    info = {}
    for side in SIDES:
        g = geoms[hand_geoms(model, geoms, side)]
        names = [f"{side}_{j}_joint" for j in joints]
        missing = [n for n in names if n not in idx.joint_names]
        if missing:
            raise ValueError(f"lift_hands: the model has no joint(s) {missing}")
        jid = [idx.joint_names.index(n) for n in names]
        qadr = 7 + np.array(jid)
        frames, deepest, left = 0, 0.0, 0.0
        for i in range(len(out)):
            depth = _lowest(model, data, out[i], g)
            if depth > -tol:
                continue
            frames, deepest = frames + 1, min(deepest, depth)
            out[i], rest = lift_hand(model, data, out[i], g, qadr, idx.ctrl_low[jid], idx.ctrl_high[jid], tol=tol)
            left = max(left, rest)
        change = np.abs(out[:, qadr] - np.asarray(qpos)[:, qadr]).max(axis=0)
        info[side] = {"frames": frames, "deepest_before": deepest, "left_after": left,
                      "max_change": dict(zip(names, change.tolist()))}
    return out, info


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
