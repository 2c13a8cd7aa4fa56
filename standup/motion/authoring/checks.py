"""Sanity checks of a reference motion: kinematics (floor, limits, feet, keyframes) and PD tracking.

Units: [m], [rad], [s]. Both checks run on plain CPU MuJoCo.
"""

from __future__ import annotations

import mujoco
import numpy as np

from standup.motion.kinematics import body_frames, floor_clearance, geom_lowest_z, hand_geoms, robot_collision_geoms
from standup.motion.motion import Motion


def kinematic_report(motion: Motion, model: mujoco.MjModel, weight_bearing_from: float | None = None) -> dict:
    """Floor clearance, joint-limit excess, keyframe match and (from ``weight_bearing_from`` [s]) the feet.

    Feet: lowest foot point per frame (min over both feet, and the worse of the two feet: max over
    feet of each foot's lowest point) and the sole tilt (angle between the foot z axis and world z).
    """
    from standup.sim.scene import RobotIndex
    idx = RobotIndex.from_model(model)
    geoms = list(robot_collision_geoms(model))
    clear = floor_clearance(model, motion.qpos)
    low = clear.min(axis=1)
    t_min, g_min = np.unravel_index(int(np.argmin(clear)), clear.shape)
    excess = np.maximum(idx.ctrl_low - motion.joint_pos, motion.joint_pos - idx.ctrl_high)
    rep = {
        "min_clearance": float(low.min()), "min_clearance_frame": int(t_min),
        "min_clearance_geom": mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, int(geoms[g_min])),
        "max_limit_excess": float(excess.max()),
        "first_joint_err_fallen": float(np.abs(motion.joint_pos[0] - idx.fallen_qpos[7:]).max()),
        "first_root_err_fallen": float(np.linalg.norm(motion.root_pos[0] - idx.fallen_qpos[:3])),
        "last_joint_err_stand": float(np.abs(motion.joint_pos[-1] - idx.stand_qpos[7:]).max()),
        "last_root_z": float(motion.root_pos[-1, 2]),
    }
    rep["self_penetration"], rep["self_penetration_frame"], rep["self_penetration_pair"] = \
        self_penetration(model, motion.qpos)
    if weight_bearing_from is not None:
        frames = np.arange(motion.frame_index(weight_bearing_from), motion.num_frames)
        per_foot = [[geoms.index(g) for g in idx.foot_geoms if model.geom_bodyid[g] == b] for b in idx.foot_bodies]
        foot_low = np.stack([clear[frames][:, cols].min(axis=1) for cols in per_foot], axis=1)
        _, mats = body_frames(model, motion.qpos[frames], idx.foot_bodies)
        tilt = np.arccos(np.clip(mats[:, :, 2, 2], -1, 1))
        rep.update({"feet_max_lowest": float(foot_low.max()), "feet_min_lowest": float(foot_low.min()),
                    "feet_max_tilt_deg": float(np.degrees(tilt.max()))})
    return rep


def floor_support(motion: Motion, model: mujoco.MjModel, touch: float = 0.02) -> dict:
    """What holds the reference up: per frame, the bodies with a collision geom within ``touch`` [m]
    of the floor. A stand-up always has something on the floor; a frame touching nothing floats, and
    a frame touching with the hands alone is a handstand the robot cannot hold (for example a clip
    whose height correction lifted the body until only a penetrating hand reached the floor).

    Returns the frame counts and seconds of both, the longest hands-only stretch [s] and where it
    starts [s], and ``bodies``: the touching body names of every frame.
    """
    geoms = robot_collision_geoms(model)
    near = floor_clearance(model, motion.qpos, geoms) < touch
    names = [mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, int(model.geom_bodyid[g])) for g in geoms]
    hand = hand_geoms(model, geoms)
    floating = ~near.any(axis=1)
    hands_only = near.any(axis=1) & ~(near & ~hand).any(axis=1)
    run, best, best_start = 0, 0, 0
    for i, h in enumerate(hands_only):
        run = run + 1 if h else 0
        if run > best:
            best, best_start = run, i - run + 1
    return {"touch": touch, "frames": motion.num_frames,
            "floating_frames": int(floating.sum()), "floating_s": float(floating.sum() / motion.fps),
            "hands_only_frames": int(hands_only.sum()), "hands_only_s": float(hands_only.sum() / motion.fps),
            "longest_hands_only_s": best / motion.fps, "longest_hands_only_from_s": best_start / motion.fps,
            "bodies": [sorted({names[j] for j in np.flatnonzero(row)}) for row in near]}


