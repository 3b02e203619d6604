"""WUJI Hand (right, 20 DoF) numbers, read from the official description.

Sources (see shared/reference/robot-facts.md §1):
- wuji-technology/wuji-hand-description `mjcf/right.xml`: body pos/quat (full precision), inertials
  (principal-axis form, tip link merged into link4), actuator kp/kv, armature.
- the same repository's `urdf/right.urdf` (release 2026.04.27, "limits unified 2026.04.16"): joint ranges
  and efforts (= actuator force ranges) in robot-facts §1.4.
- fingertip offsets: robot-facts §1.9 (URDF `*_tip_fixed` joints).
- collision primitives: robot-facts §1.11 (capsule/box fits to the mesh bounding boxes, inferred there).

Frames (palm `right_palm_link`): +z along the fingers, +x the palm normal on the palmar side, +y towards
the thumb. Every joint rotates about its child-frame +y axis. Finger 1 = thumb ... 5 = little. SI units.
"""

from __future__ import annotations

N_FINGERS = 5
N_HAND_JOINTS = 20
PALM_BODY = "right_palm_link"

HAND_JOINTS: tuple[str, ...] = tuple(f"right_finger{f}_joint{k}" for f in range(1, 6) for k in range(1, 5))
HAND_ACTUATORS: tuple[str, ...] = tuple(f"{j}_actuator" for j in HAND_JOINTS)
# bodies in tree order (palm, then finger 1 link1..4, finger 2 ...)
HAND_BODIES: tuple[str, ...] = (PALM_BODY,) + tuple(
    f"right_finger{f}_link{k}" for f in range(1, 6) for k in range(1, 5)
)
FINGERTIP_SITES: tuple[str, ...] = tuple(f"right_finger{f}_tip" for f in range(1, 6))
DISTAL_BODIES: tuple[str, ...] = tuple(f"right_finger{f}_link4" for f in range(1, 6))
JOINT_AXIS = (0.0, 1.0, 0.0)  # child frame, every joint

# --- kinematics: child body pose in its parent (MJCF pos, quat wxyz) ------------------------------------
# link1 of each finger in the palm frame
LINK1_POSE: dict[int, tuple[tuple[float, float, float], tuple[float, float, float, float]]] = {
    1: ((0.00843985, 0.0205866, 0.0288928), (0.682211, -0.617678, 0.0805082, -0.382859)),
    2: ((-0.00587009, 0.0294339, 0.0919165), (0.991689, -0.0588292, -0.0292755, -0.110616)),
    3: ((-0.0104597, 0.00746146, 0.0895435), (0.999048, -1.2685e-05, -0.0436194, 0.000290548)),
    4: ((-0.00766486, -0.0137122, 0.0844287), (0.997789, 0.0461017, -0.0405881, 0.0254)),
    5: ((-0.00226865, -0.0340011, 0.0742813), (0.990869, 0.0993173, -0.0383255, 0.0827362)),
}
_IDENTITY = (1.0, 0.0, 0.0, 0.0)
# link2..link4 in their parent link, per finger
LINK_POSE: dict[int, dict[int, tuple[tuple[float, float, float], tuple[float, float, float, float]]]] = {
    1: {
        2: ((-0.0047549, -0.00581914, 0.0141321), (0.726254, 0.29085, -0.0855876, -0.616957)),
        3: ((-0.00026671, 0.000991502, 0.0346656), (0.815739, 0.0150036, 0.0212382, 0.577836)),
        4: ((0.0, 0.0002, 0.0295), _IDENTITY),
    },
    **{
        f: {
            2: ((0.0022, 0.0, 0.00400001), (0.707107, 0.0, 0.0, 0.707107)),
            3: ((0.0, 0.00475028 if f == 2 else 0.00475, 0.0436177), (0.707012, 0.0, 0.0, -0.707202)),
            4: ((0.0, -0.0002, 0.0295), _IDENTITY),
        }
        for f in range(2, 6)
    },
}
# fingertip (URDF tip-link origin) in link4; its orientation equals link4's (robot-facts §1.9)
TIP_OFFSET: dict[int, tuple[float, float, float]] = {
    1: (-0.00105, -0.0002, 0.0313),
    2: (-0.00105, 0.0002, 0.0267),
    3: (-0.00104909, 0.00020104, 0.0267),
    4: (-0.00105961, 0.000190451, 0.0267),
    5: (-0.00104464, 0.00021131, 0.0267),
}
# distance from the tip-frame origin to the distal surface along tip z (robot-facts §1.8)
TIP_TO_SURFACE = {1: 0.00184, 2: 0.0023, 3: 0.0023, 4: 0.0023, 5: 0.0023}

