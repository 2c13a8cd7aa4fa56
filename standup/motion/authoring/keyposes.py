"""Key poses of a synthesised G1 stand-up: solved root poses, contact groups, leg IK (see synth.py).

Units: lengths [m], angles [rad] inside ([deg] in the YAML). ``Ctx`` wraps the model and the ids;
the heading frame H is x = forward when standing, y = left, z = up (world yaw ``Ctx.heading``).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import mujoco
import numpy as np

from standup.motion.kinematics import (euler_xyz_to_quat, geom_lowest_z, quat_mul, quat_to_mat, robot_collision_geoms,
                                      slerp)

LEGS = ("left", "right")
MIRRORED = ("_roll", "_yaw")  # sym_deg / solve variables: right = -left for these joints
ROOT_VARS = ("root_z", "root_pitch", "root_x")
_PARTS = {  # contact groups by geom name fragments (both sides)
    "pelvis": ("pelvis_collision", "hip_collision"), "back": ("torso_collision", "head_collision"),
    "hands": ("hand_collision",), "arms": ("shoulder_yaw_collision", "elbow_yaw_collision", "wrist_collision",
                                           "hand_collision"),
    "legs": ("thigh_collision", "shin_collision", "linkage_brace_collision", "foot"), "feet": ("foot",),
    "knees": ("shin_collision",),
}
AXES = {"x": 0, "y": 1, "z": 2}


@dataclass
class Ctx:
    """Model, scratch data and the ids the synthesiser needs."""

    m: mujoco.MjModel
    d: mujoco.MjData
    names: tuple[str, ...]
    heading: float  # [rad] the heading frame's world yaw; a key pose's ``heading_deg`` changes it from there on
    geoms: np.ndarray = None
    key_heading: float = None  # [rad] the heading the model's keyframes face (the config's heading_deg)
    cols: dict = field(default_factory=dict)  # group -> columns of geom_lowest_z over self.geoms
    foot_body: dict = field(default_factory=dict)
    leg_qadr: dict = field(default_factory=dict)
    leg_dadr: dict = field(default_factory=dict)
    leg_range: dict = field(default_factory=dict)

    @staticmethod
    def make(model: mujoco.MjModel, heading_deg: float) -> "Ctx":
        from standup.sim.scene import RobotIndex
        idx = RobotIndex.from_model(model)
        c = Ctx(model, mujoco.MjData(model), idx.joint_names, np.radians(heading_deg))
        c.key_heading = c.heading
        c.geoms = robot_collision_geoms(model)
        gname = [mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, int(g)) for g in c.geoms]
        c.cols = {k: [i for i, n in enumerate(gname) if any(f in n for f in v)] for k, v in _PARTS.items()}
        c.cols["nonfoot"] = [i for i in range(len(gname)) if i not in c.cols["feet"]]
        c.cols["trunk"] = sorted(set(c.cols["pelvis"]) | set(c.cols["back"]))
        for side, body in zip(LEGS, idx.foot_bodies):
            jids = [model.actuator_trnid[a, 0] for a, n in enumerate(idx.joint_names)
                    if n.startswith(side + "_") and any(k in n for k in ("hip", "knee", "ankle"))]
            c.foot_body[side] = body
            c.leg_qadr[side], c.leg_dadr[side] = model.jnt_qposadr[jids], model.jnt_dofadr[jids]
            c.leg_range[side] = model.jnt_range[jids].T
        return c

    def key(self, name: str) -> np.ndarray:
        return self.m.key_qpos[mujoco.mj_name2id(self.m, mujoco.mjtObj.mjOBJ_KEY, name)].copy()

    def stand_key(self) -> np.ndarray:
        """The ``stand`` keyframe turned about world z (through the origin) from ``key_heading`` to ``heading``:
        a motion that turns its heading (e.g. rolling onto the front) stands facing its new heading."""
        q = self.key("stand")
        a = self.heading - self.key_heading
        if a == 0.0:
            return q
        c, s = np.cos(a), np.sin(a)
        q[:2] = [c * q[0] - s * q[1], s * q[0] + c * q[1]]
        q[3:7] = quat_mul(np.array([np.cos(a / 2), 0.0, 0.0, np.sin(a / 2)]), q[3:7])
        return q

    def rot_h(self) -> np.ndarray:
        c, s = np.cos(self.heading), np.sin(self.heading)
        return np.array([[c, -s], [s, c]])

    def to_h(self, xy: np.ndarray) -> np.ndarray:
        return self.rot_h().T @ xy

    def from_h(self, xy_h: np.ndarray) -> np.ndarray:
        return self.rot_h() @ xy_h

    def fk(self, qpos: np.ndarray, com: bool = False) -> None:
        self.d.qpos[:] = qpos
        mujoco.mj_kinematics(self.m, self.d)
        if com:
            mujoco.mj_comPos(self.m, self.d)

    def lowest(self, qpos: np.ndarray, group: str | None = None) -> np.ndarray | float:
        """Lowest z [m] of every collision geom, or the minimum over ``group``."""
        self.fk(qpos)
        low = geom_lowest_z(self.m, self.d, self.geoms)
        return low if group is None else float(low[self.cols[group]].min())

    def com_h(self, qpos: np.ndarray) -> np.ndarray:
        self.fk(qpos, com=True)
        return self.to_h(self.d.subtree_com[1][:2])

    def pelvis_centre(self, qpos: np.ndarray) -> np.ndarray:
        g = self.geoms[self.cols["pelvis"][0]]
        return qpos[:3] + quat_to_mat(qpos[3:7]) @ self.m.geom_pos[g]


# ---------------------------------------------------------------- small pure helpers


def smootherstep(u):
    """Quintic 0 -> 1 on u in [0, 1], zero first and second derivatives at both ends."""
    u = np.clip(u, 0.0, 1.0)
    return u * u * u * (10 - 15 * u + 6 * u * u)


def joint_var_index(names, var: str) -> list[tuple[int, float]]:
    """A joint name -> [(index, 1)]; a short name (``hip_pitch``) -> both sides, right mirrored for roll/yaw."""
    pos = {n: i for i, n in enumerate(names)}
    if var in pos:
        return [(pos[var], 1.0)]
    try:
        return [(pos[f"left_{var}_joint"], 1.0), (pos[f"right_{var}_joint"], -1.0 if var.endswith(MIRRORED) else 1.0)]
    except KeyError:
        raise KeyError(f"no joint {var!r} (nor left_/right_{var}_joint)") from None


def set_joint_vars(names, joints: np.ndarray, values_deg: dict) -> np.ndarray:
    """Copy of ``joints`` [rad] with ``{var: deg}`` applied (left-side sign for short names)."""
    q = np.array(joints, dtype=np.float64)
    for var, v in values_deg.items():
        if var not in ROOT_VARS:
            for j, sign in joint_var_index(names, var):
                q[j] = np.radians(sign * float(v))
    return q


def expand_joints(spec: dict, base: np.ndarray, names) -> np.ndarray:
    """Key-pose joints [rad]: ``base`` overridden by ``sym_deg`` (both sides) then ``joints_deg``."""
    return set_joint_vars(names, set_joint_vars(names, base, spec.get("sym_deg") or {}), spec.get("joints_deg") or {})


def gauss_newton(fun, x0, max_step, iters: int = 60, tol: float = 1e-10, eps: float = 1e-6) -> np.ndarray:
    """Minimise |fun(x)|^2: damped Gauss-Newton, forward-difference Jacobian, steps clipped to max_step."""
    x = np.array(x0, dtype=np.float64)
    for _ in range(iters):
        r = fun(x)
        if np.linalg.norm(r) < tol:
            break
        jac = np.stack([(fun(x + eps * e) - r) / eps for e in np.eye(len(x))], axis=1)
        step = np.linalg.solve(jac.T @ jac + 1e-9 * np.eye(len(x)), -jac.T @ r)
        x = x + np.clip(step, -np.asarray(max_step), np.asarray(max_step))
    return x


def var_steps(solve) -> np.ndarray:
    """Largest Gauss-Newton step per variable: 2 cm for lengths, 5 deg for angles."""
    return np.array([0.02 if v in ("root_z", "root_x") else 5.0 for v in solve])


def leg_ik(ctx: Ctx, qpos: np.ndarray, targets: dict, iters: int = 100) -> np.ndarray:
    """Both legs' 6 joints so that each foot body reaches its target (pos [m], 3x3 rot); returns qpos."""
    q = qpos.copy()
    jacp, jacr = np.zeros((3, ctx.m.nv)), np.zeros((3, ctx.m.nv))
    for _ in range(iters):
        ctx.fk(q, com=True)
        err_max = 0.0
        for side in LEGS:
            b, (p_t, r_t) = ctx.foot_body[side], targets[side]
            r = ctx.d.xmat[b].reshape(3, 3)
            err = np.concatenate([p_t - ctx.d.xpos[b], 0.5 * np.cross(r, r_t, axis=0).sum(axis=1)])
            err_max = max(err_max, float(np.abs(err).max()))
            mujoco.mj_jacBody(ctx.m, ctx.d, jacp, jacr, b)
            jac = np.vstack([jacp, jacr])[:, ctx.leg_dadr[side]]
            dq = np.linalg.solve(jac.T @ jac + 1e-6 * np.eye(6), jac.T @ err)
            dq *= min(1.0, 0.2 / max(float(np.abs(dq).max()), 1e-12))  # at most 0.2 rad a joint per step
            qa = ctx.leg_qadr[side]
            q[qa] = np.clip(q[qa] + dq, *ctx.leg_range[side])
        if err_max < 1e-10:
            break
    return q


