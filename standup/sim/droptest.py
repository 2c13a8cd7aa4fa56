"""Floor drop test (the paper's supplementary video): how deep do bodies sink into a floor preset?

(a) Sphere (radius 0.1 m, 10 kg) dropped with its bottom 0.3 m above the floor, in a scene built
    with ``standup.sim.scene.add_floor`` (same floor geom, parameters and priority as the robot
    scene). Sphere and floor use condim 1 (frictionless point contact), for which MuJoCo's resting
    penetration has the closed form ``standup.sim.floor.resting_penetration`` (reported beside it).
(b) The robot: ``stand`` keyframe raised by a few cm, PD holding the keyframe joint angles. A
    standing G1 with a fixed PD pose tips over within ~1.2 s, so by default the root is *pinned*:
    the freejoint is replaced by one vertical slide joint (no friction, armature or damping), so
    horizontal position and orientation are held kinematically while the pelvis stays free to sink:
    the feet carry the robot's whole weight. Or the ``fallen`` keyframe, free root.

Simulated with plain CPU MuJoCo (optionally MuJoCo Warp for the sphere). Penetration = max over
active floor contacts of max(0, -dist), metres; resting = mean over the last ``rest_window`` s.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import mujoco
import numpy as np

from standup.paths import G1_XML
from standup.sim import floor as floor_mod
from standup.sim.floor import FloorCfg
from standup.sim.scene import FLOOR_GEOM, add_floor, build_spec


@dataclass
class SphereCfg:
    radius: float = 0.1  # m
    mass: float = 10.0  # kg
    drop_height: float = 0.3  # m, initial gap between the sphere's bottom and the floor


@dataclass
class DropResult:
    """Time series and summary of one drop. Lengths in metres, time in seconds."""

    name: str  # "sphere" | "robot stand" | "robot fallen"
    floor: FloorCfg
    t: np.ndarray
    penetration: np.ndarray  # (T,) max floor penetration
    contact_count: np.ndarray  # (T,) active floor contacts
    rest_window: float = 0.5
    analytic: float = float("nan")  # closed-form resting penetration (sphere, condim 1)
    foot_penetration: np.ndarray | None = None  # (T,) max over foot-floor contacts (robot)
    params_checked: int = 0  # foot-floor contacts whose solref/solimp were compared with the floor's
    params_mismatch: int = 0
    support_force: float = float("nan")  # N, mean vertical floor force over the rest window
    weight: float = float("nan")  # N, m g of the dropped body/robot
    extra: dict = field(default_factory=dict)

    def _rest(self, x) -> float:
        return float(np.mean(x[self.t >= self.t[-1] - self.rest_window + 1e-9]))

    @property
    def max_penetration(self) -> float:
        return float(np.max(self.penetration))

    @property
    def resting_penetration(self) -> float:
        return self._rest(self.penetration)

    @property
    def resting_foot_penetration(self) -> float:
        return float("nan") if self.foot_penetration is None else self._rest(self.foot_penetration)

    @property
    def params_match(self) -> bool:
        return self.params_checked > 0 and self.params_mismatch == 0


def floor_from(name: str | None = None, solref=None, solimp=None) -> FloorCfg:
    """A preset by name (default hard), optionally with a custom solref / solimp (then named "custom")."""
    base = floor_mod.preset(name) if name else floor_mod.hard()
    if solref is None and solimp is None:
        return base
    return FloorCfg(name="custom", solref=list(solref or base.solref), solimp=list(solimp or base.solimp),
                    friction=base.friction, priority=base.priority)


# -- scenes ---------------------------------------------------------------------------------------
def _copy_robot_options(spec: mujoco.MjSpec):
    """Same timestep / integrator / solver iterations as the robot scene."""
    robot = mujoco.MjSpec.from_file(str(G1_XML))
    for k in ("timestep", "integrator", "iterations", "ls_iterations", "cone", "solver"):
        setattr(spec.option, k, getattr(robot.option, k))


def sphere_model(floor: FloorCfg, sphere: SphereCfg = SphereCfg(), condim: int = 1) -> mujoco.MjModel:
    """Floor (``add_floor``, condim ``condim``) + a free sphere whose bottom starts ``drop_height`` up."""
    spec = mujoco.MjSpec()
    _copy_robot_options(spec)
    add_floor(spec, floor, condim=condim)
    body = spec.worldbody.add_body(name="sphere", pos=[0, 0, sphere.radius + sphere.drop_height])
    body.add_freejoint(name="sphere_root")
    body.add_geom(name="sphere", type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[sphere.radius, 0, 0], mass=sphere.mass,
                  condim=condim, rgba=[0.85, 0.35, 0.2, 1])
    return spec.compile()


def pinned_robot_model(floor: FloorCfg, key: str = "stand") -> tuple[mujoco.MjModel, np.ndarray]:
    """Robot scene with the root freejoint replaced by a vertical slide joint at the keyframe's
    root pose. Returns the model and the keyframe's 29 joint angles (qpos = [z offset, joints])."""
    spec = build_spec(floor)
    q = np.array(spec.key(key).qpos)
    for k in list(spec.keys):  # keyframes no longer match nq
        spec.delete(k)
    spec.delete(next(j for j in spec.joints if j.type == mujoco.mjtJoint.mjJNT_FREE))
    pelvis = spec.body("pelvis")
    pelvis.pos, pelvis.quat = q[:3], q[3:7]
    rot = np.zeros(9)
    mujoco.mju_quat2Mat(rot, q[3:7])
    # joint axes are in body coordinates: world z seen from the (tilted) pelvis
    pelvis.add_joint(name="root_z", type=mujoco.mjtJoint.mjJNT_SLIDE, axis=rot.reshape(3, 3)[2],
                     armature=0.0, frictionloss=0.0, damping=0.0, stiffness=0.0)
    return spec.compile(), q[7:]


