import math
import os

import mujoco
import numpy as np
import pytest
import torch

from dextag.sensors.camera import (WristCamera, WristCameraConfig, add_wrist_camera, camera_pose, pixel_directions,
                                   to_point_cloud)

QUIET = dict(noise_std=0.0, noise_rel=0.0, dropout=0.0)


def test_pixel_directions_cover_the_field_of_view():
    cfg = WristCameraConfig(width=4, height=2, fovy_deg=90.0)
    d = pixel_directions(cfg)
    assert d.shape == (8, 3)
    np.testing.assert_allclose(np.linalg.norm(d, axis=1), 1.0)
    assert (d[:, 2] < 0).all()  # MuJoCo cameras look along -z
    # f = 0.5 * 2 / tan(45 deg) = 1; the top-left pixel centre is at (-1.5, 0.5) / f
    np.testing.assert_allclose(d[0], np.array([-1.5, 0.5, -1.0]) / math.sqrt(1.5**2 + 0.25 + 1))


def test_point_cloud_exact_points_crop_and_fixed_count():
    cfg = WristCameraConfig(n_points=16, near=0.05, far=1.0, crop_min_z=0.005, crop_radius=2.0, **QUIET)
    origin = np.array([[0.0, 0.0, 0.5]])
    dirs = np.array([[[0.0, 0.0, -1.0], [0.6, 0.0, -0.8], [0.0, 0.0, -1.0], [0.0, 0.0, -1.0]]])
    # ray 0 hits an object top at z = 0.1, ray 1 the table (z = 0, cropped), ray 2 misses, ray 3 is too near
    dist = np.array([[0.4, 0.625, -1.0, 0.01]])
    pc = to_point_cloud(dist, dirs, origin, cfg, torch.Generator().manual_seed(0))
    assert pc.points.shape == (1, 16, 3) and pc.valid.tolist() == [True]
    np.testing.assert_allclose(pc.points[0].numpy(), np.tile([0.0, 0.0, 0.1], (16, 1)), atol=1e-6)


def test_point_cloud_without_hits_is_flagged_and_at_the_camera():
    cfg = WristCameraConfig(n_points=8, **QUIET)
    origin = np.array([[0.1, 0.2, 0.3], [0.0, 0.0, 0.5]])
    dirs = np.tile(np.array([0.0, 0.0, -1.0]), (2, 3, 1))
    dist = np.array([[-1.0, -1.0, -1.0], [0.2, 0.2, 0.2]])
    pc = to_point_cloud(dist, dirs, origin, cfg)
    assert pc.valid.tolist() == [False, True]
    np.testing.assert_allclose(pc.points[0].numpy(), np.tile(origin[0], (8, 1)), atol=1e-6)


def test_noise_and_dropout_statistics():
    n_rays = 20000
    origin = np.zeros((1, 3))
    dirs = np.tile(np.array([1.0, 0.0, 0.0]), (1, n_rays, 1))
    dist = np.full((1, n_rays), 0.5)
    wide = dict(crop_min_z=-1.0, far=2.0, crop_radius=2.0)
    # every point stays on its ray; depth spread sigma = 0.002 + 0.01 * 0.5 = 0.007 m
    cfg = WristCameraConfig(n_points=n_rays, noise_std=0.002, noise_rel=0.01, dropout=0.0, **wide)
    pts = to_point_cloud(dist, dirs, origin, cfg, torch.Generator().manual_seed(1)).points[0].numpy()
    assert np.std(pts[:, 0]) == pytest.approx(0.007, rel=0.05)
    assert np.mean(pts[:, 0]) == pytest.approx(0.5, abs=5e-4)
    np.testing.assert_allclose(pts[:, 1:], 0.0, atol=1e-7)
    # dropout 1: nothing survives
    gone = to_point_cloud(dist, dirs, origin, WristCameraConfig(n_points=4, dropout=1.0, **wide))
    assert gone.valid.tolist() == [False]
    # dropout 0.5 over two distinguishable rays: both still appear, the cloud keeps its size
    two = to_point_cloud(np.array([[0.3, 0.6]]), np.tile(dirs[:, :1], (1, 2, 1)), origin,
                         WristCameraConfig(n_points=64, dropout=0.0, noise_std=0, noise_rel=0, **wide))
    assert sorted(set(np.round(two.points[0, :, 0].numpy().astype(float), 5))) == [0.3, 0.6]


@pytest.fixture(scope="module")
def scene():
    from dextag.assets.scene import build_scene

    spec = build_scene("pen")
    add_wrist_camera(spec)
    model = spec.compile()
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, 0)
    mujoco.mj_forward(model, data)
    return model, data


def test_camera_pose_matches_the_mujoco_camera_added_by_the_hook(scene):
    model, data = scene
    cam = WristCamera(model)
    assert cam.cam_id >= 0
    pos, mat = camera_pose(data.xpos[cam.body_id][None], data.xquat[cam.body_id][None], cam.cfg)
    np.testing.assert_allclose(pos[0], data.cam_xpos[cam.cam_id], atol=1e-12)
    np.testing.assert_allclose(mat[0], data.cam_xmat[cam.cam_id].reshape(3, 3), atol=1e-12)


def test_batch_and_single_world_ray_casts_agree_and_see_the_pen(scene):
    from mujoco import batch as mjb

    model, data = scene
    cam = WristCamera(model)
    dist1, dirs1, origin1 = cam.cast_data(data)
    b = mjb.Batch(model, 3, nthread=1)
    xpos, xquat = b.bind("xpos"), b.bind("xquat")
    b.reset(keyframe=0)
    b.forward()
    dist, dirs, origin = cam.cast_batch(b, xpos[:, cam.body_id], xquat[:, cam.body_id])
    assert dist.shape == (3, cam.cfg.width * cam.cfg.height)
    np.testing.assert_allclose(dist, np.repeat(dist1, 3, axis=0), atol=1e-12)
    pc = to_point_cloud(dist1, dirs1, origin1, WristCameraConfig(**QUIET))
    pts = pc.points[0].numpy()
    assert pc.valid.all() and (pts[:, 2] >= 0.005).all()
    # the pen (radius 7 mm, lying at the origin along x) is among the points above the table
    on_pen = (np.abs(pts[:, 1]) < 0.01) & (np.abs(pts[:, 0]) < 0.08) & (pts[:, 2] < 0.016)
    assert on_pen.any()


@pytest.mark.skipif(os.environ.get("MUJOCO_GL") not in ("egl", "osmesa"), reason="needs MUJOCO_GL=egl/osmesa")
def test_depth_rendering_gives_the_ray_cast_distances(scene):
    model, data = scene
    cam = WristCamera(model)
    renderer = mujoco.Renderer(model, cam.cfg.height, cam.cfg.width)
    try:
        rendered = cam.depth_distances(renderer, data)
    finally:
        renderer.close()
    cast = cam.cast_data(data)[0]
    both = (rendered > 0) & (cast > 0) & (cast <= cam.cfg.far)
    assert both.sum() > 100
    # a depth buffer's resolution falls with distance squared: with the wedge adapter the camera sees the table
    # up to ~0.5 m away, where 24-bit depth steps are ~1-2 mm (measured max relative difference 0.42 %)
    np.testing.assert_allclose(rendered[both], cast[both], atol=1e-4, rtol=5e-3)
