"""The full scene: table (top at z = 0), xArm7 + WUJI hand, one free object, sensors, keyframe `home`.

Layout: the arm base stands on the table at `SceneConfig.arm_base_pos` (default 0.45 m behind the world
origin, facing +x), so a hand 0.1-0.4 m above the table around the origin is inside the arm's reach with
the palm down. qpos = arm (7), hand (20), object free joint (7: pos, quat wxyz); ctrl = arm (7), hand (20);
with `SceneConfig.filtered()` (command filters, see `wuji_hand`) act = the filtered targets of the 27
actuators: `home` sets them to its ctrl; code that writes qpos/ctrl directly calls `sync_act`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import mujoco
import numpy as np

from dextag import constants
from dextag.assets import collision, sensors
from dextag.assets import wuji_constants as W
from dextag.assets import xarm7_constants as X
from dextag.assets.mesh import hull_volume, load_hulls
from dextag.assets.objects import ObjectSpec, Part, get_object
from dextag.assets.spec import new_spec
from dextag.assets.wuji_hand import HandConfig, add_hand, tip_geom_name
from dextag.assets.xarm7 import ArmConfig, add_arm, adapter_transform

OBJECT_BODY = "object"
OBJECT_JOINT = "object_free"
TABLE_GEOM = "table"
HOME_KEY = "home"
_GEOM_TYPE = {
    "capsule": mujoco.mjtGeom.mjGEOM_CAPSULE,
    "cylinder": mujoco.mjtGeom.mjGEOM_CYLINDER,
    "box": mujoco.mjtGeom.mjGEOM_BOX,
    "sphere": mujoco.mjtGeom.mjGEOM_SPHERE,
}


@dataclass(frozen=True)
class SceneConfig:
    """Physics options and placement. Defaults: the env's timing (`constants.SIM_DT`), implicitfast."""

    timestep: float = constants.SIM_DT
    integrator: str = "implicitfast"
    cone: str = "elliptic"
    impratio: float = 10.0  # elliptic cones + high impratio: little creep in sustained grasps
    arm_base_pos: tuple[float, float, float] = (-0.45, 0.0, 0.0)  # m, world
    arm_base_yaw: float = 0.0  # rad
    table_half_size: tuple[float, float, float] = (0.45, 0.6, 0.02)  # m
    table_center_xy: tuple[float, float] = (-0.1, 0.0)  # m
    table_friction: tuple[float, float, float] = (0.8, 0.005, 0.0001)
    object_solref: tuple[float, float] = (0.01, 1.0)  # as the hand's: stiff hand-object contacts at dt = 0.005
    object_solimp: tuple[float, float, float, float, float] = (0.95, 0.99, 0.001, 0.5, 2.0)
    object_xy: tuple[float, float] = (0.0, 0.0)  # m, world, resting pose in `home`
    object_yaw: float = 0.0  # rad
    arm: ArmConfig = field(default_factory=ArmConfig)
    hand: HandConfig = field(default_factory=HandConfig)

    def filtered(self, command_tau: float = 0.1) -> "SceneConfig":
        """This config with the 0.1 s command filter on every arm and hand actuator (see `wuji_hand`): the
        variant that keeps jumping random targets < 5 mm deep in the object, at a 0.1 s command lag."""
        return replace(self, arm=replace(self.arm, command_tau=command_tau),
                       hand=replace(self.hand, command_tau=command_tau))


def add_object(spec: mujoco.MjSpec, obj: ObjectSpec, pos, quat, solref=(0.02, 1.0),
               solimp=(0.9, 0.95, 0.001, 0.5, 2.0)) -> None:
    """Body `object` with free joint `object_free`, one geom per part (grid parts: their convex hulls)."""
    body = spec.worldbody.add_body(name=OBJECT_BODY, pos=pos, quat=quat)
    body.add_freejoint(name=OBJECT_JOINT)
    for k, (part, mass) in enumerate(zip(obj.parts, obj.part_masses())):
        for j, (geom_kw, share) in enumerate(_part_geoms(spec, obj.name, k, part)):
            g = body.add_geom(name=f"object_part{k}" + (f"_{j}" if j else ""), friction=obj.friction,
                              rgba=(0.85, 0.35, 0.2, 1.0), solref=solref, solimp=solimp, **geom_kw)
            g.mass = mass * share
            collision.set_group(g, "object")


def _part_geoms(spec: mujoco.MjSpec, name: str, k: int, part: Part) -> list[tuple[dict, float]]:
    """MuJoCo geom keyword sets for one part, each with its share of the part's mass."""
    if part.type != "grid":
        size = tuple(part.size) + (0,) * (3 - len(part.size))
        return [(dict(type=_GEOM_TYPE[part.type], size=size, pos=part.pos, quat=part.quat), 1.0)]
    hulls = load_hulls(part.grid)
    volumes = np.array([hull_volume(v, f) for v, f in hulls])
    out = []
    for j, (verts, faces) in enumerate(hulls):
        mesh_name = f"{name}_hull{k}_{j}"
        spec.add_mesh(name=mesh_name, uservert=verts.astype(np.float64).ravel(), userface=faces.astype(np.int32).ravel())
        kw = dict(type=mujoco.mjtGeom.mjGEOM_MESH, meshname=mesh_name, pos=part.pos, quat=part.quat)
        out.append((kw, float(volumes[j] / volumes.sum())))
    return out


def _yaw_quat(yaw: float) -> tuple[float, float, float, float]:
    return (math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2))