def format_support(rep: dict) -> str:
    return (f"floor support (a body within {rep['touch'] * 100:g} cm of the floor): nothing in "
            f"{rep['floating_frames']} frames ({rep['floating_s']:.2f} s), the hands alone in "
            f"{rep['hands_only_frames']} frames ({rep['hands_only_s']:.2f} s; longest {rep['longest_hands_only_s']:.2f} s "
            f"from {rep['longest_hands_only_from_s']:.2f} s)")


def _lowest_local_point(model: mujoco.MjModel, data: mujoco.MjData, g: int) -> np.ndarray:
    """The material point of geom ``g`` nearest the floor, in the geom's own frame. Sphere: straight below
    the centre. Capsule: below its lower axis end, or below the centre when the axis lies within 5 deg of
    horizontal (it then touches along its length). Box: the lowest corner."""
    r, size, gt = data.geom_xmat[g].reshape(3, 3), model.geom_size[g], model.geom_type[g]
    down = r.T @ np.array([0.0, 0.0, -1.0])  # world -z in the geom frame
    if gt == mujoco.mjtGeom.mjGEOM_SPHERE:
        return size[0] * down
    if gt == mujoco.mjtGeom.mjGEOM_CAPSULE:
        end = np.zeros(3) if abs(r[2, 2]) < np.sin(np.radians(5)) else np.array([0.0, 0.0, -np.sign(r[2, 2]) * size[1]])
        return end + size[0] * down
    if gt == mujoco.mjtGeom.mjGEOM_BOX:
        return -np.sign(r[2, :]) * size
    raise ValueError(f"geom {g} has type {int(gt)}; the slide check handles sphere, capsule, box only")


def slide_vectors(model: mujoco.MjModel, qpos: np.ndarray, touch: float = 0.01
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(geoms (G,), slide (T-1, G, 2) [m], touching (T-1, G)): for each frame step and robot collision geom, the
    horizontal displacement of its material point nearest the floor (the point of frame t carried to frame t+1),
    and whether the geom is within ``touch`` [m] of the floor in both frames."""
    geoms = robot_collision_geoms(model)
    data = mujoco.MjData(model)
    T = len(qpos)
    world = np.empty((T, len(geoms), 3))  # lowest material point at frame t (world)
    carried = np.empty((T, len(geoms), 3))  # the same material point of frame t-1, carried to frame t
    clear = np.empty((T, len(geoms)))
    local = None
    for t, q in enumerate(qpos):
        data.qpos[:] = q
        mujoco.mj_kinematics(model, data)
        if local is not None:
            for k, g in enumerate(geoms):
                carried[t, k] = data.geom_xpos[g] + data.geom_xmat[g].reshape(3, 3) @ local[k]
        local = np.stack([_lowest_local_point(model, data, g) for g in geoms])
        for k, g in enumerate(geoms):
            world[t, k] = data.geom_xpos[g] + data.geom_xmat[g].reshape(3, 3) @ local[k]
        clear[t] = geom_lowest_z(model, data, geoms)
    return geoms, carried[1:, :, :2] - world[:-1, :, :2], (clear[:-1] < touch) & (clear[1:] < touch)


def floor_slide(motion: Motion, model: mujoco.MjModel, touch: float = 0.01) -> dict:
    """How far the reference drags the body over the floor: for every collision geom within ``touch`` [m]
    of the floor in two consecutive frames, the horizontal displacement of its material point nearest the
    floor (the point friction acts on; a body rolling without slipping moves it by ~0). A tracking policy
    cannot follow a reference that slides a loaded limb far: friction resists it (the paper's floor: 1.0).

    Returns ``touch``; per body (any geom of it touching) the summed slide [m] and the largest slide speed
    [m/s] with its time [s]; and the worst body's values (``max_body``, ``max_slide_m``, ``max_speed``,
    ``max_speed_t``)."""
    geoms, vec, touching = slide_vectors(model, motion.qpos, touch)
    step = np.where(touching, np.linalg.norm(vec, axis=2), 0.0)  # (T-1, G)
    bodies = {}
    for k, g in enumerate(geoms):
        name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, int(model.geom_bodyid[g]))
        bodies.setdefault(name, []).append(k)
    per = {}
    for name, cols in bodies.items():
        worst = step[:, cols].max(axis=1)  # the body's fastest-sliding touching geom per frame
        if worst.any():
            i = int(np.argmax(worst))
            per[name] = {"slide_m": float(worst.sum()), "max_speed": float(worst[i] * motion.fps),
                         "max_speed_t": (i + 1) / motion.fps}
    rep = {"touch": touch, "bodies": per, "max_body": None, "max_slide_m": 0.0, "max_speed": 0.0, "max_speed_t": 0.0}
    if per:
        name = max(per, key=lambda b: per[b]["slide_m"])
        rep.update(max_body=name, max_slide_m=per[name]["slide_m"], max_speed=max(v["max_speed"] for v in per.values()),
                   max_speed_t=max(per.values(), key=lambda v: v["max_speed"])["max_speed_t"])
    return rep


def format_slide(rep: dict, top: int = 4) -> str:
    if not rep["bodies"]:
        return f"floor slide (touching within {rep['touch'] * 100:g} cm): none"
    ranked = sorted(rep["bodies"].items(), key=lambda kv: -kv[1]["slide_m"])[:top]
    parts = ", ".join(f"{b} {v['slide_m']:.2f} m (up to {v['max_speed']:.2f} m/s at {v['max_speed_t']:.2f} s)"
                      for b, v in ranked)
    return f"floor slide while touching (within {rep['touch'] * 100:g} cm; the most): {parts}"


def convex_hull(points: np.ndarray) -> np.ndarray:
    """Counter-clockwise convex hull (H, 2) of (N, 2) points (Andrew's monotone chain)."""
    pts = sorted(map(tuple, np.asarray(points, dtype=np.float64)))
    if len(pts) < 3:
        return np.array(pts)

    def turn(o, a, b):  # z of (a - o) x (b - o): > 0 for a left turn
        return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])

    def half(seq):
        out = []
        for p in seq:
            while len(out) >= 2 and turn(out[-2], out[-1], p) <= 0:
                out.pop()
            out.append(p)
        return out[:-1]
    return np.array(half(pts) + half(reversed(pts)))


