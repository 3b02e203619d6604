"""Forward-kinematics regression against robot-facts.md §1.10 (hand) and §2.5 (arm), within 1 mm."""

import mujoco
import numpy as np
import pytest

from dextag.assets import wuji_constants as W
from dextag.assets import xarm7_constants as X
from dextag.assets.wuji_hand import build_hand
from dextag.assets.xarm7 import build_arm

MID = {
    1: (0.8254, 0.39685, 0.54905, 0.54345),
    2: (0.70095, 0, 0.5354, 0.5535),
    3: (0.6936, 0, 0.53865, 0.55305),
    4: (0.70155, 0, 0.5361, 0.54285),
    5: (0.69795, 0, 0.5361, 0.5526),
}
TIP_Q0_MM = [(10.56, 125.41, 65.89), (-14.05, 43.00, 194.58), (-23.09, 7.46, 192.65), (-19.42, -23.66, 187.16),
             (-11.98, -55.64, 175.42)]
TIP_MID_MM = [(51.24, 20.04, 119.56), (72.94, 16.81, 140.38), (68.06, 7.50, 139.96), (71.56, -13.89, 134.16),
              (76.58, -29.83, 124.12)]
TIP_UPPER_MM = [(5.78, -13.79, 40.08), (16.98, 27.64, 64.68), (12.77, 13.80, 63.45), (14.92, -3.74, 58.41),
                (18.72, -18.87, 49.81)]
TIP_LOWER_MM = [(-9.14, 119.62, 27.97), (-65.74, 20.16, 166.77), (-68.13, -23.19, 160.40), (-62.54, -53.58, 152.62),
                (-51.93, -86.93, 137.61)]
QUAT_Q0 = [(0.7660, -0.5349, -0.2100, -0.2882), (0.9917, -0.0588, -0.0293, -0.1107), (0.9990, 0.0000, -0.0436, 0.0002),
           (0.9978, 0.0461, -0.0406, 0.0253), (0.9909, 0.0993, -0.0383, 0.0826)]
QUAT_MID = [(0.6555, 0.0995, 0.3607, -0.6560), (0.6432, 0.0495, 0.7554, -0.1152), (0.6607, -0.0002, 0.7506, 0.0000),
            (0.6594, 0.0093, 0.7500, 0.0517), (0.6510, -0.0022, 0.7480, 0.1291)]


@pytest.fixture(scope="module")
def hand():
    m = build_hand().compile()
    return m, mujoco.MjData(m)


def _tips(hand, q):
    m, d = hand
    d.qpos[:] = q
    mujoco.mj_kinematics(m, d)
    pos = np.stack([d.site(s).xpos for s in W.FINGERTIP_SITES]) * 1000
    quat = np.zeros((5, 4))
    for i, s in enumerate(W.FINGERTIP_SITES):
        mujoco.mju_mat2Quat(quat[i], d.site(s).xmat)
    return pos, quat


def _same_rotation(q, ref, tol):
    return min(np.abs(q - ref).max(), np.abs(q + ref).max()) < tol


def test_hand_fk_q0(hand):
    pos, quat = _tips(hand, np.zeros(20))
    np.testing.assert_allclose(pos, TIP_Q0_MM, atol=1.0)
    assert all(_same_rotation(quat[i], np.array(QUAT_Q0[i]), 1e-3) for i in range(5))


def test_hand_fk_mid(hand):
    q = np.concatenate([MID[f] for f in range(1, 6)])
    pos, quat = _tips(hand, q)
    np.testing.assert_allclose(pos, TIP_MID_MM, atol=1.0)
    assert all(_same_rotation(quat[i], np.array(QUAT_MID[i]), 1e-3) for i in range(5))


def test_mid_is_range_midpoint():
    q = np.concatenate([MID[f] for f in range(1, 6)])
    mid = np.array([np.mean(W.JOINT_RANGE[j]) for j in W.HAND_JOINTS])
    np.testing.assert_allclose(q, mid, atol=1e-4)


@pytest.mark.parametrize("side,ref", [(1, TIP_UPPER_MM), (0, TIP_LOWER_MM)])
def test_hand_fk_limits(hand, side, ref):
    q = np.array([W.JOINT_RANGE[j][side] for j in W.HAND_JOINTS])
    pos, _ = _tips(hand, q)
    np.testing.assert_allclose(pos, ref, atol=1.0)


@pytest.mark.parametrize("finger,ref", [(2, (-7.28, 71.02, 186.91)), (5, (-16.78, -26.23, 176.67))])
def test_hand_fk_abduction(hand, finger, ref):
    q = np.zeros(20)
    q[W.HAND_JOINTS.index(f"right_finger{finger}_joint2")] = 0.3
    pos, _ = _tips(hand, q)
    np.testing.assert_allclose(pos[finger - 1], ref, atol=1.0)


def test_hand_joint_table(hand):
    m, _ = hand
    assert m.nq == m.nv == m.nu == 20 and m.nbody == 22
    assert [m.joint(i).name for i in range(m.njnt)] == list(W.HAND_JOINTS)
    assert [m.actuator(i).name for i in range(m.nu)] == list(W.HAND_ACTUATORS)
    np.testing.assert_allclose(m.jnt_axis, np.tile([0, 1, 0], (20, 1)))
    np.testing.assert_allclose(m.jnt_range, [W.JOINT_RANGE[j] for j in W.HAND_JOINTS])
    np.testing.assert_allclose(m.jnt_range[0], (0.0475, 1.6033))  # thumb joint1, robot-facts §1.4
    np.testing.assert_allclose(m.actuator_forcerange[:, 1], [W.JOINT_EFFORT[j] for j in W.HAND_JOINTS])
    assert abs(m.body_subtreemass[1] - W.HAND_MASS) < 1e-4


ARM_CASES = [
    (np.zeros(7), (0.2060, 0, 0.1205), [[1, 0, 0], [0, -1, 0], [0, 0, -1]]),
    (np.array(X.HOME_QPOS), (0.3999, 0, 0.3998), [[1, 0, -0.0004], [0, -1, 0], [-0.0004, 0, -1]]),
    (np.array([0, 0.5, 0, 1.0, 0, 0, 0]), (0.5320, 0, 0.1869), [[0.8776, 0, 0.4794], [0, -1, 0], [0.4794, 0, -0.8776]]),
]


@pytest.mark.parametrize("q,pos,rot", ARM_CASES)
def test_arm_fk(q, pos, rot):
    m = build_arm().compile()
    d = mujoco.MjData(m)
    d.qpos[:] = q
    mujoco.mj_kinematics(m, d)
    np.testing.assert_allclose(d.site(X.FLANGE_SITE).xpos, pos, atol=1e-3)
    np.testing.assert_allclose(d.site(X.FLANGE_SITE).xmat.reshape(3, 3), rot, atol=1e-3)


def test_arm_joint_table():
    m = build_arm().compile()
    assert [m.joint(i).name for i in range(m.njnt)] == list(X.ARM_JOINTS)
    np.testing.assert_allclose(m.jnt_axis, np.tile([0, 0, 1], (7, 1)))
    np.testing.assert_allclose(m.jnt_range, [X.JOINT_RANGE[j] for j in X.ARM_JOINTS])
    np.testing.assert_allclose(m.actuator_gainprm[:, 0], [X.ACTUATOR_KP[j] for j in X.ARM_JOINTS])