def foot_poses(ctx: Ctx, qpos: np.ndarray) -> dict:
    ctx.fk(qpos)
    return {s: (ctx.d.xpos[ctx.foot_body[s]].copy(), ctx.d.xmat[ctx.foot_body[s]].reshape(3, 3).copy()) for s in LEGS}


def blend_targets(a: dict, b: dict, s: float) -> dict:
    """Foot targets between ``a`` and ``b`` at fraction s: lerp positions, slerp orientations."""
    out = {}
    for side in LEGS:
        qa, qb = np.zeros(4), np.zeros(4)
        mujoco.mju_mat2Quat(qa, a[side][1].ravel())
        mujoco.mju_mat2Quat(qb, b[side][1].ravel())
        out[side] = ((1 - s) * a[side][0] + s * b[side][0], quat_to_mat(slerp(qa, qb, np.array([s]))[0]))
    return out


# ---------------------------------------------------------------- key poses


@dataclass
class Plan:
    """State carried from key pose to key pose (all world frame, metres)."""

    anchor: np.ndarray | None = None  # xy of the pelvis sphere centre while on the floor
    targets: dict | None = None  # planted foot poses {side: (pos, rot)}
    stand_targets: dict | None = None  # the stand keyframe's foot poses on the planted spot
    stand_root: np.ndarray | None = None  # qpos[:7] of the final stand pose
    com_ahead: float = 0.0  # COM - ankle midpoint along H x in the stand keyframe


