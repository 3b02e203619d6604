"""Stand-in tactile sample points (benchmark/test cost proxy until `dextag.tactile.points` is available).

Points are spread over the surfaces of the hand's colliding capsule/box geoms (body frames), area-weighted,
with pixels drawn at random: the same count and body distribution as the real sensor, not its layout.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from dextag.constants import TACTILE_N_POINTS, TACTILE_PIXELS
from dextag.geometry import quat_to_mat


@dataclass
class StandinPoints:
    body: np.ndarray  # (P,) str
    pos: np.ndarray  # (P,3) m, body frame
    normal: np.ndarray  # (P,3)
    region: np.ndarray  # (P,) str
    pixel: np.ndarray  # (P,) int


def _surface(geom_type: int, size: np.ndarray, k: int, rng) -> tuple[np.ndarray, np.ndarray]:
    if geom_type == mujoco.mjtGeom.mjGEOM_CAPSULE or geom_type == mujoco.mjtGeom.mjGEOM_CYLINDER:
        th = rng.uniform(0, 2 * np.pi, k)
        n = np.stack([np.cos(th), np.sin(th), np.zeros(k)], 1)
        p = n * size[0]
        p[:, 2] = rng.uniform(-size[1], size[1], k)
        return p, n
    face = rng.integers(0, 6, k)  # box
    axis, sign = face // 2, np.where(face % 2, 1.0, -1.0)
    p = rng.uniform(-1, 1, (k, 3)) * size[:3]
    p[np.arange(k), axis] = sign * size[axis]
    n = np.zeros((k, 3))
    n[np.arange(k), axis] = sign
    return p, n


def _area(geom_type: int, size: np.ndarray) -> float:
    if geom_type in (mujoco.mjtGeom.mjGEOM_CAPSULE, mujoco.mjtGeom.mjGEOM_CYLINDER):
        return 2 * np.pi * size[0] * 2 * size[1]
    if geom_type == mujoco.mjtGeom.mjGEOM_BOX:
        x, y, z = size[:3]
        return 8 * (x * y + y * z + x * z)
    return 0.0


def standin_points(sim, n: int = TACTILE_N_POINTS, seed: int = 0) -> StandinPoints:
    """~n points on the colliding primitive geoms of `sim.hand_body_names` (a `SimModel`)."""
    import torch

    m, rng = sim.model, np.random.default_rng(seed)
    geoms = []
    for name in sim.hand_body_names:
        b = m.body(name).id
        for g in range(m.ngeom):
            if m.geom_bodyid[g] == b and (m.geom_contype[g] or m.geom_conaffinity[g]) and _area(m.geom_type[g], m.geom_size[g]):
                geoms.append((name, g, _area(m.geom_type[g], m.geom_size[g])))
    total = sum(a for _, _, a in geoms)
    bodies, pos, normal = [], [], []
    for name, g, a in geoms:
        k = max(1, round(n * a / total))
        p, nr = _surface(m.geom_type[g], m.geom_size[g], k, rng)
        rot = quat_to_mat(torch.as_tensor(m.geom_quat[g])).numpy()
        pos.append(p @ rot.T + m.geom_pos[g])
        normal.append(nr @ rot.T)
        bodies += [name] * k
    pos_a, normal_a = np.concatenate(pos), np.concatenate(normal)
    return StandinPoints(body=np.array(bodies), pos=pos_a, normal=normal_a, region=np.array(["standin"] * len(pos_a)),
                         pixel=rng.integers(0, TACTILE_PIXELS, len(pos_a)))
