"""Named contact/distance sensors of the scene and how to read them from `sensordata`.

Per step the scene exposes (issue 3, contacts):
(a) `arm_contact_<link>`: net contact force (3,) N, world frame, on each arm link (incl. `link_base`);
(b) `table_force`: net contact force (3,) N on the table from everything touching it;
(c) `fingertip_dist_<i>`: signed distance (1,) m from finger i's distal capsule to the object
    (negative = penetration), capped at `DIST_CUTOFF`;
(d) `object_contact_<body>`: (found, force (3,)) of the object against each hand body; `found` counts
    contacts. `HAND_BODY_REGION` maps the bodies to the glove regions (the palm body covers the four
    `palm_*` regions; tactile points split it by position);
(e) `hand_object_mindist`: (found, dist) of the deepest hand-object contact (dist < 0 = penetration, m).
"""

from __future__ import annotations

import mujoco
import numpy as np

from dextag.assets import wuji_constants as W
from dextag.assets import xarm7_constants as X

DIST_CUTOFF = 0.2  # m
TABLE_FORCE_SENSOR = "table_force"
ARM_CONTACT_SENSORS = tuple(f"arm_contact_{b}" for b in X.ARM_BODIES)
FINGERTIP_DIST_SENSORS = tuple(f"fingertip_dist_{i}" for i in range(1, 6))
CONTACT_BODIES = (W.PALM_BODY,) + tuple(f"right_finger{f}_link{k}" for f in range(1, 6) for k in (2, 3, 4))
OBJECT_CONTACT_SENSORS = tuple(f"object_contact_{b}" for b in CONTACT_BODIES)
HAND_OBJECT_MINDIST_SENSOR = "hand_object_mindist"
_LINK_REGION = {2: "proximal", 3: "middle", 4: "distal"}
HAND_BODY_REGION: dict[str, str] = {
    W.PALM_BODY: "palm",
    **{f"right_finger{f}_link{k}": f"f{f}_{r}" for f in range(1, 6) for k, r in _LINK_REGION.items()},
}

_FOUND, _FORCE, _DIST = 1, 2, 8
_MINDIST, _NETFORCE = 1, 3


def _contact_sensor(spec: mujoco.MjSpec, name: str, objtype, objname: str, reftype=None, refname: str = "",
                    data: int = _FORCE, reduce: int = _NETFORCE) -> None:
    s = spec.add_sensor(name=name, type=mujoco.mjtSensor.mjSENS_CONTACT, objtype=objtype, objname=objname)
    if reftype is not None:
        s.reftype, s.refname = reftype, refname
    s.intprm = [data, reduce, 1]


def add_scene_sensors(spec: mujoco.MjSpec, tip_geoms: list[str]) -> None:
    """Add (a)-(d) to a scene spec that has the arm, the hand, a `table` geom and an `object` body."""
    body, geom = mujoco.mjtObj.mjOBJ_BODY, mujoco.mjtObj.mjOBJ_GEOM
    _contact_sensor(spec, TABLE_FORCE_SENSOR, geom, "table")
    for name, link in zip(ARM_CONTACT_SENSORS, X.ARM_BODIES):
        _contact_sensor(spec, name, body, link)
    for name, tip in zip(FINGERTIP_DIST_SENSORS, tip_geoms):
        s = spec.add_sensor(name=name, type=mujoco.mjtSensor.mjSENS_GEOMDIST, objtype=geom, objname=tip,
                            reftype=body, refname="object")
        s.cutoff = DIST_CUTOFF
    for name, hand_body in zip(OBJECT_CONTACT_SENSORS, CONTACT_BODIES):
        _contact_sensor(spec, name, body, hand_body, body, "object", data=_FOUND | _FORCE)
    _contact_sensor(spec, HAND_OBJECT_MINDIST_SENSOR, mujoco.mjtObj.mjOBJ_XBODY, W.PALM_BODY, body, "object",
                    data=_FOUND | _DIST, reduce=_MINDIST)


def sensor_slices(model: mujoco.MjModel) -> dict[str, slice]:
    """name -> slice of `sensordata` for every named sensor of `model`."""
    out = {}
    for i in range(model.nsensor):
        adr, dim = int(model.sensor_adr[i]), int(model.sensor_dim[i])
        out[model.sensor(i).name] = slice(adr, adr + dim)
    return out


def read_contacts(model: mujoco.MjModel, sensordata: np.ndarray) -> dict[str, np.ndarray]:
    """Reduce `sensordata (N, nsensordata)` to per-world quantities (numpy; the sim backend does the same in torch).

    Returns `arm_contact_force (N,)` N (sum of per-link net-force magnitudes), `table_force (N,)` N,
    `fingertip_dist (N,5)` m, `object_contact (N, len(CONTACT_BODIES)) bool`,
    `hand_object_penetration (N,)` m (>= 0, depth of the deepest hand-object contact).
    """
    sl = sensor_slices(model)
    sd = np.atleast_2d(sensordata)
    arm = sum(np.linalg.norm(sd[:, sl[n]], axis=-1) for n in ARM_CONTACT_SENSORS)
    return {
        "arm_contact_force": arm,
        "table_force": np.linalg.norm(sd[:, sl[TABLE_FORCE_SENSOR]], axis=-1),
        "fingertip_dist": np.stack([sd[:, sl[n]][:, 0] for n in FINGERTIP_DIST_SENSORS], axis=-1),
        "object_contact": np.stack([sd[:, sl[n]][:, 0] > 0 for n in OBJECT_CONTACT_SENSORS], axis=-1),
        "hand_object_penetration": hand_object_penetration(model, sd),
    }


def hand_object_penetration(model: mujoco.MjModel, sensordata: np.ndarray) -> np.ndarray:
    """(N,) m >= 0: depth of the deepest contact between any hand geom and the object (0 if none)."""
    sd = np.atleast_2d(sensordata)
    found, dist = sd[:, sensor_slices(model)[HAND_OBJECT_MINDIST_SENSOR]].T
    return np.where(found > 0, np.maximum(-dist, 0.0), 0.0)
