"""Resampling is exact on analytic signals: linear motion and constant-rate rotation."""

import numpy as np
import torch

from dextag import geometry
from dextag.data.timesync import bracket, common_clock, filled, interp_linear, interp_nearest, interp_slerp, runs


def test_common_clock():
    t = common_clock(0.1, 1.1, 50.0)
    assert len(t) == 51 and t[0] == 0.1 and abs(t[-1] - 1.1) < 1e-12


def test_linear_motion_exact():
    rng = np.random.default_rng(0)
    t_src = np.sort(rng.uniform(0, 2, 150))  # irregular device samples
    p0, v = np.array([0.1, -0.2, 0.3]), np.array([0.5, 0.25, -1.0])
    x = p0 + t_src[:, None] * v
    t_out = common_clock(t_src[0], t_src[-1], 50.0)
    b = bracket(t_src, t_out, max_gap=1.0)
    assert b.covered.all()
    np.testing.assert_allclose(interp_linear(x, b), p0 + t_out[:, None] * v, atol=1e-12)


def test_constant_rate_rotation_exact():
    axis = torch.tensor([1.0, 2.0, -0.5], dtype=torch.float64)
    axis = axis / axis.norm()
    omega = 2.0  # rad/s
    t_src = np.arange(0, 1.5, 1 / 33.0)  # 33 Hz, 0.06 rad per step
    q_src = geometry.axis_angle_to_quat(torch.from_numpy(t_src)[:, None] * omega * axis).numpy()
    t_out = common_clock(0.0, t_src[-1], 50.0)
    b = bracket(t_src, t_out, max_gap=0.1)
    q = interp_slerp(q_src, b)
    want = geometry.axis_angle_to_quat(torch.from_numpy(t_out)[:, None] * omega * axis)
    sign = np.sign((q * want.numpy()).sum(-1, keepdims=True))
    np.testing.assert_allclose(q * sign, want.numpy(), atol=1e-12)  # quat_angle's acos is too coarse here


def test_exact_on_samples_and_gaps():
    t_src = np.array([0.0, 0.1, 0.2, 0.6, 0.7])
    x = np.arange(5.0)[:, None]
    t_out = np.array([0.0, 0.1, 0.15, 0.3, 0.65, 0.8])
    b = bracket(t_src, t_out, max_gap=0.15)
    assert b.covered.tolist() == [True, True, True, False, True, False]
    assert interp_linear(x, b)[:3, 0].tolist() == [0.0, 1.0, 1.5]
    assert interp_nearest(np.array([5, 6, 7, 8, 9]), b)[4] in (8, 9)
    assert runs(b.covered) == [(0, 3), (4, 5)]
    t_src2 = np.array([0.0, 0.1, 0.2, 0.4, 0.5])
    b2 = bracket(t_src2, np.array([0.05, 0.3]), max_gap=0.25)
    assert filled(b2, t_src2).tolist() == [False, True]