# -- per-step measurements -----------------------------------------------------------------------
def _floor_contacts(d, floor_geom: int) -> list[int]:
    return [i for i in range(d.ncon) if floor_geom in d.contact[i].geom]


def _vertical_force(m, d, contacts) -> float:
    f = np.zeros(6)
    total = 0.0
    for i in contacts:
        mujoco.mj_contactForce(m, d, i, f)  # in the contact frame, whose rows are (normal, t1, t2)
        total += float(d.contact[i].frame.reshape(3, 3)[:, 2] @ f[:3])
    return total


def _simulate(m, d, floor_geom: int, duration: float, foot_geoms=(), floor: FloorCfg | None = None):
    """Step ``duration`` s; per step: max penetration, count, foot penetration, vertical force."""
    n = int(round(duration / m.opt.timestep))
    t, pen, cnt, foot, fz = (np.zeros(n) for _ in range(5))
    checked = mismatch = 0
    feet = set(foot_geoms)
    for k in range(n):
        mujoco.mj_step(m, d)
        cs = _floor_contacts(d, floor_geom)
        dists = [max(0.0, -d.contact[i].dist) for i in cs]
        fc = [i for i in cs if feet & set(d.contact[i].geom)]
        t[k], cnt[k] = d.time, len(cs)
        pen[k] = max(dists, default=0.0)
        foot[k] = max((max(0.0, -d.contact[i].dist) for i in fc), default=0.0)
        fz[k] = _vertical_force(m, d, cs)
        if floor is not None:
            for i in fc:
                checked += 1
                c = d.contact[i]
                if not (np.allclose(c.solref, floor.solref) and np.allclose(c.solimp, floor.solimp)):
                    mismatch += 1
    return t, pen, cnt, foot, fz, checked, mismatch


def drop_sphere(floor: FloorCfg, sphere: SphereCfg = SphereCfg(), duration: float = 3.0, rest_window: float = 0.5,
                backend: str = "mujoco", device: str | None = "cpu") -> DropResult:
    """Drop the sphere onto ``floor``; ``backend`` "mujoco" (CPU) or "warp" (MuJoCo Warp, 1 world)."""
    m = sphere_model(floor, sphere)
    fg = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, FLOOR_GEOM)
    if backend == "warp":
        t, pen, cnt, fz = _simulate_warp(m, fg, duration, device)
    else:
        d = mujoco.MjData(m)
        t, pen, cnt, _, fz, _, _ = _simulate(m, d, fg, duration)
    res = DropResult(f"sphere ({backend})" if backend != "mujoco" else "sphere", floor, t, pen, cnt, rest_window,
                     analytic=floor_mod.resting_penetration(floor.solref, floor.solimp, -m.opt.gravity[2]),
                     weight=sphere.mass * -m.opt.gravity[2])
    res.support_force = res._rest(fz)
    return res


def _simulate_warp(m, floor_geom: int, duration: float, device):
    from standup.sim.contacts import contact_stats_from_warp
    from standup.sim.warp_sim import WarpSim

    sim = WarpSim(m, 1, device=device, nconmax=8, njmax=32)
    n = int(round(duration / m.opt.timestep))
    t, pen, cnt = np.zeros(n), np.zeros(n), np.zeros(n)
    for k in range(n):
        sim.step()
        p, c = contact_stats_from_warp(sim, floor_geom)
        t[k], pen[k], cnt[k] = (k + 1) * m.opt.timestep, float(p[0]), float(c[0])
    sim.check_overflow()
    return t, pen, cnt, np.full(n, np.nan)


