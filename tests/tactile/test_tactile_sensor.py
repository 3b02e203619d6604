"""TactileSensor on fake sample points: force = 2000 N/m x depth, mean per pixel, culling is exact."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pytest
import torch

from dextag.geometry import quat_apply, quat_conj, quat_normalize
from dextag.tactile.sdf import object_sdf
from dextag.tactile.sensor import TactileSensor


@dataclass
class Part:
    type: str
    size: tuple
    pos: tuple = (0.0, 0.0, 0.0)
    quat: tuple = (1.0, 0.0, 0.0, 0.0)
    grid: object = None


@dataclass
class Points:  # the shape of tactile.points.TactilePoints
    body: np.ndarray
    pos: np.ndarray
    pixel: np.ndarray


def _pads():
    """Two 4x4 point grids (1 cm square, z = 0 in the body frame); each row of 4 points feeds one pixel."""
    g = np.stack(np.meshgrid(np.linspace(-0.005, 0.005, 4), np.linspace(-0.005, 0.005, 4), indexing="ij"), -1)
    g = np.concatenate([g.reshape(-1, 2), np.zeros((16, 1))], axis=1)
    body = np.array(["pad_a"] * 16 + ["pad_b"] * 16)
    pixel = np.concatenate([np.repeat([0, 1, 2, 3], 4), np.repeat([100, 101, 102, 103], 4)])
    return Points(body=body, pos=np.concatenate([g, g]), pixel=pixel)


BOX = [Part("box", (0.05, 0.05, 0.05))]  # object: a 10 cm cube


def _poses(gap: float, n: int = 1):
    """pad_a faces the cube's top face (z = 0.05) at height 0.05 + gap; pad_b is 1 m away."""
    body_pos = torch.tensor([[0.0, 0.0, 0.05 + gap], [1.0, 0.0, 0.0]]).expand(n, 2, 3).clone()
    body_quat = torch.tensor([1.0, 0, 0, 0]).expand(n, 2, 4).clone()
    return body_pos, body_quat, torch.zeros(n, 3), torch.tensor([[1.0, 0, 0, 0]]).expand(n, 4).clone()


def test_two_mm_penetration_gives_four_newtons_on_that_pad_only():
    sensor = TactileSensor(_pads(), BOX)
    data = sensor.update(*_poses(-0.002))
    torch.testing.assert_close(data.force[0, :16], torch.full((16,), 4.0))
    assert data.force[0, 16:].abs().max().item() == 0.0
    m = data.map.reshape(-1)
    torch.testing.assert_close(m[:4], torch.full((4,), 4.0))  # mean of 4 points at 4 N each
    assert m[4:].abs().max().item() == 0.0
    assert data.map.shape == (1, 24, 32)


def test_one_mm_apart_gives_zero():
    data = TactileSensor(_pads(), BOX).update(*_poses(+0.001))
    assert data.force.abs().max().item() == 0.0 and data.map.abs().max().item() == 0.0


def test_pixel_is_the_mean_of_its_points():
    # tilt the object about x so the four rows of pad_a see different depths
    sensor = TactileSensor(_pads(), BOX)
    body_pos, body_quat, obj_pos, obj_quat = _poses(0.0)
    ang = 0.2
    obj_quat = torch.tensor([[math.cos(ang / 2), math.sin(ang / 2), 0, 0]])
    data = sensor.update(body_pos, body_quat, obj_pos, obj_quat)
    f = data.force[0, :16].reshape(4, 4)
    torch.testing.assert_close(data.map.reshape(-1)[:4], f.mean(dim=1))
    assert f.max() > 0


def test_pixels_without_points_read_zero_and_bad_inputs_raise():
    pts = _pads()
    with pytest.raises(ValueError, match="not in body_names"):
        TactileSensor(pts, BOX, body_names=["pad_a"])
    with pytest.raises(ValueError, match="pixel indices"):
        TactileSensor(Points(pts.body, pts.pos, pts.pixel + 700), BOX)
    sensor = TactileSensor(pts, BOX)
    with pytest.raises(ValueError, match="body_pos"):
        sensor.update(torch.zeros(1, 3, 3), torch.zeros(1, 3, 4), torch.zeros(1, 3), torch.zeros(1, 4))


def _random_quat(n, gen):
    return quat_normalize(torch.randn(n, 4, generator=gen))


def test_culling_matches_brute_force_on_random_poses():
    """Random body and object poses around a capsule+box object: the culled sensor equals a direct SDF query."""
    gen = torch.Generator().manual_seed(0)
    parts = [Part("capsule", (0.01, 0.06)), Part("box", (0.02, 0.015, 0.01), pos=(0, 0, 0.07))]
    sensor = TactileSensor(_pads(), parts)
    n = 256
    obj_pos = torch.randn(n, 3, generator=gen) * 0.01
    obj_quat = _random_quat(n, gen)
    body_pos = obj_pos[:, None] + torch.randn(n, 2, 3, generator=gen) * 0.04
    body_quat = _random_quat(2 * n, gen).reshape(n, 2, 4)
    data = sensor.update(body_pos, body_quat, obj_pos, obj_quat)

    pts = torch.as_tensor(_pads().pos, dtype=torch.float32)
    body = torch.tensor([0] * 16 + [1] * 16)
    world = body_pos[:, body] + quat_apply(body_quat[:, body], pts.expand(n, 32, 3))
    local = quat_apply(quat_conj(obj_quat)[:, None].expand(n, 32, 4), world - obj_pos[:, None])
    expected = 2000.0 * (-object_sdf(parts, local)).clamp_min(0.0)
    assert (expected > 0).sum() > 20  # the test exercises contact
    torch.testing.assert_close(data.force, expected, atol=1e-4, rtol=1e-4)