def root_pose(ctx: Ctx, rpy_deg, z: float, turns=()) -> np.ndarray:
    """qpos[:7] at the origin's xy with roll/pitch/yaw [deg] in the heading frame, followed by the
    ``turns`` [(axis 'x'|'y'|'z', deg), ...] about heading-frame axes, in order (``root_rot_deg``)."""
    q = euler_xyz_to_quat(np.radians([rpy_deg[0], rpy_deg[1], rpy_deg[2]]))
    for axis, deg in turns:
        e = np.zeros(3)
        e[AXES[axis]] = np.radians(float(deg))
        q = quat_mul(euler_xyz_to_quat(e), q)
    return np.r_[0.0, 0.0, z, quat_mul(euler_xyz_to_quat(np.array([0.0, 0.0, ctx.heading])), q)]


def feet_mid_h(ctx: Ctx, targets: dict) -> np.ndarray:
    return ctx.to_h((targets["left"][0][:2] + targets["right"][0][:2]) / 2)


def plant_feet(ctx: Ctx, plan: Plan, qpos: np.ndarray, spec: dict) -> None:
    """Flat foot targets, pointing along the heading (plus ``toe_out_deg``), stance width of the stand
    keyframe, ankle midpoint ``feet_ahead`` [m] in front of the pelvis sphere of ``qpos``."""
    stand = ctx.stand_key()
    feet = foot_poses(ctx, stand)
    mid_h = feet_mid_h(ctx, feet)
    width = abs(float(ctx.to_h(feet["left"][0][:2] - feet["right"][0][:2])[1]))
    ahead, toe = float(spec["feet_ahead"]), np.radians(float(spec.get("toe_out_deg", 0.0)))
    new_mid_h = ctx.to_h(ctx.pelvis_centre(qpos)[:2]) + np.array([ahead, 0.0])
    plan.targets = {}
    for side, sign in zip(LEGS, (1.0, -1.0)):
        yaw = ctx.heading + sign * toe
        rot = np.array([[np.cos(yaw), -np.sin(yaw), 0], [np.sin(yaw), np.cos(yaw), 0], [0, 0, 1]])
        z = -foot_sole_offset(ctx, side, rot)
        plan.targets[side] = (np.r_[ctx.from_h(new_mid_h + [0.0, sign * width / 2]), z], rot)
    shift = np.r_[ctx.from_h(new_mid_h - mid_h), 0.0]
    plan.stand_targets = {s: (p + shift, r) for s, (p, r) in feet.items()}
    plan.stand_root = np.r_[stand[:3] + shift, stand[3:7]]
    plan.com_ahead = float(ctx.com_h(stand)[0] - mid_h[0])


