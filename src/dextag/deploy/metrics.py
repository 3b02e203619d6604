"""Stage metrics of the paper's real-world protocol, computed from object trajectories (sim or tracked).

Stages are sequential: 0 none, 1 **Pickup** (object lifted `lift_height` above its start height),
2 **Grasp pose** (picked up, and at the first frame of the reference's functional phase the object pose
is within the tracking limits: position `OBJECT_POS_LIMIT`, orientation `OBJECT_ROT_LIMIT_DEG`,
rotation about the symmetry axis ignored), 3 **Place** (the whole reference was tracked within those
limits and the object ends resting within `place_tol` of the reference's final position).
Best-of-3: each reference scores the furthest stage over up to three attempts; per attempt: every
attempt counts.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import torch

from dextag.constants import LIFT_HEIGHT, OBJECT_POS_LIMIT, OBJECT_ROT_LIMIT_DEG
from dextag.geometry import axis_angle_between, quat_angle
from dextag.paths.segments import point_world

STAGES = ("pickup", "grasp_pose", "place")


@dataclass(frozen=True)
class StageConfig:
    lift_height: float = LIFT_HEIGHT  # m above the start height
    pos_limit: float = OBJECT_POS_LIMIT  # m
    rot_limit_deg: float = OBJECT_ROT_LIMIT_DEG
    place_tol: float = 0.05  # m, final position vs reference final position
    symmetry_axis: tuple[float, float, float] | None = None  # object frame; None: full rotation counts


def tracking_ok(obj_pos, obj_quat, ref_pos, ref_quat, cfg: StageConfig) -> np.ndarray:
    """(T,) bool: the object pose is within the position and orientation limits of the reference."""
    a, b = torch.as_tensor(np.asarray(obj_quat, np.float64)), torch.as_tensor(np.asarray(ref_quat, np.float64))
    if cfg.symmetry_axis is None:
        ang = quat_angle(a, b)
    else:
        ang = axis_angle_between(a, b, torch.as_tensor(cfg.symmetry_axis, dtype=torch.float64))
    pos_err = np.linalg.norm(np.asarray(obj_pos) - np.asarray(ref_pos), axis=-1)
    return (pos_err <= cfg.pos_limit) & (ang.numpy() <= math.radians(cfg.rot_limit_deg))


def furthest_stage(obj_pos, obj_quat, ref_pos, ref_quat, functional_start: int, cfg: StageConfig = StageConfig()) -> int:
    """Stage reached by one attempt (0..3). Arrays are (T,·) over the attempt; the object trajectory may be
    shorter than the reference (the attempt stopped): missing frames count as failed."""
    obj_pos, ref_pos = np.asarray(obj_pos), np.asarray(ref_pos)
    T, R = len(obj_pos), len(ref_pos)
    if T == 0:
        return 0
    if not (obj_pos[:, 2] >= obj_pos[0, 2] + cfg.lift_height).any():
        return 0
    n = min(T, R)
    ok = tracking_ok(obj_pos[:n], np.asarray(obj_quat)[:n], ref_pos[:n], np.asarray(ref_quat)[:n], cfg)
    if functional_start >= n or not ok[functional_start]:
        return 1
    if T < R or not ok.all() or np.linalg.norm(obj_pos[R - 1] - ref_pos[-1]) > cfg.place_tol:
        return 2
    return 3


def first_miss(obj_pos, obj_quat, ref_pos, ref_quat, cfg: StageConfig = StageConfig()) -> int:
    """The first frame whose object pose is outside the limits (the attempt's length if none is)."""
    n = min(len(obj_pos), len(ref_pos))
    if n == 0:
        return 0
    ok = tracking_ok(np.asarray(obj_pos)[:n], np.asarray(obj_quat)[:n], np.asarray(ref_pos)[:n],
                     np.asarray(ref_quat)[:n], cfg)
    return int(np.argmin(ok)) if not ok.all() else n


def tracked_fraction(obj_pos, obj_quat, ref_pos, ref_quat, cfg: StageConfig = StageConfig()) -> float:
    """Share of the reference's frames tracked within the limits before the first frame that is not (a graded
    view of one attempt between the stages: 1.0 is the whole reference; frames after a stop count as failed)."""
    return first_miss(obj_pos, obj_quat, ref_pos, ref_quat, cfg) / len(ref_pos)


COVER_RADIUS = 0.003  # m: ink this close to a planned pen-down point covers it (`writing_error`)


def writing_error(obj_pos, obj_quat, ref_pos, ref_quat, pen_down, tip_local, table_tol: float = 0.005,
                  until: int | None = None, cover_radius: float = COVER_RADIUS) -> dict:
    """How well a pen attempt wrote: on the reference's pen-down frames (T,) bool, the xy distance between the
    written and the planned tip (`tip_local` (3,) m, object frame), mean and 95th percentile in mm, and the share of
    those frames with the written tip within `table_tol` m of its planned height (on the table, or above it).
    Only frames before `until` count (the first tracking miss: a dropped pen writes nothing; default: the
    attempt's length): `written_share` says what share of the pen-down frames that is.
    `letters_covered_share`: the share of the planned pen-down tip points with ink within `cover_radius` m (xy),
    ink being the attempt's tip on any frame before `until` within `table_tol` of the planned writing height. It
    sees short or missing strokes, which the frame-by-frame error at the planned time does not."""
    n = min(len(obj_pos), len(ref_pos), len(ref_pos) if until is None else until)
    down = np.asarray(pen_down, bool)[:len(ref_pos)]
    if not down.any():
        return {"pen_down_frames": 0}
    here = down[:n]
    tips = point_world(np.asarray(obj_pos)[:n], np.asarray(obj_quat)[:n], tip_local)
    letters = point_world(np.asarray(ref_pos)[down], np.asarray(ref_quat)[down], tip_local)
    written, planned = tips[here], letters[:int(here.sum())]  # the pen-down frames before `until`, in order
    err = np.linalg.norm(written[:, :2] - planned[:, :2], axis=1)
    mean, p95 = (round(1000 * float(err.mean()), 1), round(1000 * float(np.percentile(err, 95)), 1)) if len(err) \
        else (None, None)
    ink = tips[np.abs(tips[:, 2] - np.median(letters[:, 2])) < table_tol, :2]
    covered = (np.linalg.norm(letters[:, None, :2] - ink[None], axis=-1).min(1) <= cover_radius).mean() if len(ink) \
        else 0.0
    return {"pen_down_frames": int(down.sum()), "written_share": round(float(here.sum() / down.sum()), 4),
            "tip_xy_error_mean_mm": mean, "tip_xy_error_p95_mm": p95,
            "tip_on_table_share": round(float((np.abs(written[:, 2] - planned[:, 2]) < table_tol).sum() / down.sum()), 4),
            "letters_covered_share": round(float(covered), 4)}


def stage_table(attempts: dict[str, list[int]], max_attempts: int = 3) -> dict:
    """Rates from `{reference: [stage of attempt 1, 2, …]}` (in the order run).

    Returns {"best_of_3": {stage: (count, n_refs, rate)}, "per_attempt": {stage: (count, n_attempts, rate)}}.
    """
    best = [max(s[:max_attempts], default=0) for s in attempts.values()]
    every = [x for s in attempts.values() for x in s[:max_attempts]]
    out = {}
    for name, values in (("best_of_3", best), ("per_attempt", every)):
        n = len(values)
        out[name] = {stage: (sum(v >= k + 1 for v in values), n, (sum(v >= k + 1 for v in values) / n) if n else 0.0)
                     for k, stage in enumerate(STAGES)}
    return out


def format_stage_table(table: dict) -> str:
    lines = ["| protocol | " + " | ".join(s.replace("_", " ").title() for s in STAGES) + " |",
             "|---|" + "---|" * len(STAGES)]
    for name, row in table.items():
        cells = [f"{c}/{n} ({100 * r:.1f}%)" for c, n, r in row.values()]
        lines.append(f"| {name.replace('_', ' ')} | " + " | ".join(cells) + " |")
    return "\n".join(lines)
