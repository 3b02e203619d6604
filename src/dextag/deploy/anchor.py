"""The student's object-path anchor on hardware: the target path moved to where the object really is.

A target trajectory starts at a planned object pose; the real object is placed by hand near it. With an
object-pose estimate, `anchor_target` moves the whole path rigidly in the table plane (an xy shift and a yaw
about the world z axis, the SE(2) motions the student was trained to follow) so that it starts at the observed
object's xy and heading; heights are the plan's (the object rests on the table either way).
"""

from __future__ import annotations

import dataclasses

import numpy as np
import torch

from dextag.deploy.run import Target
from dextag.geometry import quat_mul, quat_to_mat


def anchor_target(target: Target, pos: np.ndarray, quat: np.ndarray) -> tuple[Target, float, float]:
    """(anchored target, xy shift m, yaw rad) for an observed start pose `pos` (3,) m, `quat` (4,) wxyz world."""
    r0 = quat_to_mat(torch.as_tensor(target.quat[0], dtype=torch.float64)).numpy()
    r1 = quat_to_mat(torch.as_tensor(np.asarray(quat, np.float64))).numpy()
    rel = r1 @ r0.T
    yaw = float(np.arctan2(rel[1, 0] - rel[0, 1], rel[0, 0] + rel[1, 1]))  # the z rotation closest to rel
    c, s = np.cos(yaw), np.sin(yaw)
    rz = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    start = target.pos[0]
    shift = np.array([pos[0] - start[0], pos[1] - start[1], 0.0])
    new_pos = (target.pos - start) @ rz.T + start + shift
    qz = torch.tensor([np.cos(yaw / 2), 0.0, 0.0, np.sin(yaw / 2)], dtype=torch.float64)
    new_quat = quat_mul(qz.expand(len(target.quat), 4), torch.as_tensor(target.quat, dtype=torch.float64)).numpy()
    return dataclasses.replace(target, pos=new_pos, quat=new_quat), float(np.linalg.norm(shift)), abs(yaw)
