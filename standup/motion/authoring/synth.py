"""Synthesise a licence-clean G1 stand-up reference from a few key poses (``motions/keyposes_*.yaml``).

Units: lengths [m], times [s], angles in the YAML [deg] (radians inside). The *heading frame* H
has x = the direction the robot faces once standing (from the head to the feet while lying),
y = its left, z = up; ``heading_deg`` is the world yaw of H's x axis.

1. Key poses (``standup.motion.authoring.keyposes``). ``keyframe: fallen`` is the model's keyframe
   verbatim. A *floor* pose (sitting) takes its joint angles from the YAML and solves the
   variables in ``solve`` (root_z, root_pitch, or a joint such as ``shoulder_pitch`` = both sides)
   by Gauss-Newton on forward kinematics so that every group in ``contacts`` touches the floor
   (lowest point = 0); its root xy keeps the pelvis sphere where it lay (the pelvis rolls, it
   does not slide). ``plant_feet`` fixes two flat foot targets ``feet_ahead`` in front of the
   pelvis sphere; from then on the legs are solved by IK, the root is placed relative to the feet
   (``root_ahead_of_feet``) and, with ``balance``, moved fore-aft until the centre of mass is over
   the feet at the stand keyframe's offset. ``keyframe: stand`` is the stand keyframe (joints and
   root orientation) centred on the planted feet; the feet pivot into its stance while rising.
2. In between: quintic smoothstep (zero velocity and acceleration at every key pose) of the
   joints, root position and foot targets, slerp of the orientations; legs by IK once planted.
3. Per-frame contact projection. Before the feet are planted the trunk (pelvis, hips, back) is
   put on the floor (its clearance interpolated between key poses) and a limb that would dip
   below the floor is lifted by its ``limb_fixes`` joint (arms: shoulder pitch, legs: hip
   pitch). While planted, the root is lifted where a non-foot geom would dip below the floor.
   Config options: ``limb_fixes`` ([[group, joint var], ...]; ``[]`` = none), ``lift_body`` (raise a
   pre-planting frame until its lowest point is on the floor); key poses may add ``root_rot_deg``
   (rotations about heading-frame axes after ``root_rpy_deg``, e.g. a roll onto the front).
4. Hands on the floor (key-pose option ``hands``: slide, hold, release; ``standup.motion.authoring.hands``):
   in the segment ending at such a pose the body is placed by everything but the arms, and the arms put
   the hands on floor spots instead of following their interpolated angles.
5. Rolling without slipping (key-pose option ``no_slip: true``; ``standup.motion.authoring.no_slip``): in the
   segment ending at such a pose the root moves over the floor so that the touching geoms do not slide on
   average, and every later frame moves with it.
"""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np
import yaml

from standup.motion.bones import default_model, write_bones_csv
from standup.motion.authoring import hands, no_slip
from standup.motion.authoring.keyposes import LEGS, Ctx, blend_targets, joint_var_index, leg_ik, smootherstep, solve_keyposes
from standup.motion.kinematics import slerp

LIMB_FIXES = (("arms", "elbow"), ("legs", "hip_pitch"))
SHIPPED = (("keyposes_supine.yaml", "default_standup.csv"),  # (key-pose config, motion file) in motions/
           ("keyposes_roll.yaml", "roll_standup.csv"))


def load_config(path: str | Path) -> dict:
    """Read a key-pose YAML (see ``motions/keyposes_supine.yaml``)."""
    with open(path) as f:
        cfg = yaml.safe_load(f)
    if not isinstance(cfg, dict) or not isinstance(cfg.get("key_poses"), list) or len(cfg["key_poses"]) < 2:
        raise ValueError(f"{path}: expected a mapping with a list of at least two 'key_poses'")
    return cfg


def lift_limb(ctx: Ctx, q: np.ndarray, group: str, var: str, touch: bool = False, iters: int = 20) -> np.ndarray:
    """If ``group`` dips below the floor (or, with ``touch``, is off it), move joint variable ``var``
    (both sides) until the group just touches the floor."""
    low = ctx.lowest(q, group)
    if low >= 0.0 and not touch:
        return q
    idx = joint_var_index(ctx.names, var)
    jid = [ctx.m.actuator_trnid[j, 0] for j, _ in idx]
    lo, hi = ctx.m.jnt_range[jid, 0], ctx.m.jnt_range[jid, 1]

    def moved(delta):
        out = q.copy()
        for (j, sign), a, b in zip(idx, lo, hi):
            out[7 + j] = np.clip(q[7 + j] + sign * delta, a, b)
        return out

    delta, eps = 0.0, 1e-5
    for _ in range(iters):
        f = ctx.lowest(moved(delta), group)
        if abs(f) < 1e-7:
            break
        df = (ctx.lowest(moved(delta + eps), group) - f) / eps
        if abs(df) < 1e-6:
            break
        delta += float(np.clip(-f / df, -0.1, 0.1))
    return moved(delta)


