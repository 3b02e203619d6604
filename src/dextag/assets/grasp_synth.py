"""Offline synthesis of the pinch contact poses in `assets.grasp.SCRIPTS` (least squares on MuJoCo FK).

Unknowns: the 7 arm joints, the thumb's 4 joints and (joint1, joint3, joint4) of index, middle and
optionally ring; joint2 (abduction) stays 0, unused fingers stay curled. Residuals (weights in brackets):
- pad centres (distal capsule end spheres) at the object's sides: thumb at `side * half` in world y,
  index at `-side * half`, middle (and ring) 2 (4) cm further along the object, all `dz` above its axis,
  where half = object radius + pad radius  [10, 10, 3, 3];
- pad normals (link4 +x) facing the object  [0.3, 0.3, 0.2, 0.2];
- palm origin >= 0.10 m above the table  [3];
- every other hand geom >= 2 mm from the table and the object (`mj_geomDistance`)  [10];
- a small pull to the start pose  [0.01].
The object lies along world x (yaw 0); `along` is the object-frame x of the pinch.
"""

from __future__ import annotations

import numpy as np
import mujoco
from scipy.optimize import least_squares

from dextag.assets.ik import palm_ik

PAD = np.array([-0.00105, 0.0, 0.0215])  # m, distal capsule end sphere in link4
PAD_RADIUS = 0.0075


def synthesize_pinch(model: mujoco.MjModel, radius: float, along: float = 0.0, dz: float = 0.0, side: float = 1.0,
                     ring: bool = False, restarts: int = 3, seed: int = 0) -> tuple[np.ndarray, float]:
    """Contact pose (27,) rad for a scene model with its object resting at `home`; returns (q, cost)."""
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key("home").id)
    mujoco.mj_forward(model, data)
    centre = data.body("object").xpos.copy()
    free = list(range(7)) + [7, 8, 9, 10, 11, 13, 14, 15, 17, 18] + ([19, 21, 22] if ring else [])
    base = data.qpos[:27].copy()
    base[19:27] = [1.5, 0, 1.4, 1.4, 1.5, 0, 1.4, 1.4]
    lo, hi = model.jnt_range[:27].T.copy()
    lo[:7], hi[:7] = np.maximum(lo[:7], -3.5), np.minimum(hi[:7], 3.5)
    hand_geoms = [i for i in range(model.ngeom)
                  if model.geom(i).name.startswith(("right_", "palm_")) and model.geom_contype[i]]
    table = model.geom("table").id
    obj_geoms = [i for i in range(model.ngeom) if model.geom_bodyid[i] == model.body("object").id]
    fingers = (1, 2, 3, 4) if ring else (1, 2, 3)
    tips = {model.geom(f"right_finger{f}_tip_geom").id for f in fingers}
    half = (radius + PAD_RADIUS) * side
    targets = {1: (along, half), 2: (along, -half), 3: (along - 0.02, -half), 4: (along - 0.04, -half)}
    weights = {1: 10.0, 2: 10.0, 3: 3.0, 4: 3.0}
    normal_w = {1: 0.3, 2: 0.3, 3: 0.2, 4: 0.2}

    def residual(x, x0):
        q = base.copy()
        q[free] = x
        data.qpos[:27] = q
        mujoco.mj_kinematics(model, data)
        out = []
        for f in fingers:
            b = model.body(f"right_finger{f}_link4").id
            rot = data.xmat[b].reshape(3, 3)
            pad = data.xpos[b] + rot @ PAD
            tx, ty = targets[f]
            out += list(weights[f] * (pad - (centre + np.array([tx, ty, dz]))))
            facing = np.array([0.0, -np.sign(ty), 0.0])
            out.append(normal_w[f] * (rot[:, 0] @ facing - 1.0))
        out.append(3.0 * min(0.0, data.body("right_palm_link").xpos[2] - 0.10))
        for g in hand_geoms:
            out.append(10.0 * min(0.0, mujoco.mj_geomDistance(model, data, g, table, 0.05, None) - 0.002))
            if g not in tips:
                dist = min(mujoco.mj_geomDistance(model, data, g, o, 0.05, None) for o in obj_geoms)
                out.append(10.0 * min(0.0, dist - 0.002))
        out += list(0.01 * (x - x0))
        return np.array(out)

    x0 = base[free].copy()
    x0[:7], _ = palm_ik(model, centre + [0, 0, 0.18], (0.5, 0.5, 0.5, -0.5))
    x0[7:17] = [0.8, 0.4, 0.55, 0.55, 0.7, 0.5, 0.5, 0.7, 0.5, 0.5]
    if ring:
        x0[17:20] = [0.7, 0.5, 0.5]
    rng = np.random.default_rng(seed)
    best = None
    for k in range(restarts):
        start = x0 if k == 0 else np.clip(x0 + rng.normal(0, 0.3, len(x0)), lo[free], hi[free])
        sol = least_squares(residual, start, bounds=(lo[free], hi[free]), args=(x0,))
        if best is None or sol.cost < best.cost:
            best = sol
    q = base.copy()
    q[free] = best.x
    return q, float(best.cost)
