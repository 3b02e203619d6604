"""Each termination fires strictly past its threshold and not at or before it; the table-force curriculum."""

from types import SimpleNamespace

import math

import pytest
import torch

from dextag.constants import FINGERTIP_ERROR_LIMITS, OBJECT_POS_LIMIT, OBJECT_ROT_LIMIT_DEG
from dextag.envs import terminations as T
from dextag.geometry import axis_angle_to_quat

EPS = 1e-4


def state(n=3, **over):
    s = dict(
        qpos=torch.zeros(n, 34), qvel=torch.zeros(n, 33),
        fingertip_pos=torch.zeros(n, 5, 3), object_pos=torch.zeros(n, 3),
        object_quat=torch.tensor([[1.0, 0, 0, 0]]).repeat(n, 1),
        arm_contact_force=torch.zeros(n), table_force=torch.zeros(n),
        wrist_linvel=torch.zeros(n, 3), wrist_angvel=torch.zeros(n, 3),
        object_linvel=torch.zeros(n, 3), object_angvel=torch.zeros(n, 3),
        bad=torch.zeros(n, dtype=torch.bool),
    )
    s.update(over)
    return SimState(**s)


SimState = SimpleNamespace


def run(s, limits=None, step=0, axis=None):
    n = s.object_pos.shape[0]
    return T.compute_terminations(s, torch.zeros(n, 5, 3), torch.zeros(n, 3),
                                  torch.tensor([[1.0, 0, 0, 0]]).repeat(n, 1), limits or T.TerminationLimits(),
                                  step, symmetry_axis=axis)


def fired(reasons):
    return {k: v.tolist() for k, v in reasons.items() if v.any()}


def test_nothing_fires_at_rest():
    assert fired(run(state())) == {}


@pytest.mark.parametrize("finger", range(5))
def test_fingertip_limit_per_finger(finger):
    lim = FINGERTIP_ERROR_LIMITS[finger]
    fp = torch.zeros(3, 5, 3)
    fp[0, finger, 0] = lim - EPS
    fp[1, finger, 1] = lim  # exactly at the limit: not past it
    fp[2, finger, 2] = lim + EPS
    r = run(state(fingertip_pos=fp))
    assert r["fingertip"].tolist() == [False, False, True]
    assert fired(r) == {"fingertip": [False, False, True]}


def test_fingertip_limits_are_per_finger_not_shared():
    # 60 mm error: past the thumb limit (57) but within the index limit (64)
    fp = torch.zeros(2, 5, 3)
    fp[0, 0, 0] = 0.060
    fp[1, 1, 0] = 0.060
    assert run(state(n=2, fingertip_pos=fp))["fingertip"].tolist() == [True, False]


def test_object_position_limit():
    pos = torch.tensor([[OBJECT_POS_LIMIT - EPS, 0, 0], [0, OBJECT_POS_LIMIT, 0], [0, 0, OBJECT_POS_LIMIT + EPS]])
    assert fired(run(state(object_pos=pos))) == {"object_pos": [False, False, True]}


def test_object_rotation_limit():
    lim = math.radians(OBJECT_ROT_LIMIT_DEG)
    angles = torch.tensor([lim - 1e-3, lim + 1e-3])
    q = axis_angle_to_quat(torch.stack([angles, torch.zeros(2), torch.zeros(2)], -1))
    assert fired(run(state(n=2, object_quat=q))) == {"object_rot": [False, True]}


def test_pen_axial_rotation_is_ignored():
    axis = torch.tensor([0.0, 0.0, 1.0])  # pen symmetry axis in its body frame
    spin = axis_angle_to_quat(torch.tensor([[0.0, 0.0, 2.5], [0.0, 0.0, 3.1]]))  # 143 deg and 178 deg about it
    r = run(state(n=2, object_quat=spin), axis=axis)
    assert not r["object_rot"].any()
    # the same spins count for a non-symmetric object
    assert run(state(n=2, object_quat=spin))["object_rot"].all()
    # tilting the axis still counts
    tilt = axis_angle_to_quat(torch.tensor([[math.radians(OBJECT_ROT_LIMIT_DEG) + 0.01, 0.0, 0.0]]))
    assert run(state(n=1, object_quat=tilt), axis=axis)["object_rot"].all()


