"""Offscreen rendering of the collision geometry (geom group 3): mp4 videos and snapshot strips.

OpenGL backend. MuJoCo picks its GL backend from the environment variable ``MUJOCO_GL`` when
``mujoco`` is first imported, and PyOpenGL fixes its platform (``PYOPENGL_PLATFORM``) when it is
first imported; neither can change once a GL context exists. ``ensure_gl()`` (called by every
render function) therefore:

* uses ``MUJOCO_GL`` as given if it is set (``egl`` on GPU machines; ``osmesa`` for software);
* otherwise probes ``egl`` then ``osmesa`` in a subprocess (about 1 s, once per process), sets
  ``MUJOCO_GL`` / ``PYOPENGL_PLATFORM`` to the first that works and re-selects mujoco's GL context
  class, which works as long as no GL context was created and PyOpenGL was not imported yet.
  To be safe, set ``MUJOCO_GL`` in the shell (or at the top of the script, before ``import mujoco``).

Beware: an explicit ``MUJOCO_GL=osmesa`` without libOSMesa makes ``import mujoco`` itself fail
(AttributeError inside PyOpenGL), before this module can help; the auto-probe never sets a backend
that did not work.

EGL also works on CPU-only Linux through Mesa's software EGL (Debian ``libegl-mesa0`` +
``libgl1-mesa-dri``); OSMesa needs Debian ``libosmesa6``. When no backend works the render
functions raise ``RenderUnavailable``, which callers catch to skip videos and keep metrics/plots.
"""

from __future__ import annotations

import importlib
import math
import os
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np

BACKENDS = ("egl", "osmesa")
INSTALL_HINT = ("set MUJOCO_GL=egl (GPU, or Mesa software EGL: apt-get install libegl1 libegl-mesa0 libgl1-mesa-dri) "
                "or MUJOCO_GL=osmesa (apt-get install libosmesa6), before mujoco creates a GL context")
_PROBE = ("import mujoco; c = mujoco.GLContext(16, 16); c.make_current(); c.free()")
_backend: str | None = None


class RenderUnavailable(RuntimeError):
    """No OpenGL backend could render offscreen (message names MUJOCO_GL and the packages)."""


def _probe(backend: str, timeout: float = 60.0) -> str | None:
    """None if ``backend`` can create a GL context in a fresh interpreter, else the error text."""
    env = dict(os.environ, MUJOCO_GL=backend, PYOPENGL_PLATFORM=backend)
    try:
        p = subprocess.run([sys.executable, "-c", _PROBE], env=env, capture_output=True, text=True, timeout=timeout)
    except (OSError, subprocess.TimeoutExpired) as e:
        return str(e)
    return None if p.returncode == 0 else (p.stderr.strip().splitlines() or ["exit %d" % p.returncode])[-1]


def ensure_gl() -> str:
    """Choose (once per process) and return the GL backend; raise ``RenderUnavailable`` if none works."""
    global _backend
    if _backend is not None:
        return _backend
    backend = os.environ.get("MUJOCO_GL", "").strip().lower()
    if not backend:
        errors = {}
        for b in BACKENDS:
            err = _probe(b)
            if err is None:
                backend = b
                break
            errors[b] = err
        if not backend:
            raise RenderUnavailable(
                "no offscreen OpenGL backend works (" + "; ".join(f"MUJOCO_GL={b}: {e}" for b, e in errors.items())
                + f"). To render: {INSTALL_HINT}.")
        os.environ["MUJOCO_GL"] = backend
        if "OpenGL" not in sys.modules:
            os.environ["PYOPENGL_PLATFORM"] = backend
    gl = importlib.import_module("mujoco.rendering.classic.gl_context")
    if getattr(gl, "_MUJOCO_GL", backend) != backend:  # mujoco was imported before MUJOCO_GL was set
        importlib.reload(gl)
    _backend = backend
    return backend


def make_renderer(m, width: int, height: int):
    """A ``mujoco.Renderer`` of width x height pixels, or ``RenderUnavailable``."""
    if width > m.vis.global_.offwidth or height > m.vis.global_.offheight:
        raise ValueError(f"{width}x{height} exceeds the model's offscreen buffer "
                         f"{m.vis.global_.offwidth}x{m.vis.global_.offheight} (visual/global offwidth/offheight)")
    backend = ensure_gl()
    import mujoco

    try:
        return mujoco.Renderer(m, height=height, width=width)
    except Exception as e:  # ImportError (missing lib), RuntimeError / GLError (no display, no device)
        raise RenderUnavailable(f"MUJOCO_GL={backend} cannot create a GL context ({type(e).__name__}: {e}). "
                                f"To render: {INSTALL_HINT}.") from e


@dataclass
class CameraCfg:
    """Tracking side camera: looks at the pelvis (x, y) from ``distance`` [m] at ``elevation`` [deg].

    ``azimuth`` [deg]: None = looking along the pelvis' lateral (y) axis of the last frame: a side
    view of the standing (or supine / prone) robot that stays fixed for the whole clip. ``lookat_z`` [m]: fixed height of the look-at point
    (None = follow the pelvis height too).
    """

    distance: float = 3.0
    elevation: float = -20.0
    azimuth: float | None = None
    lookat_z: float | None = 0.4
    body: str = "pelvis"


def _scene_option():
    import mujoco

    opt = mujoco.MjvOption()
    opt.geomgroup[:] = 0
    opt.geomgroup[0] = 1  # floor
    opt.geomgroup[3] = 1  # robot collision geometry (no visual meshes in this model)
    opt.sitegroup[:] = 0
    return opt


