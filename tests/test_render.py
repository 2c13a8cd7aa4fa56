"""Offscreen rendering of the collision geometry: snapshot strip, mp4, missing-backend error."""

import imageio.v3 as iio
import numpy as np
import pytest

from standup.eval import render
from standup.sim import floor, scene

W, H = 160, 200


@pytest.fixture(scope="module")
def model():
    return scene.build_model(floor.soft())


@pytest.fixture(scope="module")
def fallen(model):
    return np.tile(scene.RobotIndex.from_model(model).fallen_qpos, (31, 1))  # 0.5 s at 60 Hz


def test_snapshot_strip_of_fallen_keyframe(model, fallen, tmp_path):
    path = render.render_snapshots(model, fallen, [0.0, 0.25, 0.5], tmp_path / "strip.png", dt=1 / 60, width=W, height=H)
    img = iio.imread(path)
    assert img.shape[:2] == (H, 3 * W)
    rgb = img[..., :3].astype(float)
    assert rgb.std() > 20  # not blank: floor checker, robot, labels
    tile = rgb[H // 3 :, :W]  # below the label: the robot and the floor
    assert tile.std() > 10 and len(np.unique(tile.reshape(-1, 3), axis=0)) > 50


def test_video_frame_count(model, fallen, tmp_path):
    path = render.render_video(model, fallen, tmp_path / "clip.mp4", fps=30, dt=1 / 60, width=W, height=H)
    frames = iio.imread(path, index=None)
    assert frames.shape == (16, H, W, 3)  # 0.5 s at 30 fps: t = 0, 1/30, ..., 0.5
    assert frames[0].std() > 10


def test_frame_indices_resample_to_fps():
    assert render.frame_indices(31, 1 / 60, 30).tolist() == list(range(0, 31, 2))
    assert render.frame_indices(11, 0.016, 60).size == int(10 * 0.016 * 60) + 1
    assert render.frame_indices(1, 1 / 60, 30).tolist() == [0]


def test_no_backend_raises_render_unavailable(monkeypatch):
    """With MUJOCO_GL unset and no working backend, the error names MUJOCO_GL and the packages."""
    monkeypatch.setattr(render, "_backend", None)
    monkeypatch.setattr(render, "BACKENDS", ("no-such-backend",))
    monkeypatch.delenv("MUJOCO_GL", raising=False)
    with pytest.raises(render.RenderUnavailable, match="MUJOCO_GL") as e:
        render.ensure_gl()
    assert "libosmesa6" in str(e.value) and "libegl" in str(e.value)