# --- joint ranges (rad) and efforts (N m), URDF 2026.04 -------------------------------------------------
_RANGE_F25_J2 = (-0.37, 0.37)
JOINT_RANGE: dict[str, tuple[float, float]] = {
    "right_finger1_joint1": (0.0475, 1.6033),
    "right_finger1_joint2": (-0.1387, 0.9324),
    "right_finger1_joint3": (-0.4642, 1.5623),
    "right_finger1_joint4": (-0.4699, 1.5568),
    "right_finger2_joint1": (-0.1585, 1.5604),
    "right_finger2_joint2": _RANGE_F25_J2,
    "right_finger2_joint3": (-0.4777, 1.5485),
    "right_finger2_joint4": (-0.4683, 1.5753),
    "right_finger3_joint1": (-0.1644, 1.5516),
    "right_finger3_joint2": _RANGE_F25_J2,
    "right_finger3_joint3": (-0.4739, 1.5512),
    "right_finger3_joint4": (-0.4684, 1.5745),
    "right_finger4_joint1": (-0.1554, 1.5585),
    "right_finger4_joint2": _RANGE_F25_J2,
    "right_finger4_joint3": (-0.4765, 1.5487),
    "right_finger4_joint4": (-0.4777, 1.5634),
    "right_finger5_joint1": (-0.1626, 1.5585),
    "right_finger5_joint2": _RANGE_F25_J2,
    "right_finger5_joint3": (-0.4768, 1.5490),
    "right_finger5_joint4": (-0.4683, 1.5735),
}
JOINT_EFFORT: dict[str, float] = dict(
    zip(
        HAND_JOINTS,
        (0.4452, 0.4259, 0.1888, 0.1468,
         0.6188, 0.1822, 0.2251, 0.2170,
         0.6494, 0.1827, 0.2078, 0.2018,
         0.6389, 0.1832, 0.2249, 0.2044,
         0.6441, 0.1798, 0.2384, 0.1866),
    )
)
JOINT_VELOCITY_LIMIT: dict[str, float] = {
    j: (8.587, 11.1, 12.863, 13.578)[k] if j.startswith("right_finger1") else (8.203, 8.115, 12.863, 13.578)[k]
    for j, k in ((j, int(j[-1]) - 1) for j in HAND_JOINTS)
}  # rad/s, URDF only; not enforced by the simulator
# joint1 of every finger and thumb joint2 override the default armature (kg m^2)
JOINT_ARMATURE: dict[str, float] = {
    j: 0.0005 if (j.endswith("joint1") or j == "right_finger1_joint2") else 0.0002 for j in HAND_JOINTS
}

# --- actuators: sysid-calibrated position servos, force = kp (ctrl - q) - kv qdot --------------------------
ACTUATOR_KP: dict[str, float] = dict(
    zip(
        HAND_JOINTS,
        (0.40844710645048043, 0.6858601063643346, 0.2391112196099482, 0.20736128319711747,
         0.37352218155860073, 0.45592448909027794, 0.24368366649522863, 0.18026971340925335,
         0.3687093483646485, 0.4164253443634641, 0.22218607502059182, 0.19427606072023446,
         0.35718151495111794, 0.42977315313086895, 0.24930151196247122, 0.2285032688178066,
         0.3655325975433942, 0.41393113081120425, 0.22729367621965954, 0.1964723550341816),
    )
)
ACTUATOR_KV: dict[str, float] = dict(
    zip(
        HAND_JOINTS,
        (0.020882010257063675, 0.030610939996373314, 0.010181475050560962, 0.00909698844675045,
         0.01882274330029718, 0.019798167597016643, 0.010477031953162727, 0.008240212147903584,
         0.01848622487024593, 0.018032947229953678, 0.009592200014076666, 0.009152994605972402,
         0.018376606800780005, 0.01867700966212433, 0.01059512121009555, 0.009917602877441107,
         0.018616960278988272, 0.018732177029667153, 0.00951005441616486, 0.009017295241756363),
    )
)