def hull_margin(hull: np.ndarray, point: np.ndarray) -> float:
    """Distance [m] from ``point`` to the edges of a convex CCW polygon: > 0 inside, < 0 outside
    (outside: minus the distance to the farthest-violated edge line)."""
    return hull_margin_normal(hull, point)[0]


def hull_margin_normal(hull: np.ndarray, point: np.ndarray) -> tuple[float, np.ndarray]:
    """:func:`hull_margin` and the inward unit normal (2,) of the edge that sets it: moving ``point``
    by d along it raises the margin by d, until another edge becomes the nearest."""
    edges = np.roll(hull, -1, axis=0) - hull
    normal = np.stack([-edges[:, 1], edges[:, 0]], axis=1) / np.linalg.norm(edges, axis=1, keepdims=True)
    dist = ((point - hull) * normal).sum(axis=1)
    k = int(np.argmin(dist))
    return float(dist[k]), normal[k]


def feet_support(model: mujoco.MjModel, qpos: np.ndarray, touch: float = 0.02) -> dict:
    """Per frame of (T, nq) ``qpos``: whether only the feet touch the floor (a collision geom within
    ``touch`` [m]), which foot bodies touch, and for feet-only frames the margin [m] of the centre of
    mass's floor projection inside the convex hull of the touching foot geoms (capsule ends; > 0
    inside, NaN elsewhere) with the inward normal (T, 2) of the edge that sets it."""
    from standup.sim.scene import RobotIndex
    idx = RobotIndex.from_model(model)
    geoms = robot_collision_geoms(model)
    qpos = np.atleast_2d(qpos)
    near = floor_clearance(model, qpos, geoms) < touch
    feet = np.isin(geoms, idx.foot_geoms)
    feet_only = near[:, feet].any(axis=1) & ~near[:, ~feet].any(axis=1)
    foot_down = np.stack([(near & (model.geom_bodyid[geoms] == b)).any(axis=1) for b in idx.foot_bodies], axis=1)
    margin, normal = _com_margins(model, qpos, feet_only, geoms, near & feet)
    return {"feet_only": feet_only, "foot_down": foot_down, "margin": margin, "normal": normal}


TRUNK_BODIES = ("pelvis", "torso_link")  # a frame touching the floor with these lies or sits: not held up by limbs


def _capsule_floor_points(model: mujoco.MjModel, data: mujoco.MjData, geoms, touch: float | None = None
                          ) -> list[np.ndarray]:
    """Floor projections (2,) of the axis ends of each capsule geom (the support a capsule gives): both
    ends, or with ``touch`` [m] those whose sphere comes within ``touch`` of the floor (a shin on its knee
    gives the knee end, not the ankle)."""
    pts = []
    for g in geoms:
        axis = data.geom_xmat[g].reshape(3, 3)[:, 2] * model.geom_size[g][1]
        for end in (data.geom_xpos[g] + axis, data.geom_xpos[g] - axis):
            if touch is None or end[2] - model.geom_size[g][0] < touch:
                pts.append(end[:2].copy())
    return pts


