"""The real-camera path (`sensors.depth`) on depth frames dextag renders from its own simulation at a real
camera's intrinsics (`sensors.sim_depth`): the cloud the student gets must match the simulated wrist camera's."""

import dataclasses

import mujoco
import numpy as np
import pytest
import torch

from dextag.assets.wuji_constants import PALM_BODY
from dextag.errors import DextagError
from dextag.sensors.camera import WristCamera, WristCameraConfig, add_wrist_camera, camera_pose, to_point_cloud
from dextag.sensors.depth import DepthFrame, DepthToCloud, Intrinsics, pose_matrix, trained_camera_in_palm
from dextag.sensors.sim_depth import render_depth

QUIET = dict(noise_std=0.0, noise_rel=0.0, dropout=0.0)
# a RealSense-like depth stream covering the trained camera's 86 x 70 deg: 320 x 240, fx != fy, off-centre
REAL = Intrinsics(width=320, height=240, fx=158.0, fy=157.2, ppx=161.3, ppy=118.6)


@pytest.fixture(scope="module")
def sequence():
    """Five states of the pen scene: the home pose and the arm moved around it (the palm camera moves)."""
    from dextag.assets.scene import build_scene

    spec = build_scene("pen")
    add_wrist_camera(spec)
    model = spec.compile()
    rng = np.random.default_rng(0)
    states = []
    for k in range(5):
        data = mujoco.MjData(model)
        mujoco.mj_resetDataKeyframe(model, data, 0)
        if k:
            data.qpos[:7] += rng.normal(0, 0.08, 7)
        mujoco.mj_forward(model, data)
        states.append(data)
    return model, states


def test_the_trained_mount_is_the_simulated_camera_in_optical_axes(sequence):
    model, states = sequence
    data, cfg = states[0], WristCameraConfig()
    body = model.body(PALM_BODY).id
    T = pose_matrix(data.xpos[body], data.xquat[body]) @ trained_camera_in_palm(cfg)
    pos, mat = camera_pose(data.xpos[body][None], data.xquat[body][None], cfg)
    np.testing.assert_allclose(T[:3, 3], pos[0], atol=1e-12)
    np.testing.assert_allclose(T[:3, 2], -mat[0][:, 2], atol=1e-12)  # optical z = the view direction (MuJoCo -z)
    np.testing.assert_allclose(T[:3, 1], -mat[0][:, 1], atol=1e-12)  # optical y down


def test_rendered_frames_give_the_simulated_cameras_rays_and_cloud(sequence):
    model, states = sequence
    cfg = WristCameraConfig(**QUIET)
    cam, to_cloud = WristCamera(model, cfg), DepthToCloud(cfg, seed=0)
    body = model.body(PALM_BODY).id
    for data in states:
        T = pose_matrix(data.xpos[body], data.xquat[body]) @ trained_camera_in_palm(cfg)
        frame = render_depth(model, data, REAL, T, depth_scale=1e-4)  # 0.1 mm units, as a D405 streams
        assert frame.depth.dtype == np.uint16 and frame.depth.shape == (240, 320)
        sim_dist, dirs, origin = cam.cast_data(data)
        sim_dist = np.where(sim_dist[0] > cfg.far, -1.0, sim_dist[0])
        real_dist = to_cloud.ray_distances(frame)
        both = (sim_dist > 0) & (real_dist > 0)
        # the same rays hit (a nearest pixel may fall off an edge), at the same distance (the nearest pixel looks
        # up to half a pixel, ~0.4 mrad, beside the ray: ~0.4 mm along a slanted table 0.4 m away)
        assert both.sum() > 0.95 * (sim_dist > 0).sum()
        err = np.abs(real_dist[both] - sim_dist[both])
        assert np.median(err) < 1e-3 and np.mean(err < 5e-3) > 0.95
        points, valid = to_cloud(frame, T)
        truth = to_point_cloud(sim_dist[None], dirs, origin, cfg, torch.Generator().manual_seed(0)).points[0].numpy()
        # count, crop and frame: the training camera's
        assert valid and points.shape == truth.shape == (cfg.n_points, 3)
        rng_ = np.linalg.norm(points - origin[0], axis=1)
        assert (points[:, 2] >= cfg.crop_min_z).all() and (rng_ <= cfg.crop_radius + 1e-6).all()
        assert (rng_ >= cfg.near - 1e-6).all() and (rng_ <= cfg.far + 1e-6).all()
        nearest = np.linalg.norm(points[:, None] - truth[None], axis=-1).min(axis=1)
        assert np.median(nearest) < 0.01  # world frame: on the surfaces the simulated camera sees
        # what survives the crop, ray by ray: the same rays (a nearest pixel on a hand/table edge can flip one or
        # two of ~100-190), at the same points (measured <= 8 mm apart)
        kept_sim, kept_real = _kept(sim_dist, dirs[0], origin[0], cfg), _kept(real_dist, dirs[0], origin[0], cfg)
        both = kept_sim & kept_real
        assert both.sum() / (kept_sim | kept_real).sum() > 0.9  # measured 0.948-0.994
        at_sim, at_real = (origin[0] + d[:, None] * dirs[0] for d in (sim_dist, real_dist))
        assert np.abs(at_sim[both] - at_real[both]).max() < 0.01
        np.testing.assert_allclose(at_real[kept_real].mean(0), at_sim[kept_sim].mean(0), atol=0.01)


