"""Distance (mm, < 0 inside) from each robot distal finger link (thumb..little) to the pen at three frames around
the first writing frame, with the reference hand (default) or the start posture: python finger_pen_distance.py REFS.h5 [start]"""
import sys, numpy as np, mujoco
from dextag.assets.scene import compile_scene
from dextag.data.store import open_dataset
m = compile_scene("pen"); d = mujoco.MjData(m)
obj_geoms = [g for g in range(m.ngeom) if m.body(m.geom_bodyid[g]).name == "object"]
fing = {f: [g for g in range(m.ngeom) if m.body(m.geom_bodyid[g]).name == f"right_finger{f}_link4"] for f in range(1, 6)}
ds = open_dataset(sys.argv[1]); key = sys.argv[2] if len(sys.argv) > 2 else "hand"
for rid in ds.demo_ids[:8]:
    dm = ds.load(rid)
    hs = dm.extras["retarget_start_hand_qpos"] if key == "start" else dm.hand_qpos
    f0 = int(np.flatnonzero(dm.phase == 4)[0])
    row = []
    for f in [f0 - 60, f0, f0 + 200]:
        d.qpos[:7] = dm.arm_qpos[f]; d.qpos[7:27] = hs[f]
        d.qpos[27:30] = dm.object_pos[f]; d.qpos[30:34] = dm.object_quat[f]
        mujoco.mj_forward(m, d)
        dist = []
        for fi in range(1, 6):
            best = 1.0
            for g1 in fing[fi]:
                for g2 in obj_geoms:
                    best = min(best, mujoco.mj_geomDistance(m, d, g1, g2, 0.05, None))
            dist.append(round(1000 * best, 1))
        row.append(dist)
    print(rid, row)
