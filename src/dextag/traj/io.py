"""Rule-based trajectories as `Demo` records (the reference format the student consumes).

A rule-based trajectory has only object targets. The `Demo` contract requires the hand fields, so
they are filled with NaN-free placeholders and the demo says so:
- `source = "rule_based"`, `extras["hand_placeholder"] = [1]` (int8): consumers must not use the hand
  fields; the student (object-only interface) never reads them.
- `wrist_pos` = `object_pos` (T,3), `wrist_quat` = identity, `fingertip_pos` = the WUJI hand's
  fingertips at mid-range joints (`PLACEHOLDER_FINGERTIPS`, wrist frame, constant), `fingertip_quat` =
  identity; no tactile, no `hand_qpos`/`arm_qpos` (so `is_reference` is False).
- `phase` uses `dextag.data.demo.PHASES` (the planner's "release" is stored as "place");
  `extras["pen_down"]` (T,) int8 marks frames with the marker tip on the table.
The planner's resolved config is stored as UTF-8 JSON bytes in `extras["traj_params"]` (uint8 array;
`traj_params(demo)` decodes it).
"""

from __future__ import annotations

import json

import numpy as np

from dextag.assets.objects import ObjectSpec, get_object
from dextag.data.demo import PHASES, Demo
from dextag.paths.segments import ObjectTrajectory
from dextag.traj.hammer import HammerGeometry
from dextag.traj.pen import PenGeometry

SOURCE = "rule_based"
# m, palm frame: tip origins at mid-range joints (robot-facts.md §1.10 "mid"), thumb -> little
PLACEHOLDER_FINGERTIPS = np.array([[0.05124, 0.02004, 0.11956], [0.07294, 0.01681, 0.14038],
                                   [0.06806, 0.00750, 0.13996], [0.07156, -0.01389, 0.13416],
                                   [0.07658, -0.02983, 0.12412]])


def pen_geometry(spec: ObjectSpec) -> PenGeometry:
    """Tip = the end of the pen body along its symmetry axis; radius = rest height."""
    axis = np.asarray(spec.symmetry_axis if spec.symmetry_axis is not None else (1.0, 0.0, 0.0), np.float64)
    half = max(p.size[1] if p.type in ("capsule", "cylinder") else max(p.size) for p in spec.parts)
    if any(p.type == "capsule" for p in spec.parts):
        half += max(p.size[0] for p in spec.parts if p.type == "capsule")
    return PenGeometry(pen_axis=tuple(axis / np.linalg.norm(axis)), tip_offset=float(half), radius=spec.rest_height)


def pen_tip_local(object_name: str) -> np.ndarray:
    """(3,) m, object frame: the writing tip of the catalogue pen `object_name` (`pen_geometry`)."""
    geom = pen_geometry(get_object(object_name))
    return np.asarray(geom.pen_axis, np.float64) * geom.tip_offset


def hammer_geometry(spec: ObjectSpec, grip_from_origin: float = 0.06) -> HammerGeometry:
    """Head = the heaviest part; the handle points away from it; grip `grip_from_origin` m down the handle."""
    masses = spec.part_masses()
    head = spec.parts[int(np.argmax(masses))]
    to_head = np.asarray(head.pos, np.float64)
    handle = -to_head / np.linalg.norm(to_head) if np.linalg.norm(to_head) > 0 else np.array([-1.0, 0.0, 0.0])
    return HammerGeometry(handle_axis=tuple(handle), grip_offset=tuple(handle * grip_from_origin),
                          rest_height=spec.rest_height)


def to_demo(traj: ObjectTrajectory, demo_id: str, object_name: str) -> Demo:
    T = len(traj)
    phase = np.array([PHASES.index(n if n in PHASES else "place") for n in ObjectTrajectory.PHASES], np.int8)
    unit = np.zeros(4)
    unit[0] = 1.0
    return Demo(
        demo_id=demo_id, object=object_name, fps=traj.fps, t=traj.t.astype(np.float64),
        wrist_pos=traj.object_pos.copy(), wrist_quat=np.tile(unit, (T, 1)),
        fingertip_pos=np.tile(PLACEHOLDER_FINGERTIPS, (T, 1, 1)), fingertip_quat=np.tile(unit, (T, 5, 1)),
        tactile_raw=None, tactile=None,
        object_pos=traj.object_pos.astype(np.float64), object_quat=traj.object_quat.astype(np.float64),
        phase=phase[traj.phase], source=SOURCE,
        extras={"pen_down": traj.pen_down.astype(np.int8), "hand_placeholder": np.ones(1, np.int8),
                "traj_params": np.frombuffer(json.dumps(traj.params, default=float).encode(), np.uint8).copy()},
    )


def traj_params(demo: Demo) -> dict:
    return json.loads(bytes(np.asarray(demo.extras["traj_params"], np.uint8)).decode())


def is_rule_based(demo: Demo) -> bool:
    return demo.source == SOURCE or "hand_placeholder" in demo.extras
