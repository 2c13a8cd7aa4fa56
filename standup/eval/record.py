"""Rollout recording: a plain container of numpy arrays that a policy rollout fills step by step.

Typical loop (``standup.jobs.play.rollout``)::

    rec = Recorder(env.num_envs, env.dt, float(env.stand_qpos[2]), env.robot, floor=env.cfg.floor,
                   num_ref_frames=env.num_frames, motion_duration=env.motion.duration)
    obs = env.reset()
    rec.add_sim(env.sim, ref_qpos=env.ref_qpos, phase=env.phase)          # t = 0, initial state
    for _ in range(env.max_episode_length):
        obs, _, _, extras = env.step(policy(obs))
        rec.add_sim(env.sim, ref_qpos=env.ref_qpos, phase=env.phase, terminated=extras["terminated"])
    rollout = rec.finish(); rollout.save(out_dir)

``terminated`` must be the *failure* flag (non-finite state, pelvis out of range), not the time-out.
Record the state before an auto-reset overwrites it (or disable auto-reset while playing);
metrics ignore every step after a world's first termination.

Units: SI throughout (s, m, m/s, rad, N m); penetration in metres (positive = into the floor).
Arrays are stored as float32 (state) to keep T x N x nq rollouts small. Sizes (nq, nv, nu, feet) are
the model's, read from the arrays recorded.
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields
from pathlib import Path

import mujoco
import numpy as np

from standup.sim.contacts import contact_stats_from_mjdata, contact_stats_from_warp  # noqa: F401 (re-exported)

STEP_FIELDS = (  # name -> per-world trailing shape, in the model's sizes (nq, nv, nu, feet)
    ("qpos", ("nq",)), ("qvel", ("nv",)), ("ref_qpos", ("nq",)), ("ctrl", ("nu",)), ("torque", ("nu",)),
    ("pelvis_height", ()), ("uprightness", ()), ("foot_pos", ("feet", 3)), ("foot_vel", ("feet", 3)),
    ("max_penetration", ()), ("contact_count", ()), ("terminated", ()), ("phase", ()),
)


def _np(x) -> np.ndarray:
    """numpy view of a numpy array / torch tensor (any device) / scalar."""
    if hasattr(x, "detach"):
        x = x.detach().cpu().numpy()
    return np.asarray(x)


def uprightness_from_quat(quat) -> np.ndarray:
    """(z_body . z_world + 1) / 2 in [0, 1] for unit quaternions (w, x, y, z), shape (..., 4)."""
    q = np.asarray(quat, dtype=np.float64)
    zz = 1.0 - 2.0 * (q[..., 1] ** 2 + q[..., 2] ** 2)  # R[2, 2]
    return np.clip((zz + 1.0) / 2.0, 0.0, 1.0)


def uprightness_from_xmat(xmat) -> np.ndarray:
    """Same from rotation matrices (..., 3, 3) or flattened (..., 9): uses R[2, 2] = z_body . z_world."""
    x = np.asarray(xmat, dtype=np.float64)
    zz = x[..., 8] if x.shape[-1] == 9 else x[..., 2, 2]
    return np.clip((zz + 1.0) / 2.0, 0.0, 1.0)


# -- one step's observables -----------------------------------------------------------------------
def actuated_adr(m: mujoco.MjModel) -> tuple[np.ndarray, np.ndarray]:
    """(qpos addresses, dof addresses) of the actuated joints, in actuator order."""
    jnt = m.actuator_trnid[:, 0]
    return m.jnt_qposadr[jnt].copy(), m.jnt_dofadr[jnt].copy()


def frame_from_mjdata(m: mujoco.MjModel, d: mujoco.MjData, idx) -> dict:
    """Everything ``Recorder.add`` needs from one CPU MuJoCo world (leading world axis of size 1).

    ``idx`` is a ``standup.sim.scene.RobotIndex``. Call after mj_step / mj_forward. ``torque`` is the
    actuator torque applied at each actuated joint (``qfrc_actuator``, i.e. after the joints'
    actuatorfrcrange clamp; ``actuator_force`` is the unclamped PD output and can exceed the limits).
    """
    feet = list(idx.foot_bodies)
    vel = np.zeros((len(feet), 6))
    for k, b in enumerate(feet):  # world-frame (rot, lin) at the body origin
        mujoco.mj_objectVelocity(m, d, mujoco.mjtObj.mjOBJ_XBODY, b, vel[k], 0)
    pen, cnt = contact_stats_from_mjdata(m, d, idx.floor_geom)
    return dict(
        qpos=d.qpos[None].copy(), qvel=d.qvel[None].copy(), ctrl=d.ctrl[None].copy(),
        torque=d.qfrc_actuator[actuated_adr(m)[1]][None].copy(),
        pelvis_height=d.xpos[idx.pelvis_body, 2:3].copy(),
        uprightness=uprightness_from_xmat(d.xmat[idx.pelvis_body])[None],
        foot_pos=d.xpos[feet][None].copy(), foot_vel=vel[None, :, 3:].copy(),
        max_penetration=pen, contact_count=cnt,
    )


def frame_from_warp(sim, idx) -> dict:
    """Same as ``frame_from_mjdata`` for every world of a WarpSim (torch tensors, sim device).

    Foot velocity: ``cvel`` is (rot, lin) about the subtree com of the root body, so the velocity
    of the body origin p is lin + w x (p - subtree_com[root]).
    """
    import torch
    import warp as wp

    feet = list(idx.foot_bodies)
    foot_vel = sim.body_lin_vel(feet)
    pen, cnt = contact_stats_from_warp(sim, idx.floor_geom)
    zz = sim.xmat[:, idx.pelvis_body, 2, 2]
    return dict(
        qpos=sim.qpos, qvel=sim.qvel, ctrl=sim.ctrl,
        torque=wp.to_torch(sim.data.qfrc_actuator)[:, torch.as_tensor(actuated_adr(sim.mj_model)[1], device=sim.qpos.device)],
        pelvis_height=sim.xpos[:, idx.pelvis_body, 2], uprightness=((zz + 1.0) / 2.0).clamp(0.0, 1.0),
        foot_pos=sim.xpos[:, feet], foot_vel=foot_vel, max_penetration=pen, contact_count=cnt,
    )


# -- container ------------------------------------------------------------------------------------
@dataclass
class Rollout:
    """T recorded policy steps of N worlds. Per-step arrays have shape (T, N, ...)."""

    t: np.ndarray  # (T,) s since episode start
    qpos: np.ndarray  # (T, N, nq)
    qvel: np.ndarray  # (T, N, nv)
    ref_qpos: np.ndarray  # (T, N, nq) reference at the same step (NaN if not given)
    ctrl: np.ndarray  # (T, N, nu) commanded joint positions [rad]
    torque: np.ndarray  # (T, N, nu) applied actuator torque at the joints (qfrc_actuator) [N m]
    pelvis_height: np.ndarray  # (T, N) m
    uprightness: np.ndarray  # (T, N) in [0, 1]
    foot_pos: np.ndarray  # (T, N, feet, 3) m, foot body origins (env.robot.foot_bodies; the G1: ankle-roll links)
    foot_vel: np.ndarray  # (T, N, feet, 3) m/s, world linear velocity of the same
    max_penetration: np.ndarray  # (T, N) m, largest floor-contact penetration
    contact_count: np.ndarray  # (T, N) active floor contacts
    terminated: np.ndarray  # (T, N) bool, failure termination at that step
    phase: np.ndarray  # (T, N) motion phase in [0, 1] (NaN if not given)
    dt: float = 1 / 60  # s per recorded step
    stand_height: float = float("nan")  # m, h_stand: root height of the robot's stand keyframe (the G1: 0.782)
    num_ref_frames: int = 0
    motion_duration: float = float("nan")  # s, reference motion only
    stand_interval: float = 2.0  # s of standing appended to the motion (paper)
    floor_name: str = ""
    floor_solref: np.ndarray = field(default_factory=lambda: np.full(2, np.nan))
    floor_solimp: np.ndarray = field(default_factory=lambda: np.full(5, np.nan))
    joint_names: np.ndarray = field(default_factory=lambda: np.array([], dtype=str))  # (nu,)
    torque_limit: np.ndarray | None = None  # (nu,) N m (None: NaN)
    qpos_adr: np.ndarray | None = None  # actuated joints in qpos (None: the last nu, after a free root)
    dof_adr: np.ndarray | None = None  # ... and in qvel (None: the last nu)
    label: str = ""

    def __post_init__(self):
        nu = np.shape(self.ctrl)[-1]
        if self.torque_limit is None:
            self.torque_limit = np.full(nu, np.nan)
        if self.qpos_adr is None:
            nq = np.shape(self.qpos)[-1]
            self.qpos_adr = np.arange(nq - nu, nq)
        if self.dof_adr is None:
            nv = np.shape(self.qvel)[-1]
            self.dof_adr = np.arange(nv - nu, nv)

    @property
    def num_steps(self) -> int:
        return int(self.t.shape[0])

    @property
    def num_worlds(self) -> int:
        return int(self.pelvis_height.shape[1])

    def world(self, w: int) -> "Rollout":
        """The rollout of world ``w`` alone (N = 1)."""
        kw = {}
        for f in fields(self):
            v = getattr(self, f.name)
            kw[f.name] = v[:, w : w + 1] if f.name in dict(STEP_FIELDS) else v
        return Rollout(**kw)

    def save(self, directory) -> Path:
        """Write ``<directory>/rollout.npz`` (created if missing); returns its path."""
        path = Path(directory) / "rollout.npz"
        path.parent.mkdir(parents=True, exist_ok=True)
        np.savez_compressed(path, **{f.name: np.asarray(getattr(self, f.name)) for f in fields(self)})
        return path

    @staticmethod
    def load(path) -> "Rollout":
        """Read a ``rollout.npz`` (or the directory holding one)."""
        path = Path(path)
        if path.is_dir():
            path = path / "rollout.npz"
        with np.load(path, allow_pickle=False) as z:
            kw = {}
            for f in fields(Rollout):
                if f.name not in z:
                    continue
                v = z[f.name]
                if v.ndim == 0:
                    v = v.item()
                kw[f.name] = v
        return Rollout(**kw)


class Recorder:
    """Accumulates per-step arrays; ``finish()`` stacks them into a ``Rollout``.

    ``robot_index`` (``standup.sim.scene.RobotIndex``) supplies joint names, torque limits and
    body ids; ``floor`` is a ``FloorCfg`` (or None); ``dt`` is the policy step [s].
    """

    def __init__(self, num_worlds: int, dt: float, stand_height: float, robot_index=None, floor=None,
                 num_ref_frames: int = 0, motion_duration: float = float("nan"), stand_interval: float = 2.0,
                 label: str = "", qpos_adr=None, dof_adr=None):
        self.num_worlds, self.dt, self.idx = int(num_worlds), float(dt), robot_index
        self.meta = dict(dt=float(dt), stand_height=float(stand_height), num_ref_frames=int(num_ref_frames),
                         motion_duration=float(motion_duration), stand_interval=float(stand_interval), label=label)
        if floor is not None:
            self.meta.update(floor_name=floor.name, floor_solref=np.asarray(floor.solref, float),
                             floor_solimp=np.asarray(floor.solimp, float))
        if robot_index is not None:
            self.meta.update(joint_names=np.array(robot_index.joint_names), torque_limit=np.asarray(robot_index.torque_limit, float))
        if qpos_adr is not None:
            self.meta.update(qpos_adr=np.asarray(qpos_adr), dof_adr=np.asarray(dof_adr))
        self._steps: dict[str, list] = {name: [] for name, _ in STEP_FIELDS}
        self._t: list[float] = []

    def __len__(self) -> int:
        return len(self._t)

    def add(self, t: float | None = None, **arrays):
        """Record one step. Required: qpos, qvel, ctrl, torque, foot_pos, foot_vel, max_penetration,
        contact_count. Optional: ref_qpos, phase (NaN if absent), terminated (False), pelvis_height and
        uprightness (derived from the root of qpos if absent), t (default: len(self) * dt).
        """
        unknown = set(arrays) - set(self._steps)
        if unknown:
            raise KeyError(f"unknown rollout fields {sorted(unknown)}; known: {sorted(self._steps)}")
        a = {k: _np(v) for k, v in arrays.items()}
        n = self.num_worlds
        if "pelvis_height" not in a:
            a["pelvis_height"] = a["qpos"][:, 2]
        if "uprightness" not in a:
            a["uprightness"] = uprightness_from_quat(a["qpos"][:, 3:7])
        nq = a["qpos"].shape[-1]
        a.setdefault("ref_qpos", np.full((n, nq), np.nan))
        a.setdefault("phase", np.full(n, np.nan))
        a.setdefault("terminated", np.zeros(n, bool))
        missing = [name for name, _ in STEP_FIELDS if name not in a]
        if missing:
            raise KeyError(f"Recorder.add needs {missing[0]!r}")
        sizes = {"nq": nq, "nv": a["qvel"].shape[-1], "nu": a["ctrl"].shape[-1], "feet": a["foot_pos"].shape[-2]}
        for name, shape in STEP_FIELDS:
            v = np.broadcast_to(a[name], (n, *(sizes.get(d, d) for d in shape)))
            dtype = bool if name == "terminated" else (np.int32 if name == "contact_count" else np.float32)
            self._steps[name].append(np.array(v, dtype=dtype))
        self._t.append(len(self._t) * self.dt if t is None else float(t))

    def add_sim(self, sim, t: float | None = None, **extra):
        """Record the current state of a WarpSim plus ``extra`` (ref_qpos, phase, terminated)."""
        self._set_adr(sim.mj_model)
        self.add(t=t, **frame_from_warp(sim, self.idx), **extra)

    def add_mjdata(self, m, d, t: float | None = None, **extra):
        """Record one plain-MuJoCo world (num_worlds must be 1)."""
        self._set_adr(m)
        self.add(t=d.time if t is None else t, **frame_from_mjdata(m, d, self.idx), **extra)

    def _set_adr(self, m):
        if "qpos_adr" not in self.meta:
            self.meta["qpos_adr"], self.meta["dof_adr"] = actuated_adr(m)

    def finish(self) -> Rollout:
        if not self._t:
            raise RuntimeError("Recorder.finish: no step was added")
        arrays = {name: np.stack(v) for name, v in self._steps.items()}
        return Rollout(t=np.asarray(self._t, float), **arrays, **self.meta)

