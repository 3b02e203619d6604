"""Marker-pen writing: text → an object-pose trajectory with the pen tip on the table plane.

The trajectory has the phases of a collected demonstration, so the student sees a familiar task:
the pen lies on the table (`approach`), is lifted (`pickup`), turned tip-down about its centre (which
keeps the pickup height) above the first stroke, then lowered to it (`reorient`), writes every stroke with
its tip on the table (the end disc's lowest rim point `CONTACT_CLEARANCE` above it; `write_height` above that
to write in the air) and lifts `lift_height` between strokes (`functional`), is laid back where it started
(`place`) and left there (`release`).

Pen geometry: the tip is the point `tip_offset · pen_axis` of the object frame (pen_axis is a unit
vector in the object frame, pointing to the writing end); the pen rests on the table with its axis
horizontal and its origin `radius` above the table.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from dataclasses import replace as dataclasses_replace

import numpy as np

from dextag.data.demo import PHASES
from dextag.errors import DextagError
from dextag.paths.segments import (ObjectTrajectory, Segment, axis_angle_quat, point_world, quat_from_to, quat_mul_np,
                                   rotate_np, sample_segments)
from dextag.paths.writing import PenWritingConfig, text_tip_path, writing_segments


CONTACT_CLEARANCE = 0.0005  # m between the table and the pen's lowest point while writing (as the synthetic demos)


@dataclass(frozen=True)
class PenGeometry:
    pen_axis: tuple[float, float, float] = (0.0, 0.0, 1.0)  # object frame, towards the writing tip
    tip_offset: float = 0.07  # m, object origin → tip along pen_axis
    radius: float = 0.008  # m, pen body radius (rest height of the origin)


def writing_quat(geom: PenGeometry, cfg: PenWritingConfig, q_from: np.ndarray | None = None) -> np.ndarray:
    """Object orientation while writing: pen_axis points down, tilted by tilt_deg (top leans back), reached
    from the resting pen by the smallest rotation: no twist about the pen's own axis, which a hand holding the
    pen would have to make and the tracking limits ignore (measured: a 99 deg turn with the twist vs 80 deg
    without, for a pen lying across the reach; the demonstrations make the 80 deg one). `q_from`: the orientation
    the turn starts from (default: the resting pen)."""
    down = quat_from_to(geom.pen_axis, (0.0, 0.0, -1.0))
    baseline = np.array([np.cos(cfg.yaw), np.sin(cfg.yaw), 0.0])
    side = np.cross(baseline, (0.0, 0.0, 1.0))  # tilting about this axis swings the tip forward
    tilted = quat_mul_np(axis_angle_quat(side * np.radians(cfg.tilt_deg)), down)
    q_rest = rest_quat(geom, cfg.start_yaw) if q_from is None else np.asarray(q_from, np.float64)
    axis = np.asarray(geom.pen_axis, np.float64)
    return quat_mul_np(quat_from_to(rotate_np(q_rest, axis), rotate_np(tilted, axis)), q_rest)


def rest_quat(geom: PenGeometry, yaw: float) -> np.ndarray:
    """Object orientation lying on the table: pen_axis horizontal along world yaw."""
    return quat_from_to(geom.pen_axis, (np.cos(yaw), np.sin(yaw), 0.0))


def contact_height(geom: PenGeometry, tilt_deg: float) -> float:
    """m: the tip (the axis end) height at which the end disc of a pen tilted `tilt_deg` from vertical touches the
    table with its lowest rim point `CONTACT_CLEARANCE` above it."""
    return geom.radius * float(np.sin(np.radians(tilt_deg))) + CONTACT_CLEARANCE


def object_pos_from_tip(tip: np.ndarray, quat: np.ndarray, geom: PenGeometry) -> np.ndarray:
    """Object origin (…,3) m for a tip position (…,3) at orientation quat (4,)."""
    return tip - rotate_np(quat, np.asarray(geom.pen_axis, np.float64) * geom.tip_offset)


def plan_pen_writing(cfg: PenWritingConfig, geom: PenGeometry = PenGeometry(),
                     prefix: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None) -> ObjectTrajectory:
    """The whole writing trajectory sampled at cfg.fps. `pen_down` marks frames with the tip on the table.

    `prefix` = (pos (P,3), quat (P,4), phase (P,) `ObjectTrajectory.PHASES` indexes): the pen's poses from the start
    through its lift, e.g. a demonstration's (where the closing fingers nudge and roll the pen before it rises,
    which a student trained on it expects to see); the plan goes on from the last of them. If they go on through a
    reorientation (the last phase is `reorient`), the pen writes in the orientation they end in, from there."""
    q_rest = rest_quat(geom, cfg.start_yaw)
    rest_pos = np.array([*cfg.start_xy, geom.radius])
    if prefix is not None:
        rest_pos, q_rest = np.asarray(prefix[0][0], np.float64), np.asarray(prefix[1][0], np.float64)
    q_lifted = q_rest if prefix is None else np.asarray(prefix[1][-1], np.float64)
    turned = prefix is not None and ObjectTrajectory.PHASES[int(prefix[2][-1])] == "reorient"
    q_write = q_lifted if turned else writing_quat(geom, cfg, q_lifted)

    def at(tip, q):
        return object_pos_from_tip(np.asarray(tip, np.float64), q, geom)

    def transfer(start, end, phase):
        dur = max(cfg.transfer_time, float(np.linalg.norm(end - start)) / cfg.transfer_speed)
        return Segment(end, q_write if phase == "reorient" else q_rest, dur, phase)

    segs: list[Segment] = [] if prefix is not None else [
        Segment(rest_pos, q_rest, cfg.hold_time, "approach"),
        Segment(rest_pos + [0, 0, cfg.pickup_height], q_rest, cfg.transfer_time, "pickup")]
    # the tip (the axis end) as high as the tilted end disc's lowest rim point needs: 0.5 mm above the table
    contact = np.array([0.0, 0.0, contact_height(geom, cfg.tilt_deg) + cfg.write_height])
    strokes = [stroke + contact for stroke in text_tip_path(cfg)]
    up = np.array([0.0, 0.0, cfg.lift_height])
    lifted = rest_pos + [0, 0, cfg.pickup_height] if prefix is None else np.asarray(prefix[0][-1], np.float64)
    # the pen turns about its centre, where the fingers hold it (as in the demonstrations), not about its tip:
    # the centre keeps the pickup height over the first stroke, then the pen comes down to it
    write_start = at(strokes[0][0] + up, q_write)
    if not turned:
        segs.append(transfer(lifted, np.array([*write_start[:2], max(write_start[2], lifted[2])]), "reorient"))
    segs.append(Segment(write_start, q_write, cfg.transfer_time / 2, "reorient"))
    segs += writing_segments(strokes, cfg, lambda tip: at(tip, q_write), q_write)
    prev = strokes[-1][-1] + up
    raised = at(prev + [0, 0, cfg.pickup_height - cfg.lift_height], q_write)
    segs.append(Segment(raised, q_write, cfg.transfer_time / 2, "place"))
    segs.append(transfer(raised, lifted, "place"))
    segs.append(Segment(rest_pos, q_rest, cfg.transfer_time, "place"))
    segs.append(Segment(rest_pos, q_rest, cfg.hold_time, "release"))
    params = {"config": asdict(cfg), "geometry": asdict(geom), "prefix_frames": 0 if prefix is None else len(prefix[0])}
    if prefix is None:
        return sample_segments(rest_pos, q_rest, segs, cfg.fps, "pen_writing", params)
    rest = sample_segments(lifted, q_lifted, segs, cfg.fps, "pen_writing", params)
    n = len(prefix[0]) - 1  # the plan's first frame is the prefix's last
    join = lambda a, b: np.concatenate([np.asarray(a)[:n], b])
    return dataclasses_replace(rest, t=np.arange(n + len(rest)) / cfg.fps, object_pos=join(prefix[0], rest.object_pos),
                               object_quat=join(prefix[1], rest.object_quat),
                               phase=join(np.asarray(prefix[2], np.int8), rest.phase),
                               pen_down=join(np.zeros(n, bool), rest.pen_down))


def tip_positions(traj: ObjectTrajectory, geom: PenGeometry) -> np.ndarray:
    """(T,3) m, world: the pen tip along a trajectory (for plots and tests)."""
    return point_world(traj.object_pos, traj.object_quat, np.asarray(geom.pen_axis, np.float64) * geom.tip_offset)


def placed_like(cfg: PenWritingConfig, geom: PenGeometry, object_pos: np.ndarray, object_quat: np.ndarray,
                phase: np.ndarray, fps: float, keep_height: bool = True) -> PenWritingConfig:
    """`cfg` with the pen placed, lifted and held as in a demonstration (object pose (T,3)/(T,4) wxyz, phase (T,)
    `dextag.data.demo.PHASES` indexes): where the pen lies (`start_xy`, `start_yaw`), when and how high it is
    lifted (`hold_time`, `transfer_time`, `pickup_height`), and the demo's first pen-down point, tilt and tip
    direction (`origin`, `tilt_deg`, `yaw`), and (`keep_height`) how high above the table its tip writes
    (`write_height`: a synthetic pen that slipped in the grasp writes in the air). A student that has learned that
    demo then sees the same task up to what it writes."""
    axis = rotate_np(object_quat, np.broadcast_to(np.asarray(geom.pen_axis, np.float64), object_pos.shape))
    tip = object_pos + geom.tip_offset * axis
    writing = np.flatnonzero(phase == PHASES.index("functional"))
    picking = np.flatnonzero(phase == PHASES.index("pickup"))
    if len(writing) == 0 or len(picking) == 0:
        raise DextagError("traj:like: expected a demo with pickup and functional phases")
    rest_z = object_pos[0, 2]
    lift = picking[object_pos[picking, 2] > rest_z + 0.002]
    if len(lift) == 0:
        raise DextagError("traj:like: expected the pen to be lifted in the demo's pickup phase")
    down = writing[tip[writing, 2] < tip[writing, 2].min() + 0.001]  # tip on the table
    heading = axis[writing, :2].mean(0)
    tilt = float(np.degrees(np.arccos(np.clip(-axis[writing, 2], -1, 1))).mean())
    yaw = float(np.arctan2(heading[1], heading[0]))
    placed = dataclasses_replace(cfg, yaw=yaw, tilt_deg=tilt, origin=(0.0, 0.0))
    first = text_tip_path(placed)[0][0]  # the first stroke's start with the baseline at the world origin
    return dataclasses_replace(
        placed, write_height=max(float(np.median(tip[down, 2])) - contact_height(geom, tilt), 0.0) if keep_height else 0.0,
        origin=(float(tip[down[0], 0] - first[0]), float(tip[down[0], 1] - first[1])),
        start_xy=(float(object_pos[0, 0]), float(object_pos[0, 1])),
        start_yaw=float(np.arctan2(axis[0, 1], axis[0, 0])), hold_time=max(float(lift[0]) / fps, 0.1),
        transfer_time=max(float(picking[-1] - lift[0] + 1) / fps, 0.1),
        pickup_height=float(object_pos[picking[-1], 2] - rest_z))
