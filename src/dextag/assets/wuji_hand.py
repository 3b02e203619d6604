"""The WUJI right hand (20 DoF) built procedurally with `mujoco.MjSpec`.

Kinematics, inertials, joint limits and the sysid actuator gains come from `wuji_constants` (official
description). Collision uses the capsule/box primitives of robot-facts §1.11 instead of meshes.
Fingertip sites `right_finger{i}_tip` sit at the URDF tip-link origins (orientation = link4).

Gains: the official kp/kv (kp 0.18-0.69 N m/rad) reach the force range only ~1 rad past contact, so a
grasp commanded inside the joint range squeezes weakly. Measured with `assets.grasp` (scripted lifts,
`tests/assets/test_assets_physics.py`): with the official gains the pen is lifted but the 0.45 kg hammer
slips out; kp x 2 and x 3 both lift and hold it. `HandConfig.kp_scale` defaults to 3 (kv scaled by the
same factor, so the damping ratio keeps ~0.6-0.7 at ~sqrt(3) x the bandwidth); the force ranges stay the
official efforts, so the hand is no stronger than the real one, only stiffer. `kp_scale=1` gives the
official servo.

Speed and contacts: the official model has no joint damping, and a saturated servo's kv is clipped with
its force, so a random full-range target drives the fingers at 20-28 rad/s (URDF limits 8-13.6 rad/s) and,
at the 0.005 s step, fingertips tunnel up to 2 cm into objects. Three changes (all in `HandConfig`):
passive damping effort / (0.6 x velocity limit) caps the free-running joint speed; contact time constant
2 x dt; impedance (0.95, 0.99) because MuJoCo's contact stiffness scales with the tiny effective mass of a
phalanx. Measured (64 worlds x 10 s, targets re-drawn every 0.5 s and approached linearly): max
hand-object penetration 3.3 mm with the hammer.

Jumping targets (re-drawn every 0.5 s, no ramp) reach 5.8-6.4 mm (pen) and 6.4-7.7 mm (hammer): the
fingertip closes at up to ~1.25 m/s (several joints at their damping-capped speed plus the arm), ~6 mm per
5 ms step before the first contact is even detected, and implicitfast treats joint damping and servo kv
implicitly (dt x D ~ the joint inertia) while the contact solver sees only M, so the first contact step
arrests only about half of that speed. Measured on the hammer (jump, 64 worlds x 10 s, seed 0, 6.4 mm as
is; `results/assets_random_pd_jump.txt`), no contact-side change suffices: solimp (0.99, 0.999) 6.5 mm;
solref damping ratio 0.5 (4 x stiffer) 6.2 mm; direct solref with b = 300-400 1/s is unstable (> 18 mm);
the `discrete` integrator 7.4 mm; speed_fraction 0.3 6.5 mm (more damping = less effective contacts); a
2 mm contact margin 5.3 mm, and it holds objects 2 mm off the pads, which blanks the penetration-based
tactile sensor. What works is smoothing the command: `command_tau` = 0.1 s (filterexact) on every arm AND
hand actuator: 4.3-4.6 mm hammer, 4.4 mm pen (seeds 0, 1); 0.07 s: 5.5 mm; 0.05 s: 5.2 mm; arm only:
6.0 mm; hand only: 6.1 mm. The real robot never steps its setpoint either (`deploy.safety` rate-limits
commands to 0.5 x the URDF velocities). Cost: a command reaches the servo with a 0.1 s lag (5 control
steps at 50 Hz): in `tests/eval/test_replay.py` the open-loop replay's hand_joints reward drops from
0.826 to 0.719 (0.752 with 0.05 s on the hand), below that test's 0.8. Hence `command_tau` defaults to 0
(the servo as before) until the env owners accept the lag; the slow random-PD test checks jumping targets
with `SceneConfig.filtered()` (both filters at 0.1 s).
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco

from dextag.assets import collision
from dextag.assets import wuji_constants as C
from dextag.assets.spec import new_spec

PALM_RGBA = (0.55, 0.7, 0.8, 1.0)
LINK_RGBA = {1: (0.6, 0.6, 0.6, 1.0), 2: (0.85, 0.75, 0.55, 1.0), 3: (0.55, 0.7, 0.8, 1.0), 4: (0.55, 0.7, 0.8, 1.0)}


@dataclass(frozen=True)
class HandConfig:
    """Actuator and contact parameters of the simulated hand."""

    kp_scale: float = 3.0  # x official sysid kp (see the module docstring)
    kv_scale: float = 3.0  # x official sysid kv
    friction: tuple[float, float, float] = (1.2, 0.01, 0.0002)  # sliding, torsional, rolling (skin-like pads)
    condim: int = 4  # torsional friction at the pads keeps a pinched pen from spinning
    solref: tuple[float, float] = (0.01, 1.0)  # contact time constant 2 x dt: fast push-out after an impact
    # impedance near 1: MuJoCo's contact stiffness scales with the (tiny) effective mass of a phalanx, so the
    # default (0.9, 0.95) lets a finger pressing with its full effort sink ~6-9 mm into an object
    solimp: tuple[float, float, float, float, float] = (0.95, 0.99, 0.001, 0.5, 2.0)
    # passive joint damping = effort / (speed_fraction x URDF velocity limit): a saturated servo runs at most
    # at that speed (the servo's own kv is clipped with its force). 0 disables the damping.
    speed_fraction: float = 0.6
    # first-order low-pass (MuJoCo `filterexact`, time constant in s) between the commanded target and the
    # servo (position actuator `timeconst`): a jumping target reaches the servo as an exponential. 0.1 s (with
    # the arm's) keeps jumping random targets < 5 mm deep, at the cost of a 0.1 s command lag (see the module
    # docstring); adds one `act` per actuator (= the filtered target; `scene.sync_act` sets it). 0 = off.
    command_tau: float = 0.0


def tip_geom_name(finger: int) -> str:
    """Name of the distal (link4 + tip) collision capsule of finger 1..5."""
    return f"right_finger{finger}_tip_geom"


def _set_inertial(body, inertial: C.Inertial) -> None:
    pos, quat, mass, diag = inertial
    body.explicitinertial = True
    body.ipos, body.iquat, body.mass, body.inertia = pos, quat, mass, diag


def _add_link(parent, finger: int, link: int, cfg: HandConfig):
    name = f"right_finger{finger}_link{link}"
    joint = f"right_finger{finger}_joint{link}"
    pos, quat = C.LINK1_POSE[finger] if link == 1 else C.LINK_POSE[finger][link]
    body = parent.add_body(name=name, pos=pos, quat=quat)
    if finger == 1:
        inertial = C.THUMB_INERTIALS[link]
    else:
        inertial = C.FINGER_LINK4_INERTIALS[finger] if link == 4 else C.FINGER_INERTIALS[link]
    _set_inertial(body, inertial)
    damping = C.JOINT_EFFORT[joint] / (cfg.speed_fraction * C.JOINT_VELOCITY_LIMIT[joint]) if cfg.speed_fraction else 0.0
    body.add_joint(
        name=joint,
        type=mujoco.mjtJoint.mjJNT_HINGE,
        axis=C.JOINT_AXIS,
        range=C.JOINT_RANGE[joint],
        armature=C.JOINT_ARMATURE[joint],
        damping=[damping, 0.0, 0.0],
        actfrcrange=(-C.JOINT_EFFORT[joint], C.JOINT_EFFORT[joint]),
    )
    if link == 1:  # no collision in the source; a visual block so the thumb base is drawn
        if finger == 1:
            g = body.add_geom(name=f"{name}_visual", type=mujoco.mjtGeom.mjGEOM_BOX,
                              pos=(-0.0037, -0.00135, 0.0087), size=(0.0091, 0.0086, 0.0125), rgba=LINK_RGBA[1])
            collision.set_group(g, "visual")
        return body
    kind = "thumb" if finger == 1 else "finger"
    geom_name = tip_geom_name(finger) if link == 4 else f"{name}_collision"
    g = body.add_geom(
        name=geom_name,
        type=mujoco.mjtGeom.mjGEOM_CAPSULE,
        fromto=C.CAPSULE_FROMTO[(kind, link)],
        size=(C.PHALANX_RADIUS, 0, 0),
        rgba=LINK_RGBA[link],
        friction=cfg.friction,
        condim=cfg.condim,
        solref=cfg.solref,
        solimp=cfg.solimp,
    )
    collision.set_group(g, "hand_link2" if link == 2 else "hand")
    if link == 4:
        body.add_site(name=C.FINGERTIP_SITES[finger - 1], pos=C.TIP_OFFSET[finger], size=(0.002, 0, 0),
                      rgba=(1, 0.2, 0.2, 1), group=4)
    return body


def add_hand(spec: mujoco.MjSpec, parent, cfg: HandConfig = HandConfig(), pos=(0, 0, 0), quat=(1, 0, 0, 0)):
    """Add the hand under `parent` (an `mjsBody`) with its 20 position actuators; returns the palm body.

    The actuators are appended to `spec` in `HAND_JOINTS` order, after any already present.
    """
    palm = parent.add_body(name=C.PALM_BODY, pos=pos, quat=quat)
    _set_inertial(palm, C.PALM_INERTIAL)
    for name, (centre, half) in C.PALM_BOXES.items():
        g = palm.add_geom(name=name, type=mujoco.mjtGeom.mjGEOM_BOX, pos=centre, size=half, rgba=PALM_RGBA,
                          friction=cfg.friction, condim=cfg.condim, solref=cfg.solref,
                          solimp=cfg.solimp)
        collision.set_group(g, "hand")
    for finger in range(1, 6):
        body = palm
        for link in range(1, 5):
            body = _add_link(body, finger, link, cfg)
    for joint, actuator in zip(C.HAND_JOINTS, C.HAND_ACTUATORS):
        act = spec.add_actuator(name=actuator, target=joint, trntype=mujoco.mjtTrn.mjTRN_JOINT)
        act.set_to_position(kp=C.ACTUATOR_KP[joint] * cfg.kp_scale, kv=C.ACTUATOR_KV[joint] * cfg.kv_scale,
                            timeconst=cfg.command_tau)
        act.ctrlrange = C.JOINT_RANGE[joint]
        act.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE
        act.forcerange = (-C.JOINT_EFFORT[joint], C.JOINT_EFFORT[joint])
        act.forcelimited = mujoco.mjtLimited.mjLIMITED_TRUE
    return palm


def build_hand(cfg: HandConfig = HandConfig()) -> mujoco.MjSpec:
    """The hand alone, palm `right_palm_link` fixed at the world origin (the description's base frame)."""
    spec = new_spec("wuji_hand_right")
    add_hand(spec, spec.worldbody, cfg)
    return spec
