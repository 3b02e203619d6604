"""The UFACTORY xArm7 built procedurally with `mujoco.MjSpec`, plus the flange-to-hand adapter.

Joint origins, ranges, inertials and PD gains are menagerie's (`xarm7_constants`). Collision is a few
capsules per link (inferred, the source has meshes only); the arm does not collide with itself.

Adapter (none is published, robot-facts §2.6): a rigid 52 g cylinder (the WUJI docking part's mass) on the
flange; the palm frame sits `ArmConfig.adapter_length` out along flange +z with palm +z = flange +z, rotated
by `adapter_yaw` about flange z, then pitched by `adapter_pitch` about the palm's y axis (across the palm).
0.05 m = the 50 mm docking part, with its 9 mm palm boss below the palm origin sunk into it (robot-facts
§2.6 suggests 0.03-0.05 m). Yaw 0, pitch 0: palm normal (+x) = flange +x.

Pitch -60 deg (a wedge adapter, as many arm-mounted dexterous hands use): the flange axis leans toward the
palm normal, so with the palm down and the fingers level, as a person picks a pen off a table, the flange
and wrist links sit behind and *above* the palm instead of level with it. Measured on 12 synthetic pen
demos (seed 0, `paper` noise) with the kinematic retargeter: coaxial mount (pitch 0) -> arm links touch the
table in 6/12 pickups and 385 frames are unreachable; pitch -45 deg -> 0 touches, 106 unreachable;
pitch -60 deg -> 0 touches, 1 unreachable frame.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco

from dextag.assets import collision
from dextag.assets import xarm7_constants as C
from dextag.assets.spec import new_spec

ARM_RGBA = (0.92, 0.92, 0.92, 1.0)
ADAPTER_BODY = "hand_adapter"
ADAPTER_MASS = 0.051956  # kg, WUJI docking part (robot-facts §1.12)


@dataclass(frozen=True)
class ArmConfig:
    """Arm mounting and the flange-to-hand adapter."""

    adapter_length: float = 0.05  # m, flange face -> palm origin along flange z
    adapter_yaw: float = 0.0  # rad, palm about flange z
    adapter_pitch: float = -math.pi / 3  # rad, palm about its own y after the yaw: the 60 deg wedge (see module doc)
    adapter_radius: float = 0.0305  # m, docking part half-width
    gravity_compensation: bool = True  # the xArm controller compensates the arm's own weight (not the payload)
    # s, first-order filter on the joint targets (as `HandConfig.command_tau`, see `wuji_hand`); 0 = off
    command_tau: float = 0.0


def adapter_transform(cfg: ArmConfig) -> tuple[tuple[float, float, float], tuple[float, float, float, float]]:
    """Palm pose in the flange (link7) frame: (pos (3,) m, quat (4,) wxyz)."""
    cy, sy = math.cos(0.5 * cfg.adapter_yaw), math.sin(0.5 * cfg.adapter_yaw)
    cp, sp = math.cos(0.5 * cfg.adapter_pitch), math.sin(0.5 * cfg.adapter_pitch)
    return (0.0, 0.0, cfg.adapter_length), (cy * cp, -sy * sp, cy * sp, sy * cp)  # Rz(yaw) Ry(pitch)


def _add_capsules(body, name: str) -> None:
    for k, (fromto, radius) in enumerate(C.COLLISION_CAPSULES[name]):
        g = body.add_geom(name=f"{name}_collision{k}", type=mujoco.mjtGeom.mjGEOM_CAPSULE, fromto=fromto,
                          size=(radius, 0, 0), rgba=ARM_RGBA)
        collision.set_group(g, "arm")


def add_arm(spec: mujoco.MjSpec, parent, cfg: ArmConfig = ArmConfig(), pos=(0, 0, 0), quat=(1, 0, 0, 0)):
    """Add the arm (base at `pos`/`quat` in `parent`) with its 7 actuators; returns the adapter body.

    The hand goes under the returned body at `adapter_transform(cfg)`.
    """
    base = parent.add_body(name="link_base", pos=pos, quat=quat)
    _set_inertial(base, C.INERTIALS["link_base"])
    _add_capsules(base, "link_base")
    body = base
    for joint, name in zip(C.ARM_JOINTS, C.ARM_BODIES[1:]):
        lpos, lquat = C.LINK_POSE[name]
        body = body.add_body(name=name, pos=lpos, quat=lquat)
        _set_inertial(body, C.INERTIALS[name])
        body.add_joint(name=joint, type=mujoco.mjtJoint.mjJNT_HINGE, axis=C.JOINT_AXIS, range=C.JOINT_RANGE[joint],
                       damping=C.JOINT_DAMPING[joint], frictionloss=C.JOINT_FRICTIONLOSS, armature=C.JOINT_ARMATURE)
        _add_capsules(body, name)
        body.gravcomp = 1.0 if cfg.gravity_compensation else 0.0
    body.add_site(name=C.FLANGE_SITE, size=(0.004, 0, 0), group=4)
    adapter = body.add_body(name=ADAPTER_BODY)
    adapter.explicitinertial = True
    adapter.mass, adapter.ipos = ADAPTER_MASS, (0.0, 0.0, 0.5 * cfg.adapter_length)
    r2 = cfg.adapter_radius**2
    adapter.inertia = (r2 / 4 + cfg.adapter_length**2 / 12, r2 / 4 + cfg.adapter_length**2 / 12, r2 / 2)
    adapter.inertia = tuple(ADAPTER_MASS * v for v in adapter.inertia)
    g = adapter.add_geom(name="hand_adapter_visual", type=mujoco.mjtGeom.mjGEOM_CYLINDER,
                         fromto=(0, 0, 0, 0, 0, cfg.adapter_length - 0.009), size=(cfg.adapter_radius, 0, 0),
                         rgba=(0.25, 0.25, 0.28, 1.0))
    collision.set_group(g, "visual")
    for joint, actuator in zip(C.ARM_JOINTS, C.ARM_ACTUATORS):
        act = spec.add_actuator(name=actuator, target=joint, trntype=mujoco.mjtTrn.mjTRN_JOINT)
        act.set_to_position(kp=C.ACTUATOR_KP[joint], kv=C.ACTUATOR_KD[joint], timeconst=cfg.command_tau)
        act.ctrlrange, act.ctrllimited = C.JOINT_RANGE[joint], mujoco.mjtLimited.mjLIMITED_TRUE
        act.forcerange = (-C.JOINT_EFFORT[joint], C.JOINT_EFFORT[joint])
        act.forcelimited = mujoco.mjtLimited.mjLIMITED_TRUE
    return adapter


def _set_inertial(body, inertial) -> None:
    ipos, iquat, mass, diag = inertial
    body.explicitinertial = True
    body.ipos, body.iquat, body.mass, body.inertia = ipos, iquat, mass, diag


def build_arm(cfg: ArmConfig = ArmConfig()) -> mujoco.MjSpec:
    """The arm alone, `link_base` at the world origin (FK checks, robot-facts §2.5)."""
    spec = new_spec("xarm7")
    add_arm(spec, spec.worldbody, cfg)
    return spec
