"""Augmentation is a rigid SE(2) transform plus a uniform scale: relative hand-object geometry is kept."""

import math

import torch

from dextag.envs import augment as A
from dextag.geometry import inverse_transform_points, quat_angle, quat_normalize, transform_points


def draw(n=8, seed=0):
    g = torch.Generator().manual_seed(seed)
    cfg = A.AugmentConfig(yaw=math.pi, shift=0.1, scale=(0.8, 1.2))
    center = torch.rand(n, 3, generator=g)
    return A.sample(cfg, center, torch.tensor([0.1, -0.4, 0.2]), generator=g), g


def test_relative_geometry_is_rigid_plus_scale():
    aug, g = draw()
    T = 5
    obj_pos, obj_quat = torch.randn(8, T, 3, generator=g), quat_normalize(torch.randn(8, T, 4, generator=g))
    wrist_pos, wrist_quat = torch.randn(8, T, 3, generator=g), quat_normalize(torch.randn(8, T, 4, generator=g))
    tips_local = 0.1 * torch.randn(8, T, 5, 3, generator=g)  # wrist frame

    tips_world = transform_points(wrist_pos, wrist_quat, tips_local)
    o2, q2 = A.apply_points(aug, obj_pos), A.apply_quats(aug, obj_quat)
    w2, wq2 = A.apply_points(aug, wrist_pos), A.apply_quats(aug, wrist_quat)
    tips2_local = A.apply_local(aug, tips_local)
    tips2_world = transform_points(w2, wq2, tips2_local)

    # fingertips seen from the object frame: exactly scaled by s
    s = aug.scale[:, None, None, None]
    before = inverse_transform_points(obj_pos, obj_quat, tips_world)
    after = inverse_transform_points(o2, q2, tips2_world)
    torch.testing.assert_close(after, s * before, atol=1e-5, rtol=1e-5)
    # the world fingertips are the transformed world fingertips (local scaling is consistent)
    torch.testing.assert_close(tips2_world, A.apply_points(aug, tips_world), atol=1e-5, rtol=1e-5)
    # wrist-object relative rotation unchanged
    rel = lambda a, b: quat_angle(a, b)
    torch.testing.assert_close(rel(wq2, q2), rel(wrist_quat, obj_quat), atol=1e-3, rtol=1e-4)
    # pairwise distances scale by s
    d0 = (obj_pos[:, 1:] - obj_pos[:, :1]).norm(dim=-1)
    d1 = (o2[:, 1:] - o2[:, :1]).norm(dim=-1)
    torch.testing.assert_close(d1, aug.scale[:, None] * d0, atol=1e-5, rtol=1e-5)


def test_table_plane_is_kept_and_heights_scale():
    aug, g = draw()
    p = torch.rand(8, 4, 3, generator=g)
    p[:, 0, 2] = 0.0
    out = A.apply_points(aug, p)
    assert out[:, 0, 2].abs().max() < 1e-6
    torch.testing.assert_close(out[..., 2], aug.scale[:, None] * p[..., 2])


def test_rotation_is_about_the_pivot_and_equals_joint1_offset():
    aug, _ = draw()
    aug.scale[:] = 1.0
    aug.shift[:] = 0.0
    pivot = aug.pivot.clone()
    assert (A.apply_points(aug, pivot) - pivot).abs().max() < 1e-6
    # joint1 gets the yaw
    q = torch.zeros(8, 7)
    torch.testing.assert_close(A.apply_arm_joints(aug, q)[:, 0], aug.yaw)
    assert (A.apply_arm_joints(aug, q)[:, 1:] == 0).all()


def test_disabled_is_identity():
    cfg = A.AugmentConfig(enabled=False)
    aug = A.sample(cfg, torch.rand(4, 3), torch.zeros(3))
    p = torch.randn(4, 6, 3)
    q = quat_normalize(torch.randn(4, 6, 4))
    torch.testing.assert_close(A.apply_points(aug, p), p)
    torch.testing.assert_close(A.apply_quats(aug, q), q)


def test_same_seed_same_draw():
    a, _ = draw(seed=3)
    b, _ = draw(seed=3)
    torch.testing.assert_close(a.yaw, b.yaw)
    torch.testing.assert_close(a.scale, b.scale)


def test_scaled_augmentation_ranges():
    cfg = A.AugmentConfig(yaw=0.2, shift=0.04, scale=(0.9, 1.1))
    half = cfg.scaled(0.5)
    assert math.isclose(half.yaw, 0.1) and math.isclose(half.shift, 0.02)
    assert all(math.isclose(a, b) for a, b in zip(half.scale, (0.95, 1.05))) and half.enabled
    off = cfg.scaled(0.0)
    assert not off.enabled
    draw = A.sample(off, torch.tensor([[0.3, 0.1, 0.02]]), torch.zeros(3))
    assert float(draw.yaw.abs().sum()) == 0 and float(draw.scale[0]) == 1.0  # identity
    assert cfg.scaled(1.0) == cfg


def test_train_config_checks_the_augmentation_ranges(tmp_path):
    import dataclasses

    from dextag.rl.config import TrainConfig

    cfg = TrainConfig(refs="x.h5", task="pen-pickup")
    cfg.env.augment = dataclasses.replace(cfg.env.augment, yaw=-1.0)
    import pytest

    from dextag.errors import DextagError

    with pytest.raises(DextagError, match="augment"):
        cfg.check()
    cfg.env.augment = A.AugmentConfig().scaled(0.0)
    assert cfg.check() is None