def _com_margins(model: mujoco.MjModel, qpos: np.ndarray, frames: np.ndarray, geoms: np.ndarray,
                 support: np.ndarray, touch: float | None = None) -> tuple[np.ndarray, np.ndarray]:
    """For each frame in ``frames`` (T,) bool: the margin [m] of the centre of mass's floor projection inside
    the convex hull of the capsule ends (:func:`_capsule_floor_points` with ``touch``) of the geoms
    ``support`` (T, len(geoms)) bool marks, and the inward normal of the edge that sets it; NaN and 0
    elsewhere, and where the hull has fewer than 3 corners (a line holds no centre of mass)."""
    margin, normal = np.full(len(qpos), np.nan), np.zeros((len(qpos), 2))
    d = mujoco.MjData(model)
    for i in np.flatnonzero(frames):
        d.qpos[:] = qpos[i]
        mujoco.mj_kinematics(model, d)
        mujoco.mj_comPos(model, d)
        hull = convex_hull(np.array(_capsule_floor_points(model, d, geoms[support[i]], touch)))
        if len(hull) >= 3:
            margin[i], normal[i] = hull_margin_normal(hull, d.subtree_com[1][:2])
    return margin, normal


def limb_support(model: mujoco.MjModel, qpos: np.ndarray, touch: float = 0.02) -> dict:
    """Per frame of (T, nq) ``qpos``: whether limbs alone hold the body up (something within ``touch`` [m]
    of the floor, nothing of the pelvis or torso, and more than one foot by itself: a step on one foot is
    dynamic), which hands touch, and for those frames the margin [m] of the centre of mass's floor
    projection inside the convex hull of the touching geoms (their capsule ends within ``touch``; > 0
    inside, NaN elsewhere) with the inward normal (T, 2) of the edge that sets it. :func:`feet_support` is
    the same over the frames where the feet alone touch."""
    from standup.sim.scene import RobotIndex
    idx = RobotIndex.from_model(model)
    geoms = robot_collision_geoms(model)
    qpos = np.atleast_2d(qpos)
    near = floor_clearance(model, qpos, geoms) < touch
    body = model.geom_bodyid[geoms]
    trunk = np.isin(body, [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, b) for b in TRUNK_BODIES])
    foot_down = np.stack([(near & (body == b)).any(axis=1) for b in idx.foot_bodies], axis=1)
    one_foot = foot_down.sum(axis=1) == 1
    single = one_foot & ~(near & ~np.isin(geoms, idx.foot_geoms)).any(axis=1)
    limbs = near.any(axis=1) & ~near[:, trunk].any(axis=1) & ~single
    hand_down = np.stack([(near & hand_geoms(model, geoms, side)).any(axis=1) for side in ("left", "right")], axis=1)
    margin, normal = _com_margins(model, qpos, limbs, geoms, near, touch)
    return {"limbs_only": limbs, "foot_down": foot_down, "hand_down": hand_down, "margin": margin, "normal": normal}


def limbs_balance(motion: Motion, model: mujoco.MjModel, touch: float = 0.02) -> dict:
    """:func:`feet_balance` over the frames that limbs alone hold up (:func:`limb_support`): hands,
    knees and feet, not the pelvis or torso, and not one foot by itself."""
    return _balance_summary(limb_support(model, motion.qpos, touch)["margin"], motion.fps)


def format_limbs_balance(rep: dict) -> str:
    if not rep["frames"]:
        return "balance on the limbs: no frame is held up by the limbs alone"
    return (f"balance while the limbs alone hold the body up ({rep['frames']} frames; hands, knees, feet): the "
            f"centre of mass is outside their support for {rep['outside_s']:.2f} s; smallest margin "
            f"{rep['min_margin'] * 100:+.1f} cm (at {rep['min_margin_at_s']:.2f} s)")


def feet_balance(motion: Motion, model: mujoco.MjModel, touch: float = 0.02) -> dict:
    """Static balance of the reference while only the feet touch the floor (hands and body off it).

    Per such frame: the margin [m] of the centre of mass's floor projection inside the convex hull
    of the touching foot geoms (:func:`feet_support`). A small margin where the hands leave the
    floor means the rise needs momentum: a robot that lags the reference tips over the edge of its feet.
    Returns the frame count, the seconds with the centre of mass outside the support, the smallest
    margin and its time [s] (None without such frames).
    """
    return _balance_summary(feet_support(model, motion.qpos, touch)["margin"], motion.fps)


