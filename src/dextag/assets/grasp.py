"""Scripted grasps for the physical-plausibility test and `dextag scene show --pose grasp`.

A script is the 27 joint targets at first contact, plus which hand joints open/close by how much. It runs
from keyframe `home`: pre-shape open 8 cm above the grasp pose, descend (1 s), close (0.8 s, targets past
contact so the position servos squeeze, capped by the official efforts), settle, lift `lift` m (1 s), hold.

The contact poses were found offline by least squares on the MuJoCo FK over the arm and the thumb, index,
middle (and ring) joints: pad centres (distal capsule end spheres) at the object's sides, pad normals
facing it, every other hand geom >= 2 mm from the table and the object (`mj_geomDistance`). The stored
numbers come from a prototype of `assets.grasp_synth.synthesize_pinch`; re-running it (pen: radius 0.007,
dz 0.003; hammer: radius 0.015, along 0.09, dz -0.004, ring) lands on other, equally working poses
(tests/assets/test_assets_physics.py, slow).
- `pen`: thumb against index + middle, 3 mm above the pen's axis; distal joints -0.4 / +0.3 rad.
- `hammer`: thumb against index + middle + ring on the handle 9 cm from its middle, next to the head (the
  centre of mass is at 9.7 cm), 4 mm *below* the handle's axis so the squeeze also cradles it (at or
  above the axis the pads slide off when lifting); distal joints -0.3 / +0.4 rad.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import mujoco
import numpy as np

from dextag.assets import wuji_constants as W
from dextag.assets.ik import palm_ik
from dextag.assets.scene import sync_act

_LO = np.array([W.JOINT_RANGE[j][0] for j in W.HAND_JOINTS])
_HI = np.array([W.JOINT_RANGE[j][1] for j in W.HAND_JOINTS])


@dataclass(frozen=True)
class GraspScript:
    """Joint targets at first contact (27,) rad and the open/close offsets of the hand joints."""

    contact: np.ndarray  # (27,) rad, arm (7) then hand (20); the arm part is for the coaxial mount (see palm_pose)
    flex: np.ndarray  # (20,) 0/1, hand joints that open and close
    open_delta: float  # rad subtracted while approaching
    close_delta: float  # rad added past contact: the squeeze
    lift: float = 0.12  # m
    timing: dict = field(default_factory=lambda: {"pre": 0.3, "descend": 1.0, "close": 0.8, "settle": 0.2,
                                                   "lift": 1.0})

    palm_pose: tuple[tuple[float, float, float], tuple[float, float, float, float]] = ((0, 0, 0), (1, 0, 0, 0))
    # ^ world palm pose at contact, (pos m, quat wxyz): what the arm joints above give with a coaxial adapter
    #   (pitch 0); any other mount reaches it by IK, so the grasp does not depend on the adapter

    @property
    def arm_grasp(self) -> np.ndarray:
        return self.contact[:7]

    @property
    def hand_open(self) -> np.ndarray:
        return np.clip(self.contact[7:] - self.open_delta * self.flex, _LO, _HI)

    @property
    def hand_close(self) -> np.ndarray:
        return np.clip(self.contact[7:] + self.close_delta * self.flex, _LO, _HI)


def _flex(*hand_indices: int) -> np.ndarray:
    mask = np.zeros(20)
    mask[list(hand_indices)] = 1.0
    return mask


SCRIPTS: dict[str, GraspScript] = {
    "pen": GraspScript(
        contact=np.array([-0.77427, 1.37414, 0.64083, 1.95566, -2.87899, -1.56693, -3.34336,  # arm
                          1.6033, 0.07461, -0.26239, -0.4699,  # thumb
                          1.07388, 0.0, 0.29716, 0.52203, 0.66962, 0.0, 0.94964, 0.19952,  # index, middle
                          1.5, 0.0, 1.4, 1.4, 1.5, 0.0, 1.4, 1.4]),  # ring, little curled away
        flex=_flex(2, 3, 6, 7, 10, 11),  # thumb, index, middle joint3/joint4
        open_delta=0.4,
        close_delta=0.3,
        palm_pose=((-0.0262, -0.10037, 0.09956), (0.53036, -0.80422, 0.09139, 0.25219)),
    ),
    "hammer": GraspScript(
        contact=np.array([0.13845, 0.83948, 0.418, 1.37306, -1.45117, 1.75146, -0.91778,  # arm
                          1.58643, 0.44287, -0.4642, -0.4699,  # thumb
                          0.30172, 0.0, 0.97258, 0.33922, 0.62775, 0.0, 0.60679, 0.34283,  # index, middle
                          0.81293, 0.0, 0.27576, 0.40959, 1.5, 0.0, 1.4, 1.4]),  # ring, little curled
        flex=_flex(2, 3, 6, 7, 10, 11, 14, 15),  # thumb, index, middle, ring joint3/joint4
        open_delta=0.3,
        close_delta=0.4,
        lift=0.15,  # the hammer hangs head-down a little: its lowest point ends > 10 cm above the table
        palm_pose=((0.05908, 0.10925, 0.09808), (0.40235, 0.35405, 0.6936, -0.48133)),
    ),
}


@dataclass
class GraspResult:
    t: np.ndarray  # (T,) s
    object_pos: np.ndarray  # (T,3) m, world
    object_quat: np.ndarray  # (T,4) wxyz
    rest_pos: np.ndarray  # (3,) m
    hold_start: float  # s, end of the lift
    ik_error: float  # m + rad, worst of the three IK solves (grasp, pre-grasp, lift)
    key_qpos: list[np.ndarray]  # qpos at the end of every phase

    def hold(self) -> np.ndarray:
        """Mask (T,) of the hold phase."""
        return self.t > self.hold_start


def palm_pose_of(model: mujoco.MjModel, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """World palm (pos, quat wxyz) of the 27 joints `q` on `model`."""
    data = mujoco.MjData(model)
    data.qpos[:27] = q
    mujoco.mj_kinematics(model, data)
    b = model.body(W.PALM_BODY).id
    return data.xpos[b].copy(), data.xquat[b].copy()


def run_grasp(model: mujoco.MjModel, script: GraspScript, hold: float = 2.0) -> GraspResult:
    """Simulate `script` on a scene model (from `build_scene`) starting at keyframe `home`."""
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key("home").id)
    mujoco.mj_forward(model, data)
    obj = model.body("object").id
    rest = data.xpos[obj].copy()
    palm_pos, palm_quat = (np.asarray(x, float) for x in script.palm_pose)
    arm_grasp, e0 = palm_ik(model, palm_pos, palm_quat, q_hand=script.hand_open)
    up = np.array([0.0, 0.0, 1.0])
    arm_pre, e1 = palm_ik(model, palm_pos + 0.08 * up, palm_quat, q_arm0=arm_grasp, q_hand=script.hand_open)
    arm_lift, e2 = palm_ik(model, palm_pos + script.lift * up, palm_quat, q_arm0=arm_grasp, q_hand=script.hand_close)
    errors = [e0, e1, e2]
    data.qpos[:7], data.qpos[7:27] = arm_pre, script.hand_open
    data.ctrl[:7], data.ctrl[7:] = arm_pre, script.hand_open
    sync_act(model, data.ctrl, data.act)
    dt = model.opt.timestep
    t, pos, quat, keys = [], [], [], []

    def phase(duration, arm0, arm1, hand0, hand1):
        n = max(1, int(round(duration / dt)))
        for i in range(n):
            s = (i + 1) / n
            s = s * s * (3 - 2 * s)  # smoothstep
            data.ctrl[:7] = arm0 + (arm1 - arm0) * s
            data.ctrl[7:] = hand0 + (hand1 - hand0) * s
            mujoco.mj_step(model, data)
            t.append(data.time)
            pos.append(data.xpos[obj].copy())
            quat.append(data.xquat[obj].copy())
        keys.append(data.qpos.copy())

    tm, ho, hc = script.timing, script.hand_open, script.hand_close
    phase(tm["pre"], arm_pre, arm_pre, ho, ho)
    phase(tm["descend"], arm_pre, arm_grasp, ho, ho)
    phase(tm["close"], arm_grasp, arm_grasp, ho, hc)
    phase(tm["settle"], arm_grasp, arm_grasp, hc, hc)
    phase(tm["lift"], arm_grasp, arm_lift, hc, hc)
    hold_start = data.time
    phase(hold, arm_lift, arm_lift, hc, hc)
    return GraspResult(np.array(t), np.array(pos), np.array(quat), rest, hold_start, max(errors), keys)
