import math

import torch

from dextag import geometry as g


def test_quat_mul_matches_matrix_product():
    torch.manual_seed(0)
    a = g.quat_normalize(torch.randn(16, 4))
    b = g.quat_normalize(torch.randn(16, 4))
    lhs = g.quat_to_mat(g.quat_mul(a, b))
    rhs = g.quat_to_mat(a) @ g.quat_to_mat(b)
    assert torch.allclose(lhs, rhs, atol=1e-6)


def test_quat_apply_90deg_about_z():
    q = g.axis_angle_to_quat(torch.tensor([0.0, 0.0, math.pi / 2]))
    v = g.quat_apply(q, torch.tensor([1.0, 0.0, 0.0]))
    assert torch.allclose(v, torch.tensor([0.0, 1.0, 0.0]), atol=1e-6)


def test_matrix_roundtrip_and_sign():
    torch.manual_seed(1)
    q = g.quat_normalize(torch.randn(64, 4))
    q = torch.where(q[:, :1] < 0, -q, q)
    assert torch.allclose(g.mat_to_quat(g.quat_to_mat(q)), q, atol=1e-5)


def test_axis_angle_roundtrip_including_zero():
    aa = torch.tensor([[0.0, 0.0, 0.0], [0.3, -0.2, 0.1], [0.0, 3.0, 0.0]])
    assert torch.allclose(g.quat_to_axis_angle(g.axis_angle_to_quat(aa)), aa, atol=1e-5)


def test_quat_angle_hand_values():
    ident = torch.tensor([1.0, 0.0, 0.0, 0.0])
    q = g.axis_angle_to_quat(torch.tensor([0.0, 0.0, 0.5]))
    assert math.isclose(g.quat_angle(ident, q).item(), 0.5, rel_tol=1e-5)
    assert math.isclose(g.quat_angle(q, -q).item(), 0.0, abs_tol=1e-3)  # q and -q: same rotation


def test_axis_angle_between_ignores_rotation_about_symmetry_axis():
    ident = torch.tensor([1.0, 0.0, 0.0, 0.0])
    spin = g.axis_angle_to_quat(torch.tensor([0.0, 0.0, 1.2]))  # about the pen axis (z)
    tilt = g.axis_angle_to_quat(torch.tensor([0.4, 0.0, 0.0]))
    z = torch.tensor([0.0, 0.0, 1.0])
    assert g.axis_angle_between(ident, spin, z).item() < 1e-3
    assert math.isclose(g.axis_angle_between(ident, g.quat_mul(tilt, spin), z).item(), 0.4, rel_tol=1e-4)


def test_slerp_constant_rate():
    a = torch.tensor([1.0, 0.0, 0.0, 0.0])
    b = g.axis_angle_to_quat(torch.tensor([0.0, 1.0, 0.0]))
    t = torch.linspace(0, 1, 5)
    q = g.quat_slerp(a.expand(5, 4), b.expand(5, 4), t)
    angles = g.quat_angle(a.expand(5, 4), q)
    assert torch.allclose(angles, t, atol=1e-5)


def test_transform_points_inverse():
    torch.manual_seed(2)
    pos, quat = torch.randn(3, 3), g.quat_normalize(torch.randn(3, 4))
    pts = torch.randn(3, 7, 3)
    back = g.inverse_transform_points(pos, quat, g.transform_points(pos, quat, pts))
    assert torch.allclose(back, pts, atol=1e-5)
