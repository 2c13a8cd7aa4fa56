"""Small kinematic helpers shared by the motion loader and the motion synthesiser.

Conventions: quaternions are (w, x, y, z), unit norm; angles in radians; lengths in metres;
qpos is the model's 36-d vector (root xyz, root quat, 29 joints in MJCF order).
Euler angles are *extrinsic* X-Y-Z (rotate about world x, then world y, then world z), i.e.
R = Rz(c) Ry(b) Rx(a) -- scipy's ``from_euler("xyz", ...)`` and MuJoCo's
``mju_euler2Quat(q, e, "XYZ")`` (upper case = extrinsic in MuJoCo; tested).
"""

from __future__ import annotations

import mujoco
import numpy as np

# ---------------------------------------------------------------- quaternions (numpy, batched)


def quat_mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product a*b of (..., 4) quaternions (w, x, y, z)."""
    aw, ax, ay, az = np.moveaxis(np.asarray(a, dtype=np.float64), -1, 0)
    bw, bx, by, bz = np.moveaxis(np.asarray(b, dtype=np.float64), -1, 0)
    return np.stack([
        aw * bw - ax * bx - ay * by - az * bz,
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
    ], axis=-1)


def quat_conj(q: np.ndarray) -> np.ndarray:
    """Conjugate (= inverse for unit quaternions) of (..., 4) quaternions."""
    return np.asarray(q, dtype=np.float64) * np.array([1.0, -1.0, -1.0, -1.0])


def quat_normalize(q: np.ndarray) -> np.ndarray:
    q = np.asarray(q, dtype=np.float64)
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def quat_to_mat(q: np.ndarray) -> np.ndarray:
    """(..., 4) unit quaternions -> (..., 3, 3) rotation matrices."""
    w, x, y, z = np.moveaxis(np.asarray(q, dtype=np.float64), -1, 0)
    return np.stack([
        np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
        np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1),
        np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1),
    ], axis=-2)


def _axis_quat(axis: int, angle: np.ndarray) -> np.ndarray:
    angle = np.asarray(angle, dtype=np.float64)
    q = np.zeros(angle.shape + (4,))
    q[..., 0] = np.cos(angle / 2)
    q[..., 1 + axis] = np.sin(angle / 2)
    return q


def euler_xyz_to_quat(euler: np.ndarray) -> np.ndarray:
    """Extrinsic XYZ Euler angles (..., 3) [rad] -> quaternions (..., 4): q = qz(c) qy(b) qx(a)."""
    e = np.asarray(euler, dtype=np.float64)
    q = quat_mul(_axis_quat(2, e[..., 2]), quat_mul(_axis_quat(1, e[..., 1]), _axis_quat(0, e[..., 0])))
    return q * np.where(q[..., :1] < 0, -1.0, 1.0)  # canonical sign: w >= 0


def quat_to_euler_xyz(q: np.ndarray) -> np.ndarray:
    """Inverse of :func:`euler_xyz_to_quat`: (..., 4) -> (..., 3) [rad], pitch in [-pi/2, pi/2]."""
    r = quat_to_mat(quat_normalize(q))
    a = np.arctan2(r[..., 2, 1], r[..., 2, 2])
    b = -np.arcsin(np.clip(r[..., 2, 0], -1.0, 1.0))
    c = np.arctan2(r[..., 1, 0], r[..., 0, 0])
    return np.stack([a, b, c], axis=-1)


def slerp(q0: np.ndarray, q1: np.ndarray, s: np.ndarray) -> np.ndarray:
    """Spherical interpolation between two unit quaternions for fractions s (N,) -> (N, 4)."""
    q0, q1 = quat_normalize(q0), quat_normalize(q1)
    dot = float(np.dot(q0, q1))
    if dot < 0:
        q1, dot = -q1, -dot
    s = np.asarray(s, dtype=np.float64)[:, None]
    if dot > 0.9995:
        return quat_normalize(q0 + s * (q1 - q0))
    th = np.arccos(dot)
    return (np.sin((1 - s) * th) * q0 + np.sin(s * th) * q1) / np.sin(th)


# ---------------------------------------------------------------- velocities


def finite_difference_qvel(model: mujoco.MjModel, qpos: np.ndarray, fps: float) -> np.ndarray:
    """(T, nq) positions at ``fps`` [Hz] -> (T, nv) velocities, MuJoCo convention.

    Central differences inside, one-sided at both ends. ``mj_differentiatePos`` does the
    tangent-space arithmetic: root linear velocity in the world frame [m/s], root angular
    velocity in the body frame [rad/s], joint velocities [rad/s].
    """
    qpos = np.asarray(qpos, dtype=np.float64)
    t = len(qpos)
    if t < 2:
        raise ValueError(f"need at least 2 frames to differentiate, got {t}")
    qvel = np.zeros((t, model.nv))
    dt = 1.0 / float(fps)
    for i in range(t):
        a, b = max(i - 1, 0), min(i + 1, t - 1)
        mujoco.mj_differentiatePos(model, qvel[i], (b - a) * dt, qpos[a], qpos[b])
    return qvel


# ---------------------------------------------------------------- floor clearance


def geom_lowest_z(model: mujoco.MjModel, data: mujoco.MjData, geoms) -> np.ndarray:
    """Lowest world z [m] of each geom in ``geoms`` for the current ``data`` (after kinematics).

    Sphere: centre - radius. Capsule: the lower end of its axis (local z, half length size[1])
    minus the radius. Box: the lowest corner. Other types are rejected.
    """
    geoms = np.asarray(geoms, dtype=int)
    out = np.empty(len(geoms))
    for k, g in enumerate(geoms):
        c, r, size = data.geom_xpos[g], data.geom_xmat[g].reshape(3, 3), model.geom_size[g]
        gt = model.geom_type[g]
        if gt == mujoco.mjtGeom.mjGEOM_SPHERE:
            out[k] = c[2] - size[0]
        elif gt == mujoco.mjtGeom.mjGEOM_CAPSULE:
            out[k] = c[2] - abs(r[2, 2]) * size[1] - size[0]
        elif gt == mujoco.mjtGeom.mjGEOM_BOX:
            out[k] = c[2] - np.abs(r[2, :]) @ size
        else:
            raise ValueError(f"geom {g} has type {int(gt)}; floor clearance handles sphere, capsule, box only")
    return out


def robot_collision_geoms(model: mujoco.MjModel) -> np.ndarray:
    """Ids of the geoms that can touch the floor: on a body other than the world, contype or conaffinity set."""
    return np.array([g for g in range(model.ngeom)
                     if model.geom_bodyid[g] != 0 and (model.geom_contype[g] or model.geom_conaffinity[g])])


HAND_BODIES = ("wrist", "hand")  # body-name fragments of the G1's hands (its wrist links carry the hand geoms)


def hand_geoms(model: mujoco.MjModel, geoms, side: str = "") -> np.ndarray:
    """Boolean mask over ``geoms``: on a hand body (name holds a HAND_BODIES fragment), and starting with
    ``side`` ("left"/"right"; "" = both)."""
    names = [mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, int(model.geom_bodyid[g])) or "" for g in geoms]
    return np.array([n.startswith(side) and any(h in n for h in HAND_BODIES) for n in names], dtype=bool)


def floor_clearance(model: mujoco.MjModel, qpos: np.ndarray, geoms=None, data: mujoco.MjData | None = None
                    ) -> np.ndarray:
    """(T, nq) qpos -> (T, len(geoms)) lowest z [m] of each collision geom, by ``mj_kinematics``."""
    qpos = np.atleast_2d(np.asarray(qpos, dtype=np.float64))
    geoms = robot_collision_geoms(model) if geoms is None else np.asarray(geoms, dtype=int)
    data = mujoco.MjData(model) if data is None else data
    out = np.empty((len(qpos), len(geoms)))
    for i, q in enumerate(qpos):
        data.qpos[:] = q
        mujoco.mj_kinematics(model, data)
        out[i] = geom_lowest_z(model, data, geoms)
    return out


def body_frames(model: mujoco.MjModel, qpos: np.ndarray, bodies, data: mujoco.MjData | None = None):
    """World positions (T, B, 3) [m] and rotation matrices (T, B, 3, 3) of ``bodies`` along qpos (T, nq)."""
    qpos = np.atleast_2d(np.asarray(qpos, dtype=np.float64))
    bodies = np.asarray(bodies, dtype=int)
    data = mujoco.MjData(model) if data is None else data
    pos = np.empty((len(qpos), len(bodies), 3))
    mat = np.empty((len(qpos), len(bodies), 3, 3))
    for i, q in enumerate(qpos):
        data.qpos[:] = q
        mujoco.mj_kinematics(model, data)
        pos[i] = data.xpos[bodies]
        mat[i] = data.xmat[bodies].reshape(-1, 3, 3)
    return pos, mat
