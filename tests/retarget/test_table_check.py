"""The kinematic arm-table check of reference postures, and training starts kept off those frames."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np

from dextag.envs.reference import start_frames_ok
from dextag.kinematics.chain import XARM_HOME
from dextag.retarget.table_check import ARM_TABLE_KEY, arm_table_contact

# a writing frame of a synthetic pen demo retargeted without the IK clearance: wrist joints 27 mm under the table
DIPPED = (0.76, 1.22, 0.05, 1.17, 2.57, -1.66, 1.84)


def test_arm_table_contact_flags_the_dipped_wrist_only():
    arm = np.array([XARM_HOME, DIPPED, XARM_HOME])
    hand = np.zeros((3, 20))
    assert arm_table_contact(arm, hand).tolist() == [False, True, False]


def test_training_starts_skip_unreachable_and_arm_table_frames():
    demo = SimpleNamespace(num_frames=5, extras={"arm_unreachable": np.array([1, 0, 0, 0, 0], np.int8),
                                                 ARM_TABLE_KEY: np.array([0, 0, 1, 1, 0], np.int8)})
    assert start_frames_ok(demo).tolist() == [False, True, False, False, True]
    assert start_frames_ok(SimpleNamespace(num_frames=2, extras={})).tolist() == [True, True]