def _kept(dist, dirs, origin, cfg):
    """(R,) rays whose point passes the camera's range, table and radius crop."""
    p = origin + dist[:, None] * dirs
    return ((dist >= cfg.near) & (dist <= cfg.far) & (p[:, 2] >= cfg.crop_min_z)
            & (np.linalg.norm(p - origin, axis=1) <= cfg.crop_radius))


def test_a_narrow_real_camera_misses_the_rays_outside_its_view(sequence):
    model, states = sequence
    cfg = WristCameraConfig(**QUIET)
    body = model.body(PALM_BODY).id
    data = states[0]
    T = pose_matrix(data.xpos[body], data.xquat[body]) @ trained_camera_in_palm(cfg)
    narrow = Intrinsics.from_fovy(160, 120, 40.0)
    dist = DepthToCloud(cfg).ray_distances(render_depth(model, data, narrow, T))
    rays = DepthToCloud(cfg).rays_optical
    outside = np.abs(rays[:, 1] / rays[:, 2]) > np.tan(np.radians(20.0)) + 1e-3
    assert (dist[outside] == -1).all() and (dist[~outside] > 0).any()


def test_a_frame_that_does_not_match_its_intrinsics_is_refused():
    frame = DepthFrame(np.zeros((10, 10), np.uint16), 1e-3, REAL, 0.0)
    with pytest.raises(DextagError, match="expected shape"):
        DepthToCloud(WristCameraConfig())(frame, np.eye(4))


def test_a_rendered_sequence_played_back_through_pyrealsense2_gives_the_same_clouds(sequence, tmp_path):
    """Rendered frames -> a RealSense recording (software device) -> pyrealsense2 playback -> the clouds."""
    pytest.importorskip("pyrealsense2")
    import time

    from dextag.sensors.realsense import RealSenseSource, record_depth_frames

    model, states = sequence
    cfg = WristCameraConfig(**QUIET)
    body = model.body(PALM_BODY).id
    poses = [pose_matrix(d.xpos[body], d.xquat[body]) @ trained_camera_in_palm(cfg) for d in states]
    frames = [render_depth(model, d, REAL, T, depth_scale=1e-4) for d, T in zip(states, poses)]
    path = record_depth_frames(tmp_path / "rendered.db3", frames, fps=30)
    source = RealSenseSource(bag=path, real_time=False)  # every frame, however loaded the test machine
    try:
        # the recording keeps float32 intrinsics and depth units
        assert dataclasses.astuple(source.intrinsics) == pytest.approx(dataclasses.astuple(REAL), abs=1e-4)
        assert source.depth_scale == pytest.approx(1e-4)
        played, deadline = [], time.monotonic() + 10.0
        while len(played) < len(frames) and time.monotonic() < deadline:
            f = source.latest()
            if f is not None and (not played or f is not played[-1]):
                played.append(f)
            time.sleep(0.002)
    finally:
        source.close()
    assert len(played) == len(frames)
    for f, want, T in zip(played, frames, poses):
        np.testing.assert_array_equal(f.depth, want.depth)  # bit-exact through the recording
        a, _ = DepthToCloud(cfg, seed=3)(f, T)
        b, _ = DepthToCloud(cfg, seed=3)(want, T)
        np.testing.assert_allclose(a, b, atol=1e-6)  # float32 intrinsics: the same nearest pixels
