"""Where a rollout leaves its reference: one world's state beside the reference's, at chosen times.

Both joint trajectories of a ``Rollout`` (``qpos`` and ``ref_qpos``) are put through the robot model's forward
kinematics: pelvis position, uprightness, the feet's heights (foot body origins, as ``Rollout.foot_pos``) and
the centre of mass in the floor plane, each for the policy and the reference, and the distance between the two
pelvises in the floor plane. ``tools/trace.py`` prints the table; a failure read off it ("the ankles stay
0.1 m up where the reference plants them") then has a command behind it.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from standup.eval.record import Rollout, uprightness_from_xmat


@dataclass(frozen=True)
class Pose:
    """What the trace reads off one qpos."""

    pelvis: np.ndarray  # (3,) m, world position of the pelvis body
    uprightness: float  # (cos tilt + 1) / 2 of the pelvis
    foot_z: np.ndarray  # (feet,) m, heights of the foot body origins
    com_xy: np.ndarray  # (2,) m, the robot's centre of mass in the floor plane


def pose(m: mujoco.MjModel, d: mujoco.MjData, qpos, pelvis_body: int, foot_bodies) -> Pose:
    """Forward kinematics of ``qpos`` (nq,) on ``m``; the robot's centre of mass is the subtree of ``pelvis_body``."""
    d.qpos[:] = qpos
    mujoco.mj_kinematics(m, d)
    mujoco.mj_comPos(m, d)
    return Pose(pelvis=d.xpos[pelvis_body].copy(),
                uprightness=float(uprightness_from_xmat(d.xmat[pelvis_body])),
                foot_z=d.xpos[list(foot_bodies), 2].copy(),
                com_xy=d.subtree_com[pelvis_body, :2].copy())


def step_indices(t: np.ndarray, every: float, start: float = 0.0, end: float | None = None) -> list[int]:
    """The recorded steps nearest to start, start + every, ... up to end (default: the last step)."""
    if every <= 0:
        raise ValueError(f"trace: every={every:g} s must be > 0")
    end = float(t[-1]) if end is None else float(end)
    if start > end:
        raise ValueError(f"trace: start={start:g} s is after end={end:g} s")
    times = np.arange(start, end + 1e-9, every)
    return sorted({int(np.abs(t - s).argmin()) for s in times})


def trace(r: Rollout, m: mujoco.MjModel, pelvis_body: int, foot_bodies, world: int = 0, every: float = 0.24,
          start: float = 0.0, end: float | None = None) -> list[dict]:
    """One row a chosen step: ``t`` and, for ``pol`` (the policy) and ``ref`` (the reference), ``*_pelvis``,
    ``*_up``, ``*_feet_z``, ``*_com_xy``, and ``pelvis_xy_dist`` between them [m]."""
    if not 0 <= world < r.num_worlds:
        raise IndexError(f"trace: world {world} not in the rollout (it has {r.num_worlds})")
    if r.qpos.shape[-1] != m.nq:
        raise ValueError(f"trace: the rollout's qpos has {r.qpos.shape[-1]} values, the model {m.nq}: not this robot")
    ref = r.ref_qpos[:, world]
    if not np.isfinite(ref).all():
        raise ValueError("trace: the rollout has no reference (ref_qpos is NaN): recorded without a motion")
    d = mujoco.MjData(m)
    rows = []
    for i in step_indices(r.t, every, start, end):
        p = pose(m, d, r.qpos[i, world], pelvis_body, foot_bodies)
        q = pose(m, d, ref[i], pelvis_body, foot_bodies)
        rows.append(dict(t=float(r.t[i]), pol_pelvis=p.pelvis, ref_pelvis=q.pelvis, pol_up=p.uprightness,
                         ref_up=q.uprightness, pol_feet_z=p.foot_z, ref_feet_z=q.foot_z, pol_com_xy=p.com_xy,
                         ref_com_xy=q.com_xy, pelvis_xy_dist=float(np.linalg.norm(p.pelvis[:2] - q.pelvis[:2]))))
    return rows


def _v(x, nd=2) -> str:
    return " ".join(f"{v:+.{nd}f}" for v in np.atleast_1d(x))


def format_table(rows: list[dict]) -> str:
    """A markdown table of ``trace`` rows (policy / reference side by side)."""
    head = ("| t [s] | pelvis x y z [m]: policy / reference | pelvis apart in the floor plane [m] | uprightness | "
            "feet z [m] | centre of mass x y [m] |")
    out = [head, "|---:|---|---:|---|---|---|"]
    for w in rows:
        out.append(f"| {w['t']:.2f} | {_v(w['pol_pelvis'])} / {_v(w['ref_pelvis'])} | {w['pelvis_xy_dist']:.2f} | "
                   f"{w['pol_up']:.2f} / {w['ref_up']:.2f} | {_v(w['pol_feet_z'], 3)} / {_v(w['ref_feet_z'], 3)} | "
                   f"{_v(w['pol_com_xy'])} / {_v(w['ref_com_xy'])} |")
    return "\n".join(out)
