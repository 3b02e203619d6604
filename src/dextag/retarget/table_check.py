"""Reference postures against the table: frames where an arm link or the hand adapter would touch it.

A kinematic check in the scene's MJCF (collision detection only, no dynamics), because a reference that
puts the arm into the table ends every episode passing there with an `arm_contact` termination. The IK's
clearance term (`kinematics.ik`) keeps the forearm up; what remains are frames where the demo's palm itself
is too low for the robot's flange.
"""

from __future__ import annotations

from functools import lru_cache

import mujoco
import numpy as np

from dextag.assets.scene import build_scene

from dextag.assets.xarm7_constants import ARM_BODIES

ARM_TABLE_KEY = "arm_table_contact"  # demo extra, (T,) int8


@lru_cache(maxsize=1)
def _scene() -> tuple[mujoco.MjModel, frozenset[int], int]:
    model = build_scene("pen").compile()
    # link_base stands on the table: every posture touches it there
    arm = frozenset(model.body(n).id for n in ARM_BODIES[1:] + ("hand_adapter",))
    obj_adr = int(model.jnt_qposadr[model.body("object").jntadr[0]])
    return model, arm, obj_adr


def arm_table_contact(arm_qpos: np.ndarray, hand_qpos: np.ndarray) -> np.ndarray:
    """(T,7), (T,20) rad -> (T,) bool: an arm link or the adapter penetrates the table (world geoms)."""
    model, arm, obj_adr = _scene()
    data = mujoco.MjData(model)
    out = np.zeros(len(arm_qpos), bool)
    for t in range(len(arm_qpos)):
        data.qpos[:7], data.qpos[7:27] = arm_qpos[t], hand_qpos[t]
        data.qpos[obj_adr:obj_adr + 3] = (5.0, 5.0, 5.0)  # the object out of the way
        mujoco.mj_kinematics(model, data)
        mujoco.mj_collision(model, data)
        for c in data.contact[:data.ncon]:
            b1, b2 = int(model.geom_bodyid[c.geom1]), int(model.geom_bodyid[c.geom2])
            if c.dist < 0 and 0 in (b1, b2) and (b1 in arm or b2 in arm):
                out[t] = True
                break
    return out