def _set_options(spec: mujoco.MjSpec, cfg: SceneConfig) -> None:
    spec.option.timestep = cfg.timestep
    spec.option.integrator = getattr(mujoco.mjtIntegrator, f"mjINT_{cfg.integrator.upper()}")
    spec.option.cone = getattr(mujoco.mjtCone, f"mjCONE_{cfg.cone.upper()}")
    spec.option.impratio = cfg.impratio
    spec.visual.global_.offwidth, spec.visual.global_.offheight = 1280, 960


def _add_environment(spec: mujoco.MjSpec, cfg: SceneConfig) -> None:
    world = spec.worldbody
    hx, hy, hz = cfg.table_half_size
    table = world.add_geom(name=TABLE_GEOM, type=mujoco.mjtGeom.mjGEOM_BOX, size=(hx, hy, hz),
                           pos=(*cfg.table_center_xy, -hz), rgba=(0.55, 0.45, 0.35, 1.0), friction=cfg.table_friction)
    collision.set_group(table, "table")
    floor = world.add_geom(name="floor", type=mujoco.mjtGeom.mjGEOM_PLANE, size=(3, 3, 0.1), pos=(0, 0, -0.75),
                           rgba=(0.3, 0.32, 0.35, 1.0))
    collision.set_group(floor, "visual")
    world.add_light(name="key", pos=(0.3, -0.6, 1.5), dir=(-0.2, 0.4, -1.0), diffuse=(0.7, 0.7, 0.7))
    world.add_light(name="fill", pos=(-0.6, 0.8, 1.2), dir=(0.4, -0.5, -1.0), diffuse=(0.35, 0.35, 0.35))
    world.add_camera(name="overview", pos=(0.75, -0.75, 0.65), xyaxes=(0.707, 0.707, 0, -0.35, 0.35, 0.87))
    world.add_camera(name="closeup", pos=(0.3, -0.3, 0.3), xyaxes=(0.707, 0.707, 0, -0.4, 0.4, 0.82))


def build_scene(object: str | ObjectSpec = "pen", cfg: SceneConfig = SceneConfig()) -> mujoco.MjSpec:
    """The scene spec: table, arm + hand, `object` (a catalogue name, a mesh path or an `ObjectSpec`)."""
    obj = object if isinstance(object, ObjectSpec) else get_object(object)
    spec = new_spec(f"dextag_scene_{obj.name}")
    _set_options(spec, cfg)
    _add_environment(spec, cfg)
    adapter = add_arm(spec, spec.worldbody, cfg.arm, pos=cfg.arm_base_pos, quat=_yaw_quat(cfg.arm_base_yaw))
    palm_pos, palm_quat = adapter_transform(cfg.arm)
    add_hand(spec, adapter, cfg.hand, pos=palm_pos, quat=palm_quat)
    obj_pos = (*cfg.object_xy, obj.rest_height)
    obj_quat = _yaw_quat(cfg.object_yaw)
    add_object(spec, obj, obj_pos, obj_quat, solref=cfg.object_solref, solimp=cfg.object_solimp)
    sensors.add_scene_sensors(spec, [tip_geom_name(f) for f in range(1, 6)])
    spec.add_exclude(bodyname1=W.PALM_BODY, bodyname2=X.FLANGE_BODY)  # palm and flange touch through the adapter
    hand_home = [min(max(0.0, lo), hi) for lo, hi in (W.JOINT_RANGE[j] for j in W.HAND_JOINTS)]
    qpos = list(X.HOME_QPOS) + hand_home + list(obj_pos) + list(obj_quat)
    ctrl = list(X.HOME_QPOS) + hand_home
    act = (list(X.HOME_QPOS) if cfg.arm.command_tau else []) + (hand_home if cfg.hand.command_tau else [])
    spec.add_key(name=HOME_KEY, qpos=qpos, ctrl=ctrl, **({"act": act} if act else {}))
    return spec


def filtered_actuators(model: mujoco.MjModel) -> tuple[np.ndarray, np.ndarray]:
    """(actuator ids, their `act` addresses) of the actuators with a command filter (`command_tau` > 0)."""
    ids = np.flatnonzero(model.actuator_actadr >= 0)
    return ids, model.actuator_actadr[ids]


def sync_act(model: mujoco.MjModel, ctrl, act) -> None:
    """Set the filter states `act (..., na)` to the targets `ctrl (..., nu)` in place (numpy or torch): the
    filtered command starts at the commanded one, so a reset that writes qpos and ctrl holds its pose."""
    ids, adr = filtered_actuators(model)
    if len(ids):
        act[..., adr] = ctrl[..., ids]


def compile_scene(object: str | ObjectSpec = "pen", cfg: SceneConfig = SceneConfig()) -> mujoco.MjModel:
    """`build_scene(...).compile()`."""
    return build_scene(object, cfg).compile()


def object_inertia(object: str | ObjectSpec) -> dict[str, np.ndarray]:
    """Mass properties of an object as MuJoCo compiles them from its parts (object frame).

    Returns `mass ()` kg, `com (3,)` m, `inertia (3,)` kg m^2 (principal), `inertia_quat (4,)` wxyz.
    """
    obj = object if isinstance(object, ObjectSpec) else get_object(object)
    spec = mujoco.MjSpec()
    add_object(spec, obj, (0.0, 0.0, 0.0), (1.0, 0.0, 0.0, 0.0))
    model = spec.compile()
    b = model.body(OBJECT_BODY).id
    return {"mass": np.array(model.body_mass[b]), "com": model.body_ipos[b].copy(),
            "inertia": model.body_inertia[b].copy(), "inertia_quat": model.body_iquat[b].copy()}
