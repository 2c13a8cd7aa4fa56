"""Build the scene: a robot MJCF (default: the project's G1) plus a floor plane with a chosen contact preset.

The floor geom gets a priority above every robot geom, so that MuJoCo takes *its* solref, solimp
and friction for every robot-floor contact instead of mixing them with the robot geom's (the
authors' scene let the feet, at priority 1, escape the soft floor).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

from standup.paths import G1_XML
from standup.sim.floor import FloorCfg
from standup.sim.robot import RobotCfg
from standup.validate import did_you_mean

FLOOR_GEOM = RobotCfg.floor_geom


def add_floor(spec: mujoco.MjSpec, floor: FloorCfg, condim: int = 3, name: str = FLOOR_GEOM) -> mujoco.MjsGeom:
    """Add the floor plane geom ``name`` (checker material, ``floor``'s contact parameters) to ``spec``.

    Its priority must exceed every geom already in ``spec``, so the floor's solref/solimp/friction
    (and condim) govern every contact with it.
    """
    max_priority = max((g.priority for g in spec.geoms), default=0)
    if floor.priority <= max_priority:
        raise ValueError(
            f"floor priority {floor.priority} must exceed every other geom's priority ({max_priority}), "
            "or the robot geoms' contact parameters would win over the floor's"
        )
    tex = spec.add_texture(name="grid", type=mujoco.mjtTexture.mjTEXTURE_2D, builtin=mujoco.mjtBuiltin.mjBUILTIN_CHECKER,
                           rgb1=[0.45, 0.47, 0.5], rgb2=[0.6, 0.62, 0.65], width=512, height=512)
    mat = spec.add_material(name="floor_mat", texrepeat=[10, 10], reflectance=0.05)
    mat.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = tex.name
    return spec.worldbody.add_geom(
        name=name,
        type=mujoco.mjtGeom.mjGEOM_PLANE,
        size=[0, 0, 0.05],
        material="floor_mat",
        priority=floor.priority,
        condim=condim,
        friction=list(floor.friction),
        solref=list(floor.solref),
        solimp=list(floor.solimp),
        contype=1,
        conaffinity=1,
    )


def make_visual_only(spec: mujoco.MjSpec, names) -> None:
    """Geoms ``names`` of ``spec`` collide with nothing (contype = conaffinity = 0); unknown names are refused."""
    known = [g.name for g in spec.geoms if g.name]
    for n in names:
        g = spec.geom(n)
        if g is None:
            raise KeyError(f"robot.visual_only: no geom named {n!r} in the model."
                           + (did_you_mean(n, known) or f" Named geoms: {known}"))
        g.contype, g.conaffinity = 0, 0


def build_spec(floor: FloorCfg, xml_path: str | Path = G1_XML, floor_name: str = FLOOR_GEOM,
               visual_only=()) -> mujoco.MjSpec:
    spec = mujoco.MjSpec.from_file(str(xml_path))
    make_visual_only(spec, visual_only)
    add_floor(spec, floor, name=floor_name)
    spec.add_texture(name="sky", type=mujoco.mjtTexture.mjTEXTURE_SKYBOX, builtin=mujoco.mjtBuiltin.mjBUILTIN_GRADIENT,
                     rgb1=[0.75, 0.82, 0.9], rgb2=[0.35, 0.4, 0.48], width=256, height=256)  # visual only
    spec.visual.global_.offwidth = 1280
    spec.visual.global_.offheight = 720
    return spec


def build_model(floor: FloorCfg, xml_path: str | Path = G1_XML, floor_name: str = FLOOR_GEOM,
                visual_only=()) -> mujoco.MjModel:
    return build_spec(floor, xml_path, floor_name, visual_only).compile()


def build_robot_model(floor: FloorCfg, robot: RobotCfg) -> mujoco.MjModel:
    """``robot``'s MJCF on a floor named ``robot.floor_geom``, its ``visual_only`` geoms colliding with nothing."""
    return build_model(floor, robot.xml_path(), robot.floor_geom, tuple(robot.visual_only))


@dataclass(frozen=True)
class RobotIndex:
    """Names and ids the MDP terms need, resolved once from the compiled model (names from ``RobotCfg``);
    the sizes of its arrays are the model's."""

    joint_names: tuple[str, ...]  # actuated joints, actuator order
    qpos_adr: np.ndarray  # their qpos addresses, actuator order
    dof_adr: np.ndarray  # their dof (qvel) addresses
    floor_geom: int
    pelvis_body: int
    foot_bodies: tuple[int, ...]
    foot_geoms: tuple[int, ...]
    robot_geoms: tuple[int, ...]
    ctrl_low: np.ndarray
    ctrl_high: np.ndarray
    torque_limit: np.ndarray
    stand_qpos: np.ndarray
    fallen_qpos: np.ndarray

    @staticmethod
    def from_model(m: mujoco.MjModel, cfg: RobotCfg | None = None) -> "RobotIndex":
        cfg = RobotCfg() if cfg is None else cfg

        def ident(kind: mujoco.mjtObj, what: str, n: str) -> int:
            i = mujoco.mj_name2id(m, kind, n)
            if i < 0:
                raise KeyError(f"robot: no {what} named {n!r} in the model (env.robot.{what}...)")
            return i

        name = lambda t, i: mujoco.mj_id2name(m, t, i)  # noqa: E731
        bid = lambda n: ident(mujoco.mjtObj.mjOBJ_BODY, "body", n)  # noqa: E731
        key = lambda n: m.key_qpos[ident(mujoco.mjtObj.mjOBJ_KEY, "keyframe", n)].copy()  # noqa: E731
        joints = tuple(name(mujoco.mjtObj.mjOBJ_JOINT, m.actuator_trnid[a, 0]) for a in range(m.nu))
        jid = m.actuator_trnid[:, 0]
        feet = tuple(bid(b) for b in cfg.foot_bodies)
        foot_geoms = tuple(g for g in range(m.ngeom) if m.geom_bodyid[g] in feet)
        robot_geoms = tuple(g for g in range(m.ngeom) if m.geom_bodyid[g] != 0)
        return RobotIndex(
            joint_names=joints,
            qpos_adr=m.jnt_qposadr[jid].copy(),
            dof_adr=m.jnt_dofadr[jid].copy(),
            floor_geom=ident(mujoco.mjtObj.mjOBJ_GEOM, "geom", cfg.floor_geom),
            pelvis_body=bid(cfg.pelvis_body),
            foot_bodies=feet,
            foot_geoms=foot_geoms,
            robot_geoms=robot_geoms,
            ctrl_low=m.actuator_ctrlrange[:, 0].copy(),
            ctrl_high=m.actuator_ctrlrange[:, 1].copy(),
            torque_limit=m.jnt_actfrcrange[jid, 1].copy(),
            stand_qpos=key(cfg.stand_key),
            fallen_qpos=key(cfg.fallen_key),
        )


def floor_contacts(m: mujoco.MjModel, d: mujoco.MjData, floor_geom: int) -> list[int]:
    """Indices of the active contacts of plain MuJoCo data that involve the floor."""
    return [i for i in range(d.ncon) if floor_geom in (d.contact[i].geom[0], d.contact[i].geom[1])]


def summary(m: mujoco.MjModel) -> str:
    """Human-readable scene summary: sizes, gains, floor contact parameters as compiled."""
    idx = RobotIndex.from_model(m)
    f = idx.floor_geom
    lines = [
        f"nq={m.nq} nv={m.nv} nu={m.nu} nbody={m.nbody} ngeom={m.ngeom} timestep={m.opt.timestep}",
        f"floor: priority={m.geom_priority[f]} solref={m.geom_solref[f].round(4).tolist()} "
        f"solimp={m.geom_solimp[f].round(4).tolist()} friction={m.geom_friction[f].round(4).tolist()}",
        f"max robot geom priority: {m.geom_priority[list(idx.robot_geoms)].max()} (floor wins every floor contact)",
        "actuator                      kp     kd   ctrlrange [rad]     torque limit [Nm]",
    ]
    for a, j in enumerate(idx.joint_names):
        lines.append(
            f"{j:28s} {m.actuator_gainprm[a, 0]:5.0f} {-m.actuator_biasprm[a, 2]:6.1f}   "
            f"[{idx.ctrl_low[a]:+.3f}, {idx.ctrl_high[a]:+.3f}]   {idx.torque_limit[a]:6.1f}"
        )
    return "\n".join(lines)


def column_index(adr) -> slice | np.ndarray:
    """Addresses as a slice when they are contiguous (a view, no gather), else the address array."""
    adr = np.asarray(adr, dtype=np.int64)
    if len(adr) and np.array_equal(adr, np.arange(adr[0], adr[0] + len(adr))):
        return slice(int(adr[0]), int(adr[0]) + len(adr))
    return adr