def floor_frame(ctx: Ctx, q: np.ndarray, trunk_clearance: float, touching=(), fixes=LIMB_FIXES,
                lift_body: bool = False, hand_spots: np.ndarray | None = None, seed: np.ndarray | None = None
                ) -> np.ndarray:
    """Project a pre-planting frame onto the floor: trunk at ``trunk_clearance`` [m], limbs lifted out of
    it, the limb groups in ``touching`` (on the floor at both ends of the segment) kept on it, and the
    whole body lowered if nothing touches (with ``lift_body``, also raised if a limb still dips). With
    ``hand_spots`` (2, 2) [m] the body is placed by everything but the arms, and the arms then put the
    hands on those spots (``hands.place_hands``, from the previous frame ``seed``'s arms)."""
    q = q.copy()
    q[2] += trunk_clearance - ctx.lowest(q, "trunk")
    for group, var in fixes:
        if hand_spots is None or group != "arms":
            q = lift_limb(ctx, q, group, var, touch=group in touching)
    low = ctx.lowest(q)
    low = float((low if hand_spots is None else np.delete(low, ctx.cols["arms"])).min())
    q[2] -= low if lift_body else max(0.0, low)  # no flight phase: something always touches the floor
    if hand_spots is not None:
        q = hands.place_hands(ctx, q, hand_spots, seed)[0]
        q[2] -= min(0.0, float(ctx.lowest(q).min()))  # a hand short of its spot may end a fraction of a mm deep
    return q


def touching_groups(spec_a: dict, spec_b: dict, planted_b: bool) -> set:
    """Limb groups on the floor at both ends of a segment (feet count as the 'legs' group)."""
    def down(spec, planted):
        g = set(spec.get("contacts", [])) | ({"feet"} if planted else set())
        return {"legs" if x in ("feet", "knees") else "arms" if x == "hands" else x for x in g}
    return down(spec_a, False) & down(spec_b, planted_b)


def planted_frame(ctx: Ctx, q: np.ndarray, targets: dict, seed: np.ndarray | None, fixes=LIMB_FIXES,
                  hand_spots: np.ndarray | None = None) -> np.ndarray:
    """Legs by IK onto ``targets`` (warm-started from ``seed``), arms lifted out of the floor (if ``fixes``
    names an arm joint), and the root lifted if a non-foot geom still dips below it; with ``hand_spots``
    (2, 2) [m] the arms put the hands on those spots instead, and the root is lifted by the rest."""
    q = q.copy()
    if seed is not None:
        for side in LEGS:
            q[ctx.leg_qadr[side]] = seed[ctx.leg_qadr[side]]
    q = leg_ik(ctx, q, targets)
    arm_joint = dict(fixes).get("arms")
    if arm_joint and hand_spots is None:
        q = lift_limb(ctx, q, "arms", arm_joint)
    low = ctx.lowest(q)
    rest = [c for c in ctx.cols["nonfoot"] if hand_spots is None or c not in ctx.cols["arms"]]
    lift = -float(low[rest].min())
    if lift > 0:
        q[2] += lift
        q = leg_ik(ctx, q, targets)
    return q if hand_spots is None else hands.place_hands(ctx, q, hand_spots, seed)[0]


def interpolate(qa: np.ndarray, qb: np.ndarray, s: float) -> np.ndarray:
    """Root position and joints linear in s, root orientation by slerp."""
    return np.concatenate([(1 - s) * qa[:3] + s * qb[:3], slerp(qa[3:7], qb[3:7], np.array([s]))[0],
                           (1 - s) * qa[7:] + s * qb[7:]])


def frame_times(keys, fps: float) -> tuple[np.ndarray, np.ndarray]:
    """Key-pose times [s] (cumulative durations) and the frame times [s] up to the last key's hold."""
    times = np.cumsum([0.0] + [float(s["duration"]) for s, _, _ in keys[1:]])
    total = times[-1] + float(keys[-1][0].get("hold", 0.0))
    return times, np.arange(int(round(total * fps)) + 1) / fps


