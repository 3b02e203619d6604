"""UFACTORY xArm7 numbers.

Sources (robot-facts.md §2): google-deepmind/mujoco_menagerie `ufactory_xarm7/xarm7_nohand.xml` (derived from
xArm-Developer/xarm_ros `xarm_description/urdf/xarm7`): joint origins, ranges, inertials (= xarm_ros
`xarm7_type7_HT_BR2`), PD gains, joint damping and frictionloss; armature 0.1 from menagerie `xarm7.xml`.
Every joint rotates about its child-frame +z. The flange is the link7 frame (+z out of the flange).
"""

from __future__ import annotations

ARM_JOINTS: tuple[str, ...] = tuple(f"joint{i}" for i in range(1, 8))
ARM_ACTUATORS: tuple[str, ...] = tuple(f"act{i}" for i in range(1, 8))
ARM_BODIES: tuple[str, ...] = ("link_base",) + tuple(f"link{i}" for i in range(1, 8))
FLANGE_BODY = "link7"
FLANGE_SITE = "attachment_site"
JOINT_AXIS = (0.0, 0.0, 1.0)

_S = 0.7071067811865476  # menagerie's (1, ±1, 0, 0) quats, normalised: ±90 deg about x
# child body pose in its parent (pos m, quat wxyz), link1..link7
LINK_POSE: dict[str, tuple[tuple[float, float, float], tuple[float, float, float, float]]] = {
    "link1": ((0.0, 0.0, 0.267), (1.0, 0.0, 0.0, 0.0)),
    "link2": ((0.0, 0.0, 0.0), (_S, -_S, 0.0, 0.0)),
    "link3": ((0.0, -0.293, 0.0), (_S, _S, 0.0, 0.0)),
    "link4": ((0.0525, 0.0, 0.0), (_S, _S, 0.0, 0.0)),
    "link5": ((0.0775, -0.3425, 0.0), (_S, _S, 0.0, 0.0)),
    "link6": ((0.0, 0.0, 0.0), (_S, _S, 0.0, 0.0)),
    "link7": ((0.076, 0.097, 0.0), (_S, -_S, 0.0, 0.0)),
}
_FULL_TURN = 6.28319
JOINT_RANGE: dict[str, tuple[float, float]] = {
    "joint1": (-_FULL_TURN, _FULL_TURN),
    "joint2": (-2.059, 2.0944),
    "joint3": (-_FULL_TURN, _FULL_TURN),
    "joint4": (-0.19198, 3.927),
    "joint5": (-_FULL_TURN, _FULL_TURN),
    "joint6": (-1.69297, 3.14159),
    "joint7": (-_FULL_TURN, _FULL_TURN),
}
JOINT_EFFORT = dict(zip(ARM_JOINTS, (50.0, 50.0, 30.0, 30.0, 30.0, 20.0, 20.0)))  # N m = actuator forcerange
JOINT_VELOCITY_LIMIT = dict(zip(ARM_JOINTS, (3.14,) * 7))  # rad/s, URDF; MoveIt yaml says 2.14
ACTUATOR_KP = dict(zip(ARM_JOINTS, (1500.0, 1500.0, 1000.0, 1000.0, 1000.0, 800.0, 800.0)))  # N m / rad
ACTUATOR_KD = dict(zip(ARM_JOINTS, (150.0, 150.0, 100.0, 100.0, 100.0, 80.0, 80.0)))  # N m s / rad
JOINT_DAMPING = dict(zip(ARM_JOINTS, (10.0, 10.0, 5.0, 5.0, 5.0, 2.0, 2.0)))  # N m s / rad
JOINT_FRICTIONLOSS = 1.0  # N m
JOINT_ARMATURE = 0.1  # kg m^2 (menagerie xarm7.xml)

# link inertials: (pos, quat wxyz, mass kg, diaginertia kg m^2), link frame
INERTIALS: dict[str, tuple[tuple[float, float, float], tuple[float, float, float, float], float, tuple[float, float, float]]] = {
    "link_base": ((-0.021131, -0.0016302, 0.056488), (0.696843, 0.20176, 0.10388, 0.680376), 0.88556,
                  (0.00382023, 0.00335282, 0.00167725)),
    "link1": ((-0.0002, 0.02905, -0.01233), (0.978953, -0.202769, -0.00441617, -0.0227264), 2.382,
              (0.00569127, 0.00533384, 0.00293865)),
    "link2": ((0.00022, -0.12856, 0.01735), (0.50198, 0.86483, -0.00778841, 0.00483285), 1.869,
              (0.00959898, 0.00937717, 0.00201315)),
    "link3": ((0.0466, -0.02463, -0.00768), (0.913819, 0.289775, 0.281481, -0.0416455), 1.6383,
              (0.00351721, 0.00294089, 0.00195868)),
    "link4": ((0.07047, -0.11575, 0.012), (0.422108, 0.852026, -0.126025, 0.282832), 1.7269,
              (0.00657137, 0.00647948, 0.00186763)),
    "link5": ((-0.00032, 0.01604, -0.026), (0.999311, -0.0304457, 0.000577067, 0.0212082), 1.3203,
              (0.00534729, 0.00499076, 0.0013489)),
    "link6": ((0.06469, 0.03278, 0.02141), (-0.217672, 0.772419, 0.16258, 0.574069), 1.325,
              (0.00245421, 0.00221646, 0.00107273)),
    "link7": ((0.0, -0.00677, -0.01098), (0.487612, 0.512088, -0.512088, 0.487612), 0.17,
              (0.000132176, 9.3e-05, 5.85236e-05)),
}
ARM_MASS = 11.317  # kg incl. base, robot-facts §2.3
HOME_QPOS = (0.0, -0.247, 0.0, 0.909, 0.0, 1.15644, 0.0)  # menagerie keyframe `home`

# collision capsules (inferred: fitted by eye to the link geometry between joint origins; the source uses
# meshes only). body -> list of (fromto (6,), radius), link frame, m.
COLLISION_CAPSULES: dict[str, list[tuple[tuple[float, float, float, float, float, float], float]]] = {
    "link_base": [((0.0, 0.0, 0.03, 0.0, 0.0, 0.16), 0.06)],
    "link1": [((0.0, 0.0, -0.11, 0.0, 0.0, 0.0), 0.05)],
    "link2": [((0.0, -0.02, 0.0, 0.0, -0.27, 0.0), 0.045)],
    "link3": [((0.0, 0.0, -0.06, 0.0, 0.0, 0.0), 0.045), ((0.0, 0.0, 0.0, 0.0525, 0.0, 0.0), 0.04)],
    "link4": [((0.0, 0.0, 0.0, 0.0775, -0.03, 0.0), 0.04), ((0.0775, -0.03, 0.0, 0.0775, -0.27, 0.0), 0.04)],
    "link5": [((0.0, 0.0, -0.08, 0.0, 0.0, -0.01), 0.04)],
    "link6": [((0.0, 0.0, 0.0, 0.076, 0.03, 0.0), 0.04), ((0.076, 0.03, 0.0, 0.076, 0.08, 0.0), 0.035)],
    "link7": [((0.0, 0.0, -0.025, 0.0, 0.0, -0.005), 0.038)],
}