class _Shooter:
    """Renders qpos frames of one model with the tracking camera."""

    def __init__(self, m, width: int, height: int, cam: CameraCfg, qpos_last):
        import mujoco

        self.m, self.mj = m, mujoco
        self.d = mujoco.MjData(m)
        self.r = make_renderer(m, width, height)
        self.opt = _scene_option()
        bid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, cam.body)
        self.body = bid if bid >= 0 else min(1, m.nbody - 1)
        self.cam = mujoco.MjvCamera()
        self.cam.type = mujoco.mjtCamera.mjCAMERA_FREE
        self.cam.distance, self.cam.elevation = cam.distance, cam.elevation
        if cam.azimuth is None:
            self.cam.azimuth = self._side_azimuth(qpos_last)
        else:
            self.cam.azimuth = cam.azimuth
        self.lookat_z = cam.lookat_z

    def _side_azimuth(self, qpos) -> float:
        self.d.qpos[:] = qpos
        self.mj.mj_kinematics(self.m, self.d)
        R = self.d.xmat[self.body].reshape(3, 3)
        side = R[:2, 1]  # body y (left) axis: horizontal when standing and when lying on back / front
        if np.hypot(*side) < 0.3:  # lying on a side: look across the body's x axis instead
            side = np.array([-R[1, 0], R[0, 0]])
        return math.degrees(math.atan2(side[1], side[0]))  # camera looks along it: sees the right side

    def frame(self, qpos) -> np.ndarray:
        self.d.qpos[:] = qpos
        self.mj.mj_forward(self.m, self.d)
        p = self.d.xpos[self.body]
        self.cam.lookat[:] = [p[0], p[1], p[2] if self.lookat_z is None else self.lookat_z]
        self.r.update_scene(self.d, camera=self.cam, scene_option=self.opt)
        return self.r.render().copy()

    def close(self):
        self.r.close()


def frame_indices(num_frames: int, dt: float, fps: float) -> np.ndarray:
    """Indices of a (num_frames,) sequence sampled every ``dt`` [s] that resample it at ``fps``:
    one per 1/fps from t = 0 to the last frame (nearest frame)."""
    duration = (num_frames - 1) * dt
    times = np.arange(int(math.floor(duration * fps + 1e-6)) + 1) / fps
    return np.clip(np.rint(times / dt).astype(int), 0, num_frames - 1)


def render_video(m, qpos_seq, path, fps: int = 30, dt: float = 1 / 60, width: int = 640, height: int = 360,
                 camera: CameraCfg | None = None) -> Path:
    """Write an H.264 mp4 of ``qpos_seq`` (T, nq) sampled every ``dt`` [s], resampled to ``fps``.

    Frame count = floor((T - 1) * dt * fps) + 1. Raises ``RenderUnavailable`` without a GL backend.
    """
    import imageio.v2 as imageio

    q = np.asarray(qpos_seq, dtype=np.float64)
    if width % 2 or height % 2:
        raise ValueError("video width and height must be even (H.264 yuv420p)")
    shooter = _Shooter(m, width, height, camera or CameraCfg(), q[-1])
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    try:
        with imageio.get_writer(path, fps=fps, codec="libx264", quality=7, macro_block_size=2,
                                pixelformat="yuv420p", ffmpeg_log_level="error") as w:
            for k in frame_indices(len(q), dt, fps):
                w.append_data(shooter.frame(q[k]))
    finally:
        shooter.close()
    return path


def render_frames(m, qpos_list, width: int = 320, height: int = 400, camera: CameraCfg | None = None) -> list[np.ndarray]:
    """(height, width, 3) uint8 images of each qpos (camera azimuth from the last one)."""
    q = np.asarray(qpos_list, dtype=np.float64)
    shooter = _Shooter(m, width, height, camera or CameraCfg(), q[-1])
    try:
        return [shooter.frame(x) for x in q]
    finally:
        shooter.close()


def render_snapshots(m, qpos_seq, times, path, dt: float = 1 / 60, width: int = 320, height: int = 400,
                     camera: CameraCfg | None = None, labels: list[str] | None = None) -> Path:
    """Paper Fig. 3: a horizontal strip of K = len(times) frames, each labelled "t = x.xx s".

    ``times`` [s] are rounded to the nearest frame of ``qpos_seq`` (sampled every ``dt``). The PNG
    is exactly (K * width) x height pixels.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    q = np.asarray(qpos_seq, dtype=np.float64)
    ks = np.clip(np.rint(np.asarray(times, float) / dt).astype(int), 0, len(q) - 1)
    frames = render_frames(m, q[ks], width, height, camera)
    strip = np.concatenate(frames, axis=1)
    dpi = 100
    fig = plt.figure(figsize=(strip.shape[1] / dpi, strip.shape[0] / dpi), dpi=dpi)
    ax = fig.add_axes([0, 0, 1, 1])
    ax.imshow(strip, interpolation="nearest")
    ax.set_axis_off()
    for i, k in enumerate(ks):
        text = labels[i] if labels else f"t = {k * dt:.2f} s"
        ax.text(i * width + 8, 8, text, color="white", fontsize=12, va="top", ha="left",
                bbox=dict(facecolor="black", alpha=0.55, edgecolor="none", pad=3))
        if i:
            ax.axvline(i * width - 0.5, color="white", lw=2)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=dpi)
    plt.close(fig)
    return path
