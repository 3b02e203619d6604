"""The compiled simulation model shared by both backends, and the sensors the state read-out needs.

`prepare_model(spec)` adds read-out sensors to a copy of the scene's `MjSpec` (the scene itself is left
untouched), compiles it, and records where every quantity of `SimState` lives in `sensordata`. Both
backends read the same `sensordata` layout, so their state tensors are identical by construction.

Sensors (all world frame, body frames = `xbody`, not inertial frames):
- wrist (palm body) and object: framepos (3), framequat (4, wxyz), framelinvel (3), frameangvel (3)
- fingertip sites: framepos (3) each
- every hand body (palm subtree, MJCF order): framepos (3), framequat (4) -> tactile sensor input
- arm links (bodies carrying the arm joints): contact netforce (found + 3) each, summed as |f|
- table force: contact netforce between the hand subtree and the table geom
- fingertip distance: the scene's own `fingertip_dist_{i}` distance sensors when present (distal capsule to
  object surface, m); otherwise the backends' read-out takes the object SDF at the fingertip sites

Frame-sensor values are current after `step` (backends compute the velocity stage at the new state); the
contact forces are those of the last physics substep (MuJoCo computes them in the acceleration stage).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import mujoco
import numpy as np

from dextag.constants import N_ARM_JOINTS, N_FINGERS, N_HAND_JOINTS
from dextag.errors import DextagError

SENSOR_PREFIX = "dextag_"


@dataclass(frozen=True)
class SceneNames:
    """Names the backends look up in the scene (defaults: `dextag.assets.scene` conventions)."""

    arm_joints: tuple[str, ...] = tuple(f"joint{i}" for i in range(1, N_ARM_JOINTS + 1))
    hand_joints: tuple[str, ...] = tuple(f"right_finger{f}_joint{k}" for f in range(1, 6) for k in range(1, 5))
    palm_body: str = "right_palm_link"
    fingertip_sites: tuple[str, ...] = tuple(f"right_finger{f}_tip" for f in range(1, N_FINGERS + 1))
    object_body: str = "object"
    object_joint: str = "object_free"
    table_geom: str = "table"
    # optional distance sensors (fingertip distal geom -> object, m) of the scene; when all exist they give
    # SimState.fingertip_dist, otherwise it is the object SDF at the fingertip sites
    fingertip_dist_sensors: tuple[str, ...] = tuple(f"fingertip_dist_{f}" for f in range(1, N_FINGERS + 1))


@dataclass
class SimModel:
    """A compiled model plus the index maps of the read-out.

    `sensor` maps a quantity name to a (start, stop) slice of `sensordata`; `hand_body_names` is the
    order of `SimState.hand_body_pos/quat` (pass it to `TactileSensor(body_names=…)`).
    """

    model: mujoco.MjModel
    names: SceneNames
    sensor: dict[str, tuple[int, int]]
    hand_body_names: list[str]
    arm_body_names: list[str]
    joint_qpos: np.ndarray  # (27,) qpos addresses of arm then hand joints
    joint_dof: np.ndarray  # (27,) dof addresses
    object_qpos: int  # qpos address of the object's free joint (7 values)
    object_dof: int
    actuator_qpos: np.ndarray  # (nu,) qpos address driven by each actuator (for holding a reset pose)
    object_geoms: list[int] = field(default_factory=list)
    fingertip_dist_adr: np.ndarray | None = None  # (5,) sensordata addresses of the scene's distance sensors

    @property
    def nq(self) -> int:
        return self.model.nq

    @property
    def nv(self) -> int:
        return self.model.nv

    @property
    def nu(self) -> int:
        return self.model.nu

    def sensor_slice(self, name: str) -> slice:
        a, b = self.sensor[name]
        return slice(a, b)


def _require(kind: str, name: str, ok: bool) -> None:
    if not ok:
        raise DextagError(f"scene:{kind} {name!r}: expected it in the model, found nothing of that name")


def _names(spec_list) -> list[str]:
    return [x.name for x in spec_list]


def prepare_model(spec: mujoco.MjSpec, names: SceneNames = SceneNames()) -> SimModel:
    """Add the read-out sensors to a copy of `spec`, compile, and index them. Raises DextagError on missing names."""
    spec = spec.copy()
    # a diverging world must stay visibly bad (NaN/huge) until the env resets it; MuJoCo's silent
    # auto-reset to qpos0 would hide it (and put the world in a pose the env does not know about)
    spec.option.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_AUTORESET)
    bodies = {b.name: b for b in spec.bodies}
    joints = set(_names(spec.joints))
    sites = set(_names(spec.sites))
    geoms = set(_names(spec.geoms))
    for j in (*names.arm_joints, *names.hand_joints, names.object_joint):
        _require("joint", j, j in joints)
    for b in (names.palm_body, names.object_body):
        _require("body", b, b in bodies)
    for s in names.fingertip_sites:
        _require("site", s, s in sites)
    _require("geom", names.table_geom, names.table_geom in geoms)
    if len(names.arm_joints) + len(names.hand_joints) != N_ARM_JOINTS + N_HAND_JOINTS:
        raise DextagError(f"scene:joints: expected {N_ARM_JOINTS} arm + {N_HAND_JOINTS} hand joints, found "
                          f"{len(names.arm_joints)} + {len(names.hand_joints)}")

    # hand bodies: the palm's subtree, in spec (= compiled) order
    hand = [names.palm_body]
    hand_set = {names.palm_body}
    for b in spec.bodies:
        parent = b.parent
        if parent is not None and parent.name in hand_set and b.name not in hand_set:
            hand.append(b.name)
            hand_set.add(b.name)
    joint_body = {j.name: j.parent.name for j in spec.joints}
    arm_bodies = [joint_body[j] for j in names.arm_joints]

    S = mujoco.mjtSensor
    XB, SITE = mujoco.mjtObj.mjOBJ_XBODY, mujoco.mjtObj.mjOBJ_SITE
    layout: list[tuple[str, int]] = []

    def frame(kind, objtype, objname, key, dim):
        spec.add_sensor(name=f"{SENSOR_PREFIX}{key}", type=kind, objtype=objtype, objname=objname)
        layout.append((key, dim))

    for key, body in (("wrist", names.palm_body), ("object", names.object_body)):
        frame(S.mjSENS_FRAMEPOS, XB, body, f"{key}_pos", 3)
        frame(S.mjSENS_FRAMEQUAT, XB, body, f"{key}_quat", 4)
        frame(S.mjSENS_FRAMELINVEL, XB, body, f"{key}_linvel", 3)
        frame(S.mjSENS_FRAMEANGVEL, XB, body, f"{key}_angvel", 3)
    for i, site in enumerate(names.fingertip_sites):
        frame(S.mjSENS_FRAMEPOS, SITE, site, f"fingertip{i}", 3)
    for i, body in enumerate(hand):
        frame(S.mjSENS_FRAMEPOS, XB, body, f"hand{i}_pos", 3)
        frame(S.mjSENS_FRAMEQUAT, XB, body, f"hand{i}_quat", 4)

    def contact(key, **kw):
        s = spec.add_sensor(name=f"{SENSOR_PREFIX}{key}", type=S.mjSENS_CONTACT, **kw)
        s.intprm[0] = 1 | 2  # data = found | force
        s.intprm[1] = 3  # reduce = netforce (one slot, world frame)
        s.intprm[2] = 1  # num = 1 slot
        layout.append((key, 4))

    for i, body in enumerate(arm_bodies):
        contact(f"arm{i}", objtype=mujoco.mjtObj.mjOBJ_BODY, objname=body)
    contact("table", objtype=mujoco.mjtObj.mjOBJ_XBODY, objname=names.palm_body,
            reftype=mujoco.mjtObj.mjOBJ_GEOM, refname=names.table_geom)

    try:
        model = spec.compile()
    except ValueError as err:
        raise DextagError(f"scene:compile: expected a valid MJCF with read-out sensors, found: {err}") from None

    sensor: dict[str, tuple[int, int]] = {}
    for key, dim in layout:
        sid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SENSOR, f"{SENSOR_PREFIX}{key}")
        adr = int(model.sensor_adr[sid])
        if int(model.sensor_dim[sid]) != dim:
            raise DextagError(f"scene:sensor {key}: expected dimension {dim}, found {int(model.sensor_dim[sid])}")
        sensor[key] = (adr, adr + dim)

    def jid(name):
        return mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)

    robot = [jid(j) for j in (*names.arm_joints, *names.hand_joints)]
    obj = jid(names.object_joint)
    if model.jnt_type[obj] != mujoco.mjtJoint.mjJNT_FREE:
        raise DextagError(f"scene:joint {names.object_joint!r}: expected a free joint, found type {model.jnt_type[obj]}")
    dist_ids = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SENSOR, n) for n in names.fingertip_dist_sensors]
    dist_adr = None
    if len(dist_ids) == N_FINGERS and min(dist_ids) >= 0:
        dist_adr = np.array([model.sensor_adr[i] for i in dist_ids], dtype=np.int64)
    act_qpos = np.array([model.jnt_qposadr[model.actuator_trnid[a, 0]] for a in range(model.nu)], dtype=np.int64)
    obj_body = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, names.object_body)
    return SimModel(
        model=model, names=names, sensor=sensor, hand_body_names=hand, arm_body_names=arm_bodies,
        joint_qpos=np.array([model.jnt_qposadr[j] for j in robot], dtype=np.int64),
        joint_dof=np.array([model.jnt_dofadr[j] for j in robot], dtype=np.int64),
        object_qpos=int(model.jnt_qposadr[obj]), object_dof=int(model.jnt_dofadr[obj]),
        actuator_qpos=act_qpos,
        object_geoms=[g for g in range(model.ngeom) if model.geom_bodyid[g] == obj_body],
        fingertip_dist_adr=dist_adr,
    )