def test_any_arm_contact_force_terminates():
    f = torch.tensor([0.0, 1e-6, 3.0])
    assert fired(run(state(arm_contact_force=f))) == {"arm_contact": [False, True, True]}


@pytest.mark.parametrize("step,limit", [(0, 500.0), (5_000, 300.0), (10_000, 100.0), (15_000, 75.0),
                                        (20_000, 50.0), (25_000, 50.0), (10**9, 50.0)])
def test_table_force_curriculum(step, limit):
    assert T.table_force_limit(step) == pytest.approx(limit)
    f = torch.tensor([limit - 1e-3, limit, limit + 1e-3])
    assert fired(run(state(table_force=f), step=step)) == {"table_force": [False, False, True]}


def test_table_force_curriculum_is_monotone_and_linear():
    vals = [T.table_force_limit(s) for s in range(0, 30_001, 1000)]
    assert all(a >= b for a, b in zip(vals, vals[1:]))
    assert T.table_force_limit(2_500) == pytest.approx(400.0)


@pytest.mark.parametrize("field,limit", [("wrist_linvel", 100.0), ("object_linvel", 100.0),
                                         ("wrist_angvel", 200.0), ("object_angvel", 200.0)])
def test_speed_limits(field, limit):
    v = torch.zeros(3, 3)
    v[0, 0], v[1, 1], v[2, 2] = limit - 1e-3, limit, limit + 1e-3
    assert fired(run(state(**{field: v}))) == {"speed": [False, False, True]}


def test_mean_hand_joint_speed_limit():
    qvel = torch.zeros(3, 33)
    qvel[0, 7:27] = 200.0 - 1e-3
    qvel[1, 7:27] = 200.0
    qvel[2, 7:27] = 200.0 + 1e-3
    qvel[0, 7] = 0.0  # one joint over the limit alone does not count: it is the mean
    qvel[0, 8] = 399.0
    assert fired(run(state(qvel=qvel))) == {"speed": [False, False, True]}


def test_non_finite_and_backend_bad():
    qpos = torch.zeros(3, 34)
    qpos[1, 3] = float("nan")
    bad = torch.tensor([False, False, True])
    r = run(state(qpos=qpos, bad=bad))
    assert r["non_finite"].tolist() == [False, True, True]
    assert T.any_termination(r).tolist() == [False, True, True]


def test_student_mode_ignores_hand_mismatch_but_not_object():
    fp = torch.full((2, 5, 3), 1.0)
    pos = torch.tensor([[0.0, 0, 0], [0.1, 0, 0]])
    r = run(state(n=2, fingertip_pos=fp, object_pos=pos), limits=T.TerminationLimits(student=True))
    assert "fingertip" not in r
    assert fired(r) == {"object_pos": [False, True]}


def test_tool_point_limit_only_while_active_hand_computed():
    point = torch.tensor([0.1, 0.0, 0.0])  # the tip 10 cm along the object's x axis
    zero, ident = torch.zeros(3, 3), torch.tensor([[1.0, 0.0, 0.0, 0.0]]).expand(3, 4)
    turned = axis_angle_to_quat(torch.tensor([[0.0, 0.0, 1.0]]) * math.radians(30)).expand(3, 4)
    active = torch.tensor([True, True, False])
    # turned 30 deg about z at the same origin: the tips are 2 * 0.1 * sin(15 deg) = 51.8 mm apart
    assert T.tool_point_mismatch(zero, turned, zero, ident, point, active, 0.05).tolist() == [True, True, False]
    assert not T.tool_point_mismatch(zero, turned, zero, ident, point, active, 0.052).any()
    assert T.TerminationLimits().tool_point_functional == 0.0  # off in the paper's limits
