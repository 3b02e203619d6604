"""A small stand-in scene with the names and qpos layout of `dextag.assets.scene` (tests and fakes).

7-hinge capsule arm on a table, a box palm `right_palm_link`, 5 fingers x 4 hinge capsule links
(`right_finger{f}_link{k}`, joints `right_finger{f}_joint{k}`, tip sites `right_finger{f}_tip`), a free pen
capsule `object` (joint `object_free`), 27 position actuators (arm 7 then hand 20). Not the real robot: only
the names, sizes and contact structure are realistic enough to exercise the backends.
"""

from __future__ import annotations

import mujoco

from dextag.constants import SIM_DT

PEN_RADIUS, PEN_HALF_LENGTH = 0.006, 0.07


def _finger(f: int) -> str:
    y = {1: 0.045, 2: 0.03, 3: 0.01, 4: -0.01, 5: -0.03}[f]
    base = "0.02 0.05 0.02" if f == 1 else f"0 {y} 0.09"
    out = []
    for k in range(1, 5):
        pos = base if k == 1 else "0 0 0.035"
        axis = "0 1 0" if k != 2 else "1 0 0"
        tip = f'<site name="right_finger{f}_tip" pos="0 0 0.03" size="0.002"/>' if k == 4 else ""
        out.append(f'<body name="right_finger{f}_link{k}" pos="{pos}">'
                   f'<joint name="right_finger{f}_joint{k}" axis="{axis}" range="-0.3 1.5" damping="0.05" '
                   f'armature="0.0005"/>'
                   f'<geom type="capsule" fromto="0 0 0.004 0 0 0.025" size="0.0075" mass="0.015" '
                   f'contype="8" conaffinity="3"/>{tip}')
    return "".join(out) + "</body>" * 4


def standin_xml(object_height: float = PEN_RADIUS) -> str:
    """MJCF text of the stand-in scene; the pen lies on the table along x at (0.45, 0, object_height)."""
    arm = []
    for i in range(1, 8):
        axis = "0 0 1" if i % 2 else "0 1 0"
        pos = "0 0 0.12" if i > 1 else "0 0 0.1"
        arm.append(f'<body name="link{i}" pos="{pos}"><joint name="joint{i}" axis="{axis}" range="-3 3" '
                   f'damping="2" armature="0.05"/><geom type="capsule" fromto="0 0 0 0 0 0.1" size="0.035" '
                   f'mass="1.0" contype="4" conaffinity="3"/>')
    arm_close = "</body>" * 7
    hand = (f'<body name="right_palm_link" pos="0 0 0.12" quat="0.7071068 0 0.7071068 0">'
            f'<geom type="box" pos="0 0 0.045" size="0.015 0.04 0.045" mass="0.17" contype="8" conaffinity="3"/>'
            + "".join(_finger(f) for f in range(1, 6)) + "</body>")
    acts = "".join(f'<position joint="joint{i}" kp="1500" kv="60" ctrlrange="-3 3"/>' for i in range(1, 8))
    acts += "".join(f'<position joint="right_finger{f}_joint{k}" kp="2" kv="0.05" ctrlrange="-0.3 1.5"/>'
                    for f in range(1, 6) for k in range(1, 5))
    return f"""<mujoco model="dextag_standin">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="{SIM_DT}" integrator="implicitfast" cone="elliptic"/>
  <worldbody>
    <geom name="table" type="box" pos="0 0 -0.02" size="0.8 0.8 0.02" contype="1" conaffinity="30"/>
    <body name="link_base" pos="-0.1 0 0"><geom type="cylinder" size="0.05 0.05" pos="0 0 0.05" mass="2"
      contype="0" conaffinity="0"/>{''.join(arm)}{hand}{arm_close}</body>
    <body name="object" pos="0.45 0 {object_height}" quat="0.7071068 0 0.7071068 0">
      <joint name="object_free" type="free"/>
      <geom name="object_geom" type="capsule" size="{PEN_RADIUS} {PEN_HALF_LENGTH}" mass="0.02"
        contype="2" conaffinity="29" friction="1 0.01 0.0002"/>
    </body>
  </worldbody>
  <actuator>{acts}</actuator>
  <keyframe><key name="home" qpos="0 0.6 0 1.2 0 0.8 0 {' '.join(['0.2'] * 20)} 0.45 0 {object_height} 0.7071068 0 0.7071068 0"
    ctrl="0 0.6 0 1.2 0 0.8 0 {' '.join(['0.2'] * 20)}"/></keyframe>
</mujoco>"""


def standin_spec(object_height: float = PEN_RADIUS) -> mujoco.MjSpec:
    return mujoco.MjSpec.from_string(standin_xml(object_height))