def _balance_summary(margin: np.ndarray, fps: float) -> dict:
    """The frame count, seconds outside (margin < 0), smallest margin [m] and its time [s] of the frames
    where (T,) ``margin`` is not NaN (None without such frames)."""
    counted = margin[~np.isnan(margin)]
    if not len(counted):
        return {"frames": 0, "outside_s": 0.0, "min_margin": None, "min_margin_at_s": None}
    worst = int(np.nanargmin(margin))
    return {"frames": len(counted), "outside_s": float((counted < 0).sum() / fps),
            "min_margin": float(margin[worst]), "min_margin_at_s": worst / fps}


def format_balance(rep: dict) -> str:
    if not rep["frames"]:
        return "balance: no frame touches the floor with the feet alone"
    return (f"balance while only the feet touch ({rep['frames']} frames): the centre of mass is outside the feet's "
            f"support for {rep['outside_s']:.2f} s; smallest margin {rep['min_margin'] * 100:+.1f} cm "
            f"(at {rep['min_margin_at_s']:.2f} s; < 0: outside)")


def self_penetration(model: mujoco.MjModel, qpos: np.ndarray) -> tuple[float, int, str]:
    """Deepest robot-robot contact penetration [m] (>= 0) over the frames, its frame and geom pair."""
    d = mujoco.MjData(model)
    worst, frame, pair = 0.0, 0, ""
    for i, q in enumerate(np.atleast_2d(qpos)):
        d.qpos[:] = q
        mujoco.mj_kinematics(model, d)
        mujoco.mj_collision(model, d)
        for c in d.contact[:d.ncon]:
            if model.geom_bodyid[c.geom[0]] and model.geom_bodyid[c.geom[1]] and -c.dist > worst:
                worst, frame = -float(c.dist), i
                pair = "/".join(mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, int(g)) for g in c.geom)
    return worst, frame, pair


def pd_tracking(motion: Motion, model: mujoco.MjModel | None = None, extra_s: float = 2.0, frame_skip: int = 8,
                report_every: float = 0.5) -> dict:
    """Open-loop PD tracking: start at frame 0, ctrl = reference joints (clipped to ctrlrange).

    The reference frame is chosen by elapsed time (``motion.frame_index``) every ``frame_skip``
    physics steps, for the motion's duration plus ``extra_s`` [s]. Returns pelvis heights [m]
    every ``report_every`` s, the maximum and final pelvis height and the final uprightness
    ((pelvis z axis . world z + 1) / 2, 1 = upright).
    """
    from standup.sim.floor import hard
    from standup.sim.scene import RobotIndex, build_model
    model = build_model(hard()) if model is None else model
    idx = RobotIndex.from_model(model)
    d = mujoco.MjData(model)
    d.qpos[:] = motion.qpos[0]
    d.qvel[:] = 0.0
    mujoco.mj_forward(model, d)
    dt = model.opt.timestep * frame_skip
    n = int(np.ceil((motion.duration + extra_s) / dt))
    every = max(1, int(round(report_every / dt)))
    heights, upright, log = [], [], []
    for k in range(n + 1):
        z = float(d.xpos[idx.pelvis_body][2])
        heights.append(z)
        upright.append(float((d.xmat[idx.pelvis_body][8] + 1) / 2))
        if k % every == 0:
            log.append((round(k * dt, 3), z))
        if k == n:
            break
        d.ctrl[:] = np.clip(motion.joint_pos[motion.frame_index(k * dt)], idx.ctrl_low, idx.ctrl_high)
        mujoco.mj_step(model, d, nstep=frame_skip)
    heights = np.array(heights)
    return {"log": log, "max_pelvis_height": float(heights.max()), "max_at": float(np.argmax(heights) * dt),
            "final_pelvis_height": float(heights[-1]), "final_uprightness": upright[-1],
            "ref_final_pelvis_height": float(motion.root_pos[-1, 2]), "sim_time": n * dt}


def format_pd(res: dict) -> str:
    lines = ["t [s]  pelvis z [m]"] + [f"{t:5.2f}  {z:.3f}" for t, z in res["log"]]
    lines.append(f"max pelvis height {res['max_pelvis_height']:.3f} m at {res['max_at']:.2f} s; final "
                 f"{res['final_pelvis_height']:.3f} m (reference {res['ref_final_pelvis_height']:.3f} m); "
                 f"final uprightness {res['final_uprightness']:.3f}")
    return "\n".join(lines)