def finish(ctx: Ctx, qpos: np.ndarray, fps: float, max_speed: float = 20.0) -> np.ndarray:
    """Clip the joints to their ranges and reject a trajectory with a jump (joint speed > max_speed rad/s)."""
    jid = ctx.m.actuator_trnid[:, 0]
    qpos[:, 7:] = np.clip(qpos[:, 7:], ctx.m.jnt_range[jid, 0], ctx.m.jnt_range[jid, 1])
    speed = np.abs(np.diff(qpos[:, 7:], axis=0)) * fps
    if speed.max() > max_speed:
        i, j = np.unravel_index(int(np.argmax(speed)), speed.shape)
        raise ValueError(f"synthesised motion jumps: {ctx.names[j]} moves at {speed[i, j]:.0f} rad/s at frame {i} "
                         f"({i / fps:.2f} s); adjust the key poses around that time")
    return qpos


def synthesize(cfg: dict, model: mujoco.MjModel | None = None) -> tuple[np.ndarray, dict]:
    """Key poses -> (T, 36) qpos at ``cfg['fps']`` [Hz], and an info dict (key-pose times [s], poses)."""
    model = default_model() if model is None else model
    ctx = Ctx.make(model, float(cfg.get("heading_deg", -90.0)))
    fps = float(cfg.get("fps", 120))
    fixes = [tuple(f) for f in cfg.get("limb_fixes", LIMB_FIXES)]
    keys, plan = solve_keyposes(ctx, cfg)
    feet = [None if not p else plan.stand_targets if s.get("keyframe") == "stand" else plan.targets for s, _, p in keys]
    trunk = [ctx.lowest(q, "trunk") for _, q, _ in keys]
    hand_spots = [hands.spots(ctx, q) for _, q, _ in keys]
    times, t = frame_times(keys, fps)
    qpos, seed, held, hand_err = np.empty((len(t), model.nq)), None, None, {}
    for i, ti in enumerate(t):
        k = min(int(np.searchsorted(times, ti, side="right")) - 1, len(keys) - 2)
        (sa, qa, pa), (sb, qb, pb) = keys[k], keys[k + 1]
        u = (ti - times[k]) / (times[k + 1] - times[k])
        s = float(smootherstep(u))
        spots = hands.segment_spots(sb, hand_spots[k], hand_spots[k + 1], u)
        if s in (0.0, 1.0):
            q = (qa if s == 0.0 else qb).copy()
        elif pa and pb:
            q = planted_frame(ctx, interpolate(qa, qb, s), blend_targets(feet[k], feet[k + 1], s), seed, fixes,
                              spots)
        else:
            q = floor_frame(ctx, interpolate(qa, qb, s), (1 - s) * trunk[k] + s * trunk[k + 1],
                            touching_groups(sa, sb, pb), fixes, bool(cfg.get("lift_body", False)), spots, seed)
        if spots is not None:
            err = float(np.abs(hands.hand_error(ctx, q, spots)).max())
            hand_err[sb["name"]] = max(hand_err.get(sb["name"], 0.0), err)
            held = q
        elif sb.get("hands") == "release" and 0.0 < s < 1.0:  # the arms leave the held spots smoothly
            q = hands.release(ctx, held, q, sb, u)
        qpos[i] = seed = q
    steps = no_slip.no_slip_steps([s for s, _, _ in keys], times, t)
    shift = np.zeros(2)
    if steps.any():  # the root travels as a rolling body does (after the frames: a horizontal shift changes no contact)
        qpos, path = no_slip.roll_without_slipping(model, qpos, steps)
        shift = path[-1]
    info = {"fps": fps, "key_times": dict(zip([s["name"] for s, _, _ in keys], times.tolist())),
            "key_qpos": {s["name"]: q.copy() for s, q, _ in keys},
            "planted_from": float(times[next(i for i, (_, _, p) in enumerate(keys) if p)]),
            "com_ahead": plan.com_ahead, "hand_error": hand_err, "no_slip_shift": shift.tolist()}
    return finish(ctx, qpos, fps), info


def make_motion_file(config: str | Path, out_csv: str | Path, model: mujoco.MjModel | None = None) -> dict:
    """Synthesise ``config`` and write it to ``out_csv`` in the BONES-SEED layout; returns the info dict."""
    from standup.sim.scene import RobotIndex
    model = default_model() if model is None else model
    qpos, info = synthesize(load_config(config), model)
    write_bones_csv(out_csv, qpos, RobotIndex.from_model(model).joint_names)
    info["frames"] = len(qpos)
    return info