def drop_robot(floor: FloorCfg, key: str = "stand", drop: float = 0.03, duration: float = 1.5,
               rest_window: float = 0.5, pin_root: bool | None = None) -> DropResult:
    """Drop the robot in keyframe ``key``, raised by ``drop`` [m], PD holding the keyframe joints.

    ``pin_root`` (default: True for "stand"): vertical-slide root, see module docstring. Also
    checks that every foot-floor contact carries the floor's solref/solimp.
    """
    pin_root = (key == "stand") if pin_root is None else pin_root
    if pin_root:
        m, joints = pinned_robot_model(floor, key)
        d = mujoco.MjData(m)
        d.qpos[0], d.qpos[1:] = drop, joints
    else:
        m = build_spec(floor).compile()
        d = mujoco.MjData(m)
        mujoco.mj_resetDataKeyframe(m, d, mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_KEY, key))
        d.qpos[2] += drop
        joints = d.qpos[7:].copy()
    d.ctrl[:] = joints
    fg = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, FLOOR_GEOM)
    feet = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, b) for b in ("left_ankle_roll_link", "right_ankle_roll_link")]
    foot_geoms = [g for g in range(m.ngeom) if m.geom_bodyid[g] in feet]
    t, pen, cnt, foot, fz, checked, mismatch = _simulate(m, d, fg, duration, foot_geoms, floor)
    res = DropResult(f"robot {key}" + (" (pinned)" if pin_root else ""), floor, t, pen, cnt, rest_window,
                     foot_penetration=foot, params_checked=checked, params_mismatch=mismatch,
                     weight=float(m.body_subtreemass[1] * -m.opt.gravity[2]))
    res.support_force = res._rest(fz)
    res.extra["final_contacts"] = int(cnt[-1])
    return res


# -- reporting -----------------------------------------------------------------------------------
def _fmt_floor(f: FloorCfg) -> str:
    return f"{f.name} (solref {list(f.solref)}, solimp {[round(x, 4) for x in f.solimp[:3]]})"


def sphere_table(results: list[DropResult]) -> str:
    """Markdown: one row per floor for sphere drops (mm)."""
    rows = ["| floor | max penetration [mm] | resting [mm] | analytic resting [mm] | rel. error | support / weight |",
            "|---|---:|---:|---:|---:|---:|"]
    for r in results:
        rel = r.resting_penetration / r.analytic - 1 if r.analytic > 0 else float("nan")
        rows.append(f"| {_fmt_floor(r.floor)} | {r.max_penetration * 1e3:.2f} | {r.resting_penetration * 1e3:.3f} | "
                    f"{r.analytic * 1e3:.3f} | {rel:+.2%} | {r.support_force / r.weight:.3f} |")
    return "\n".join(rows)


def robot_table(results: list[DropResult]) -> str:
    """Markdown: one row per robot drop (mm), with the floor-parameter check of the foot contacts."""
    rows = ["| test | floor | max penetration [mm] | resting penetration [mm] | resting foot penetration [mm] "
            "| floor contacts (end) | support / weight | foot contacts with floor solref/solimp |",
            "|---|---|---:|---:|---:|---:|---:|---|"]
    for r in results:
        check = f"{r.params_checked - r.params_mismatch}/{r.params_checked}" + (" ✓" if r.params_match else " ✗")
        rows.append(f"| {r.name} | {r.floor.name} | {r.max_penetration * 1e3:.2f} | {r.resting_penetration * 1e3:.3f} "
                    f"| {r.resting_foot_penetration * 1e3:.3f} "
                    f"| {r.extra.get('final_contacts', '')} | {r.support_force / r.weight:.3f} | {check} |")
    return "\n".join(rows)


def plot_droptest(results: list[DropResult], path) -> Path:
    """Max floor penetration [mm] vs time [s]: one panel per test kind, one line per floor (log scale)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    kinds = list(dict.fromkeys(r.name for r in results))
    fig, axes = plt.subplots(1, len(kinds), figsize=(6 * len(kinds), 4), squeeze=False)
    for ax, kind in zip(axes[0], kinds):
        for r in (x for x in results if x.name == kind):
            mm = np.where(r.penetration > 0, r.penetration * 1e3, np.nan)  # log axis: no contact -> gap
            line, = ax.plot(r.t, mm, lw=1.5, label=f"{r.floor.name}: max {r.max_penetration * 1e3:.1f} mm, "
                            f"rest {r.resting_penetration * 1e3:.2f} mm")
            if np.isfinite(r.analytic):
                ax.axhline(r.analytic * 1e3, color=line.get_color(), ls="--", lw=0.8,
                           label=f"{r.floor.name} analytic rest {r.analytic * 1e3:.2f} mm")
        ax.set_yscale("log")
        ax.set_xlabel("time [s]")
        ax.set_ylabel("max floor-contact penetration [mm]")
        ax.set_title(f"Drop test: {kind}")
        ax.grid(alpha=0.3, which="both")
        ax.legend(fontsize=8)
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def run_droptest(floors: list[FloorCfg], robot: bool = True, backend: str = "mujoco") -> tuple[list, list]:
    """Sphere drops (and standing-robot drops) for every floor: (sphere results, robot results)."""
    spheres = [drop_sphere(f, backend=backend) for f in floors]
    robots = [drop_robot(f) for f in floors] if robot else []
    return spheres, robots