# --- inertials (MJCF principal-axis form: pos, quat wxyz, mass kg, diaginertia kg m^2) -----------------------
Inertial = tuple[tuple[float, float, float], tuple[float, float, float, float], float, tuple[float, float, float]]
PALM_INERTIAL: Inertial = (
    (-0.00297947143114252, 0.000455717622711664, 0.0366540864104669),
    (-0.01772809, -0.04274722, 0.09308295, 0.99458230),
    0.16914,
    (1.40677446e-04, 9.58896475e-05, 5.81329061e-05),
)
THUMB_INERTIALS: dict[int, Inertial] = {
    1: ((-0.00246282, -0.00124281, 0.00778015), (0.904243, 0.21652, 0.0443878, -0.365368), 0.0075,
        (3.37599e-07, 3.01198e-07, 2.11203e-07)),
    2: ((-0.00116284, 1.22067e-05, 0.0156645), (0.815906, 0.0024483, -0.00462559, 0.57816), 0.0248,
        (2.81725e-06, 2.75299e-06, 6.79766e-07)),
    3: ((-0.00112353, -1.57896e-05, 0.0130562), (0.999951, 0.0, 0.00989566, 0.0), 0.0165,
        (1.4604e-06, 1.42e-06, 4.49604e-07)),
    4: ((-0.00158018, -0.000195004, 0.0113497), (0.70461, -0.0483742, -0.0463361, 0.706426), 0.0206,
        (2.59896e-06, 2.57899e-06, 7.60001e-07)),
}
# fingers 2-5 share link1..link3 inertials to < 1e-7 m; link4 (+ tip) differs slightly per finger
FINGER_INERTIALS: dict[int, Inertial] = {
    1: ((-0.00132915, 0.0, 0.000319873), (0.92388, 0.0, 0.382683, 0.0), 0.0032, (1.1e-07, 7e-08, 5e-08)),
    2: ((0.0, 0.00615772, 0.0209112), (0.70703, 0.0104245, 0.0104245, 0.70703), 0.033,
        (6.34e-06, 6.31472e-06, 8.85281e-07)),
    3: ((-0.00112142, 0.0, 0.0157628), (0.999892, 0.0, -0.0146884, 0.0), 0.0165,
        (1.47088e-06, 1.44e-06, 4.49118e-07)),
}
FINGER_LINK4_INERTIALS: dict[int, Inertial] = {
    2: ((-0.000803077, -1.67703e-05, 0.00770942), (0.998113, 0.0132268, -0.0537103, 0.0266451), 0.01718,
        (1.58809e-06, 1.49171e-06, 4.20573e-07)),
    3: ((-0.000801144, -1.7052e-05, 0.00761196), (0.998033, 0.0128625, -0.0554378, 0.0263073), 0.01718,
        (1.55453e-06, 1.45763e-06, 4.20205e-07)),
    4: ((-0.000801413, -2.37496e-05, 0.00770949), (0.998083, 0.0137537, -0.0536109, 0.0276923), 0.01718,
        (1.58832e-06, 1.49181e-06, 4.20836e-07)),
    5: ((-0.000805572, -1.62002e-05, 0.0077094), (0.998111, 0.0131911, -0.0538918, 0.0263751), 0.01718,
        (1.58815e-06, 1.49167e-06, 4.20431e-07)),
}
HAND_MASS = 0.51806  # kg, robot-facts §1.2

# --- collision primitives (robot-facts §1.11), body frame, m -------------------------------------------------
PHALANX_RADIUS = 0.0075
# capsule fromto per (finger kind, link); "thumb" = finger 1, "finger" = fingers 2-5
CAPSULE_FROMTO: dict[tuple[str, int], tuple[float, float, float, float, float, float]] = {
    ("finger", 2): (0.0, 0.0058, 0.0022, 0.0, 0.0058, 0.0413),
    ("finger", 3): (-0.00105, 0.0, 0.0038, -0.00105, 0.0, 0.0272),
    ("finger", 4): (-0.00105, 0.0002, 0.0038, -0.00105, 0.0002, 0.0215),
    ("thumb", 2): (-0.00105, 0.0, 0.0023, -0.00105, 0.0, 0.0313),
    ("thumb", 3): (-0.00105, 0.0, 0.0023, -0.00105, 0.0, 0.0258),
    ("thumb", 4): (-0.00105, -0.0002, 0.0023, -0.00105, -0.0002, 0.0256),
}
# palm boxes (centre, half-sizes) in the palm frame
PALM_BOXES: dict[str, tuple[tuple[float, float, float], tuple[float, float, float]]] = {
    "palm_lower": ((-0.0012, -0.0025, 0.018), (0.0153, 0.0335, 0.027)),
    "palm_upper": ((-0.0050, -0.0025, 0.068), (0.0128, 0.0395, 0.024)),
}