def foot_sole_offset(ctx: Ctx, side: str, rot: np.ndarray) -> float:
    """Lowest point [m] of a foot's geoms relative to its body origin, for body orientation ``rot``."""
    b = ctx.foot_body[side]
    z = [(rot @ ctx.m.geom_pos[g])[2] - abs((rot @ quat_to_mat(ctx.m.geom_quat[g]))[2, 2]) * ctx.m.geom_size[g, 1]
         - ctx.m.geom_size[g, 0] for g in ctx.geoms if ctx.m.geom_bodyid[g] == b]
    return float(min(z))


def solve_floor_pose(ctx: Ctx, plan: Plan, spec: dict, joints: np.ndarray, z0: float) -> np.ndarray:
    """Solve a pose on the floor; root xy keeps the pelvis sphere on ``plan.anchor``."""
    turns = spec.get("root_rot_deg", [])
    rpy, solve = list(spec.get("root_rpy_deg", [0, 0, 0])), list(spec.get("solve", ["root_z"]))
    groups = spec.get("contacts", ["pelvis"])

    def build(x):
        vals = dict(zip(solve, x))
        q = np.r_[root_pose(ctx, [rpy[0], vals.get("root_pitch", rpy[1]), rpy[2]], vals.get("root_z", z0), turns),
                  set_joint_vars(ctx.names, joints, vals)]
        q[:2] += plan.anchor - ctx.pelvis_centre(q)[:2]
        return q

    def resid(x):
        q = build(x)
        return np.array([ctx.lowest(q, g) for g in groups])

    return build(gauss_newton(resid, initial_vars(ctx, solve, joints, z0, rpy[1], 0.0), var_steps(solve)))


def initial_vars(ctx: Ctx, solve, joints, z0: float, pitch0: float, ahead0: float) -> np.ndarray:
    root = {"root_z": z0, "root_pitch": pitch0, "root_x": ahead0}
    return np.array([root[v] if v in root else np.degrees(joints[joint_var_index(ctx.names, v)[0][0]])
                     * joint_var_index(ctx.names, v)[0][1] for v in solve])


def solve_planted_pose(ctx: Ctx, plan: Plan, spec: dict, joints: np.ndarray, z0: float, seed: np.ndarray
                       ) -> np.ndarray:
    """A pose on the planted feet: legs by IK; root_z / root_pitch / root_x / joints solved for contacts, balance."""
    turns = spec.get("root_rot_deg", [])
    rpy, solve = list(spec.get("root_rpy_deg", [0, 0, 0])), list(spec.get("solve", []))
    ahead0 = float(spec.get("root_ahead_of_feet", 0.0))
    groups = [g for g in spec.get("contacts", []) if g != "feet"]
    mid_h = feet_mid_h(ctx, plan.targets)
    work = seed.copy()

    def build(x):
        vals = dict(zip(solve, x))
        q = np.r_[root_pose(ctx, [rpy[0], vals.get("root_pitch", rpy[1]), rpy[2]], vals.get("root_z", z0), turns),
                  set_joint_vars(ctx.names, joints, vals)]
        q[:2] = ctx.from_h(np.array([mid_h[0] + vals.get("root_x", ahead0), mid_h[1]]))
        if spec.get("keep_pelvis"):  # the pelvis sphere stays where it sat (it rolls)
            q[:2] += plan.anchor - ctx.pelvis_centre(q)[:2]
        for side in LEGS:  # warm start the legs from the last solution
            q[ctx.leg_qadr[side]] = work[ctx.leg_qadr[side]]
        work[:] = leg_ik(ctx, q, plan.targets)
        return work.copy()

    def resid(x):
        q = build(x)
        r = [ctx.lowest(q, g) for g in groups]
        if spec.get("balance"):
            r.append(ctx.com_h(q)[0] - mid_h[0] - plan.com_ahead)
        return np.array(r)

    x = gauss_newton(resid, initial_vars(ctx, solve, joints, z0, rpy[1], ahead0), var_steps(solve)) if solve else []
    return build(np.asarray(x))


def check_keypose(ctx: Ctx, plan: Plan, name: str, q: np.ndarray, tol: float = 1e-3) -> None:
    """Raise if a key pose puts a geom below the floor or misses the planted feet (IK at a joint limit)."""
    low = ctx.lowest(q)
    if low.min() < -tol:
        g = int(ctx.geoms[int(np.argmin(low))])
        raise ValueError(f"key pose {name!r}: {mujoco.mj_id2name(ctx.m, mujoco.mjtObj.mjOBJ_GEOM, g)} is "
                         f"{-low.min() * 1000:.0f} mm below the floor; change its joints or add it to contacts")
    if plan.targets is None:
        return
    got = foot_poses(ctx, q)
    err = max(float(np.abs(got[s][0] - plan.targets[s][0]).max()) for s in LEGS)
    rot = max(float(np.abs(got[s][1] - plan.targets[s][1]).max()) for s in LEGS)
    if err > tol or rot > 0.02:
        raise ValueError(f"key pose {name!r}: the feet miss their planted targets by {err * 1000:.0f} mm / "
                         f"{np.degrees(rot):.1f} deg (leg joints at their limits); change its root pose or the feet")


def solve_keyposes(ctx: Ctx, cfg: dict) -> tuple[list[tuple[dict, np.ndarray, bool]], Plan]:
    """[(spec, qpos, planted)] for every key pose of ``cfg``, in order, and the final plan."""
    plan, out, prev = Plan(), [], None
    for spec in cfg["key_poses"]:
        if prev is None:
            if spec.get("keyframe") != "fallen":
                raise ValueError("the first key pose must be 'keyframe: fallen'")
            q = ctx.key("fallen")
            plan.anchor = ctx.pelvis_centre(q)[:2]
            out.append((spec, q, False))
            prev = q
            continue
        if "heading_deg" in spec:  # the heading frame turns from this key pose on (e.g. after rolling over)
            if plan.targets is not None:
                raise ValueError(f"key pose {spec['name']!r}: heading_deg cannot change once the feet are planted")
            ctx.heading = np.radians(float(spec["heading_deg"]))
        if spec.get("keyframe") == "stand":
            if plan.targets is None:
                raise ValueError("keyframe 'stand' needs an earlier key pose with plant_feet")
            q = np.r_[plan.stand_root, ctx.key("stand")[7:]]
        else:
            joints = expand_joints(spec, prev[7:], ctx.names)
            z0 = float(spec.get("root_z", prev[2]))
            if plan.targets is None:
                q = solve_floor_pose(ctx, plan, spec, joints, z0)
                if "plant_feet" in spec:
                    plant_feet(ctx, plan, q, spec["plant_feet"])
                    q = leg_ik(ctx, q, plan.targets)
            else:
                q = solve_planted_pose(ctx, plan, spec, joints, z0, prev)
            if spec.get("hands") is not None:
                q = hold_hands(ctx, spec, q, prev)
            check_keypose(ctx, plan, spec["name"], q)
        out.append((spec, q, plan.targets is not None))
        prev = q
    return out, plan


def hold_hands(ctx: Ctx, spec: dict, q: np.ndarray, prev: np.ndarray) -> np.ndarray:
    """A key pose's ``hands`` option (``standup.motion.authoring.hands``): with ``hold`` its arms are solved so
    that the hands are on the previous key pose's spots (a ValueError if they cannot reach them)."""
    from standup.motion.authoring import hands  # it builds on this module
    mode = spec["hands"]
    if mode not in hands.MODES:
        raise ValueError(f"key pose {spec['name']!r}: hands: {mode!r}, expected one of {', '.join(hands.MODES)}")
    if mode != "hold":
        return q
    spots = hands.spots(ctx, prev)
    q, err = min((hands.place_hands(ctx, q, spots, start=s, damping=1e-4) for s in hands.starts(ctx, q, prev)),
                 key=lambda r: r[1])
    if err > 1e-3:
        raise ValueError(f"key pose {spec['name']!r}: hands: hold leaves a hand {err * 1000:.0f} mm off the previous "
                         "key pose's spot; bring the body closer to it (root pitch, hip pitch)")
    return q
